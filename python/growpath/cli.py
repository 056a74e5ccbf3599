"""The ``growpath`` command line.

    growpath solve FILE [--out DIR] [--method fast|paper] [--threads N]
    growpath demo [--out DIR] [--method fast|paper|both] [--threads N]
    growpath export RESULTS.json --rate HZ --out DIR [--path best|LABEL]

``solve`` runs the global search of a problem file, shows progress, prints a table in the form
of the paper's Table 4 (beside the reference numbers the file gives) and, with ``--out``, writes
``results.json`` and ``best_trajectory.csv``. ``demo`` does the same for the paper's example
without any file. ``export`` resamples a solved path at a control rate into CSV, JSON and a
ROS-style JointTrajectory YAML (growpath.export). Bad input gets one line on stderr and exit
status 2; nothing is written.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time

from growpath.planner import SearchResult, global_search
from growpath.problem import Problem, ProblemError, load_problem, paper_example
from growpath.results import write_results

EXIT_INPUT_ERROR = 2


class Progress:
    """A one-line progress display on stderr: combinations solved, the last one, elapsed time."""

    def __init__(self, problem: Problem, method: str, stream=sys.stderr):
        self.problem, self.method, self.stream = problem, method, stream
        self.done = 0
        self.began = time.perf_counter()
        self.lock = threading.Lock()
        self.interactive = stream.isatty()
        self._show(f"solving {len(problem.combinations)} combinations ({method})")

    def _show(self, text: str) -> None:
        if self.interactive:
            self.stream.write("\r\033[K" + text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def __call__(self, index: int) -> None:
        with self.lock:
            self.done += 1
            total = len(self.problem.combinations)
            width = 20
            filled = width * self.done // total
            bar = "#" * filled + "-" * (width - filled)
            elapsed = time.perf_counter() - self.began
            self._show(f"[{bar}] {self.done}/{total} solved {self.problem.labels[index]!r} ({self.method}), {elapsed:.2f} s")

    def finish(self) -> None:
        if self.interactive:
            self.stream.write("\n")
            self.stream.flush()


def _fmt_searches(searches) -> str:
    return " / ".join(str(s) for s in searches) if searches else "-"


def table(result: SearchResult) -> str:
    """The search as the paper's Table 4, with the problem's reference numbers beside ours."""
    header = f"{'path':<12} {'seeds':<8} {'BFGS runs':>9} {'line searches':>15} {'J_d*':>9} {'J_o*':>9} {'conv.':>5}"
    has_reference = bool(result.problem.references)
    if has_reference:
        header += f"  | {'ref. runs':>9} {'line searches':>15} {'J_d*':>7} {'J_o*':>9} {'dJ_d':>7}"
    lines = [header, "-" * len(header)]
    for i, p in enumerate(result.paths):
        mark = "*" if i == result.best_index else " "
        row = (f"{p.label + mark:<12} {str(list(p.combination)):<8} {p.bfgs_runs:>9} {_fmt_searches(p.line_searches):>15} "
               f"{p.J_d:>9.4f} {p.J_o:>9.2e} {'yes' if p.converged else 'NO':>5}")
        ref = result.problem.reference_for(p.combination)
        if has_reference and ref is not None:
            ref_jd = f"{ref.J_d:>7.3f}" if ref.J_d is not None else f"{'-':>7}"
            ref_jo = f"{ref.J_o:>9.2e}" if ref.J_o is not None else f"{'-':>9}"
            diff = f"{100 * (p.J_d - ref.J_d) / ref.J_d:>+6.1f}%" if ref.J_d else f"{'-':>7}"
            row += f"  | {ref.bfgs_runs if ref.bfgs_runs is not None else '-':>9} {_fmt_searches(ref.line_searches):>15} {ref_jd} {ref_jo} {diff}"
        lines.append(row)
    best = result.best
    lines.append(f"* global optimum: {best.label!r}, J_d* = {best.J_d:.6f}" if best else "no combination converged")
    for p in result.paths:
        if not p.converged:
            lines.append(f"not converged: {p.label!r}: {p.message}")
    lines.append(f"{result.method}: {len(result.paths)} combinations in {result.wall_time:.3f} s")
    return "\n".join(lines)


def _search(problem: Problem, method: str | None, threads: int | None) -> SearchResult:
    progress = Progress(problem, method or problem.optimizer.method)
    try:
        return global_search(problem, method=method, threads=threads, on_solved=progress)
    finally:
        progress.finish()


def _robot_line(problem: Problem) -> str | None:
    """For a URDF robot: its chain and how far its collision polytopes over-approximate."""
    if problem.urdf is None:
        return None
    arm = problem.urdf.load()
    bodies = sum(len(b) for b in arm.bodies)
    return (f"robot {arm.name!r} from {arm.file}: {arm.base} -> {arm.tip}, {arm.dof} joints, {bodies} collision "
            f"polytopes (<= {arm.max_vertices} vertices each, containing their geometry), max inflation "
            f"{1000 * arm.max_inflation:.2f} mm")


def _run(problem: Problem, methods: list[str | None], out: str | None, threads: int | None) -> int:
    line = _robot_line(problem)
    if line:
        print(line)
    results = [_search(problem, m, threads) for m in methods]
    for result in results:
        print(table(result))
        print()
    if len(results) == 2:
        worst = max(abs(a.J_d - b.J_d) / abs(b.J_d) for a, b in zip(results[0].paths, results[1].paths))
        print(f"{results[0].method} vs {results[1].method}: largest relative difference of J_d* {worst:.2e}")
    if out is not None:
        for result in results:
            target = out if len(results) == 1 else f"{out}/{result.method}"
            written = write_results(result, target)
            print("wrote " + ", ".join(str(p) for p in written.values()))
    return 0 if all(r.best is not None for r in results) else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="growpath", description="Global search for the optimal geometric path of a robot arm amid obstacles (Park 1997).")
    commands = parser.add_subparsers(dest="command", required=True)
    solve = commands.add_parser("solve", help="run the global search of a problem file")
    solve.add_argument("file", help="problem file (TOML)")
    demo = commands.add_parser("demo", help="run the paper's example (section 5) without any file")
    for sub, methods in ((solve, ["fast", "paper"]), (demo, ["fast", "paper", "both"])):
        sub.add_argument("--out", help="folder for results.json and best_trajectory.csv")
        sub.add_argument("--method", choices=methods, help="optimiser (default: the problem's; demo: both)")
        sub.add_argument("--threads", type=int, help="worker threads (0 = all cores)")
    export = commands.add_parser("export", help="resample a solved path for a controller (CSV, JSON, JointTrajectory YAML)")
    export.add_argument("results", help="results.json written by solve or demo")
    export.add_argument("--rate", type=float, required=True, help="control rate (Hz), e.g. 1000")
    export.add_argument("--out", required=True, help="folder for trajectory.csv, trajectory.json, joint_trajectory.yaml")
    export.add_argument("--path", default="best", help="the path to export: best (default) or a label")
    args = parser.parse_args(argv)
    if args.command == "export":
        from growpath.export import ExportError, export_results

        try:
            written = export_results(args.results, args.rate, args.out, args.path)
        except ExportError as error:
            print(f"growpath: error: {error}", file=sys.stderr)
            return EXIT_INPUT_ERROR
        print("wrote " + ", ".join(str(p) for p in written.values()))
        return 0
    try:
        if args.threads is not None and args.threads < 0:
            raise ProblemError("<command line>", "--threads", "must be an integer >= 0 (0 = all cores)", args.threads)
        if args.command == "solve":
            problem = load_problem(args.file)
            methods = [args.method]
        else:
            problem = paper_example()
            methods = ["fast", "paper"] if args.method in (None, "both") else [args.method]
        return _run(problem, methods, args.out, args.threads)
    except ProblemError as error:
        print(f"growpath: error: {error}", file=sys.stderr)
        return EXIT_INPUT_ERROR


if __name__ == "__main__":
    sys.exit(main())
