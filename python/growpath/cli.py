"""The ``growpath`` command line.

    growpath solve FILE [--out DIR] [--method fast|paper] [--threads N] [--retime [--jerk-limit J]]
    growpath demo [--out DIR] [--method fast|paper|both] [--threads N] [--no-retime]
    growpath bench [--quick]
    growpath retime RESULT.json [--out DIR] [--torque-limit ...] [--jerk-limit ...] [--grid N]   (see growpath.retime)
    growpath plot RESULT.json [--out DIR] [--retimed RETIMED.json]
    growpath export RESULTS.json --rate HZ --out DIR [--path best|LABEL]

``solve`` runs the global search of a problem file, shows progress, prints a table in the form
of the paper's Table 4 (beside the reference numbers the file gives) and, with ``--out``, writes
``results.json`` and ``best_trajectory.csv``, the paper's Figs. 3-6 (``fig*.png``, ``fig*.svg``),
``viewer.html`` (3-D animation) and ``report.html``. ``--retime`` also computes the time-optimal
motion along every path (``DIR/retimed/``); the viewer then plays either timing and the report
shows the minimum times. ``demo`` does the same for the paper's example without any file (both
optimisers: one folder per method), retiming by default (a fraction of a second; ``--no-retime``).
``plot`` writes the figures, viewer and report again from a results file, without solving
(default folder: the file's), with the retiming of ``--retimed FILE`` or, if present, of
``retimed/retimed.json`` beside the results file.
``export`` resamples a solved path at a control rate into CSV, JSON and a ROS-style
JointTrajectory YAML (growpath.export).
Bad input gets one line on stderr and exit status 2; nothing is written.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time

from growpath.planner import SearchResult, check_problem, global_search
from growpath.problem import Problem, ProblemError, load_problem, paper_example
from growpath.results import load_results, write_results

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


#: The columns of the Table-4 form: (title, width, alignment) for the text table.
TABLE_COLUMNS = (("path", 12, "<"), ("seeds", 8, "<"), ("BFGS runs", 9, ">"), ("line searches", 15, ">"),
                 ("J_d*", 9, ">"), ("J_o*", 9, ">"), ("conv.", 5, ">"))
REFERENCE_COLUMNS = (("ref. runs", 9, ">"), ("line searches", 15, ">"), ("J_d*", 7, ">"), ("J_o*", 9, ">"), ("dJ_d", 7, ">"))


def _mm(metres) -> str:
    return "-" if metres is None else f"{1000 * metres:.3f}"


def _violation(v) -> str:
    return "-" if v is None else "0" if v == 0 else f"{v:.1e}"


def check_cells(constraints: dict | None, certificate: dict | None) -> list[tuple[str, str]]:
    """A path's hard-constraint report and clearance certificate (as stored in results) as
    (title, cell) pairs, [] where it has neither: in the constrained mode whether the constraints
    hold, the largest scaled violation per family and the smallest clearance at the samples;
    with body pairs to check, whether the clearance over [0, T] is certified and its bound (or
    where it fails). Shared by the report's table and the viewer's panel."""
    cells = []
    if constraints is not None:
        families = constraints["max_violation"]
        cells += [("hard constraints met", "yes" if constraints["feasible"] else "NO"),
                  ("max. scaled violation (" + " / ".join(k.replace("_", " ") for k in families) + ")",
                   " / ".join(_violation(v) for v in families.values())),
                  ("clearance at the samples (mm)", _mm(constraints.get("min_clearance")))]
    if certificate is not None and certificate.get("pairs"):
        where = certificate.get("penetration") or certificate.get("undecided")
        bound = (_mm(certificate["min_clearance"]) if certificate["certified"] or where is None else
                 f"{'overlap' if certificate.get('penetration') else 'undecided'} at t = {where[0]:.4g} s")
        cells += [("clearance certified over [0, T]", "yes" if certificate["certified"] else "NO"),
                  ("certified clearance (mm)", bound)]
    return cells


def table_data(result: SearchResult) -> dict:
    """The cells of the search's Table 4 (formatted numbers, unpadded) and its notes, shared by the
    text table below and the HTML report: ``rows[r]`` has "cells" (one per :data:`TABLE_COLUMNS`),
    "reference" (one per :data:`REFERENCE_COLUMNS`, or None), "checks" (one per title of
    "check_columns": :func:`check_cells`, "-" where a path lacks one; the report shows them, the
    text table keeps the paper's form and has the best path's in its notes), "label", "best" and
    "converged"; "has_reference" says whether the problem gives reference numbers at all."""
    has_reference = bool(result.problem.references)
    checks = [dict(check_cells(p.constraints, p.certificate)) for p in result.paths]
    check_columns = list(dict.fromkeys(title for c in checks for title in c))
    rows = []
    for i, p in enumerate(result.paths):
        mark = "*" if i == result.best_index else " "
        cells = [p.label + mark, str(list(p.combination)), str(p.bfgs_runs), _fmt_searches(p.line_searches),
                 f"{p.J_d:.4f}", f"{p.J_o:.2e}", "yes" if p.converged else "NO"]
        ref = result.problem.reference_for(p.combination)
        reference = None
        if has_reference and ref is not None:
            reference = [
                str(ref.bfgs_runs) if ref.bfgs_runs is not None else "-",
                _fmt_searches(ref.line_searches),
                f"{ref.J_d:.3f}" if ref.J_d is not None else "-",
                f"{ref.J_o:.2e}" if ref.J_o is not None else "-",
                f"{100 * (p.J_d - ref.J_d) / ref.J_d:+.1f}%" if ref.J_d else "-",
            ]
        rows.append({"label": p.label, "best": i == result.best_index, "converged": p.converged, "cells": cells, "reference": reference,
                     "checks": [checks[i].get(title, "-") for title in check_columns]})
    best = result.best
    notes = [f"* global optimum: {best.label!r}, J_d* = {best.J_d:.6f}" if best else "no combination converged"]
    if best is not None and best.constraints is not None:
        c = best.constraints
        worst = ", ".join(f"{k} {v:.1e}" for k, v in c["max_violation"].items())
        notes.append(f"  hard constraints {'met' if c['feasible'] else 'NOT met'} at the {best.samples} + 1 samples "
                     f"(largest scaled violation: {worst}); sample clearance >= {1000 * c['min_clearance']:.2f} mm")
    if best is not None and best.certificate is not None and best.certificate.get("pairs"):
        cert = best.certificate
        if cert["certified"]:
            notes.append(f"  certified clearance over [0, T]: {1000 * cert['min_clearance']:.3f} mm "
                         f"(Euclidean lower bound, {cert['pairs']} body pairs, {cert['refinements']} instants between samples)")
        else:
            where = cert["penetration"] or cert["undecided"]
            what = "overlap" if cert["penetration"] else "not certified"
            notes.append(f"  continuous clearance: {what} at t = {where[0]:.4g} s ({where[1]})")
    for p in result.paths:
        if not p.converged:
            notes.append(f"not converged: {p.label!r}: {p.message}")
    notes.append(f"{result.method}: {len(result.paths)} combinations in {result.wall_time:.3f} s")
    return {"has_reference": has_reference, "check_columns": check_columns, "rows": rows, "notes": notes}


def _cells(cells, columns) -> str:
    return " ".join(f"{c:{align}{width}}" for c, (_, width, align) in zip(cells, columns))


def table(result: SearchResult) -> str:
    """The search as the paper's Table 4, with the problem's reference numbers beside ours."""
    data = table_data(result)
    header = _cells([c[0] for c in TABLE_COLUMNS], TABLE_COLUMNS)
    if data["has_reference"]:
        header += "  | " + _cells([c[0] for c in REFERENCE_COLUMNS], REFERENCE_COLUMNS)
    lines = [header, "-" * len(header)]
    for row in data["rows"]:
        line = _cells(row["cells"], TABLE_COLUMNS)
        if row["reference"] is not None:
            line += "  | " + _cells(row["reference"], REFERENCE_COLUMNS)
        lines.append(line)
    return "\n".join(lines + data["notes"])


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
            f"{1000 * arm.max_inflation:.2f} mm; {len(problem.self_collision_pairs())} self-collision link pairs"
            + (f" (SRDF {problem.urdf.srdf})" if problem.urdf.srdf else ""))


def _run(problem: Problem, methods: list[str | None], out: str | None, threads: int | None, retime: bool = False, jerk_limit=None) -> int:
    line = _robot_line(problem)
    if line:
        print(line)
    results = [_search(problem, m, threads) for m in methods]
    for result in results:
        print(table(result))
        print()
    retimed = [None] * len(results)
    targets = [None if out is None else (out if len(results) == 1 else f"{out}/{r.method}") for r in results]
    if retime:
        from growpath.retime import retime_search

        for n, (result, target) in enumerate(zip(results, targets)):
            status, retimed[n] = retime_search(result, target, jerk_limit)
            if status != 0:
                return status
    if len(results) == 2:
        worst = max(abs(a.J_d - b.J_d) / abs(b.J_d) for a, b in zip(results[0].paths, results[1].paths))
        print(f"{results[0].method} vs {results[1].method}: largest relative difference of J_d* {worst:.2e}")
    if out is not None:
        for result, target, timed in zip(results, targets, retimed):
            written = write_results(result, target)
            print("wrote " + ", ".join(str(p) for p in written.values()))
            _plot(written["json"], target, timed, None if timed is None else f"{target}/retimed")
    return 0 if all(r.best is not None for r in results) else 1


def _plot(results_file, out, retimed=None, retimed_dir=None, data=None) -> None:
    """Figures, viewer and report of a results file into ``out``, with progress on stderr (with
    ``retimed``: the time-optimal motions too, their figures from ``retimed_dir``)."""
    from growpath.report import write_all

    began = time.perf_counter()
    data = load_results(results_file) if data is None else data
    written = write_all(data, out, progress=lambda step: print(f"plotting {out}: {step} ({time.perf_counter() - began:.1f} s)", file=sys.stderr, flush=True),
                        retimed=retimed, retimed_dir=retimed_dir)
    print("wrote " + ", ".join(str(p) for p in written.values()))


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
    solve.add_argument("--retime", action="store_true", help="also retime every path time-optimally under tau^c and omega^c")
    demo.add_argument("--no-retime", action="store_true", help="skip the time-optimal retiming of every path (done by default)")
    from growpath.retime import add_jerk_argument, add_retime_arguments, jerk_option, run_retime_command

    add_jerk_argument(solve)

    add_retime_arguments(commands.add_parser("retime", help="time-optimal motion along every path of a results file"))
    bench = commands.add_parser("bench", help="run the benchmark suite and print one table (growpath.bench)")
    bench.add_argument("--quick", action="store_true", help="fewer repeats and smaller grids (CI)")
    plot = commands.add_parser("plot", help="write the figures, viewer.html and report.html of a results file")
    plot.add_argument("results", help="results.json written by solve or demo")
    plot.add_argument("--out", help="folder for the figures, viewer.html and report.html (default: the results file's)")
    plot.add_argument("--retimed", help="retimed.json of these results (default: retimed/retimed.json beside the results file, if there)")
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
    if args.command == "plot":
        return _plot_command(args.results, args.out, args.retimed)
    if args.command == "retime":
        return run_retime_command(args)
    if args.command == "bench":
        from growpath.bench import run as run_bench

        run_bench(quick=args.quick)
        return 0
    try:
        if args.threads is not None and args.threads < 0:
            raise ProblemError("<command line>", "--threads", "must be an integer >= 0 (0 = all cores)", args.threads)
        jerk_limit = None
        if args.command == "solve":
            problem = load_problem(args.file)
            methods = [args.method]
            try:
                if args.jerk_limit is not None and not args.retime:
                    raise ValueError("--jerk-limit: needs --retime")
                jerk_limit = jerk_option(args.jerk_limit, problem.dof)
            except ValueError as error:
                print(f"growpath: error: {error}", file=sys.stderr)
                return EXIT_INPUT_ERROR
        else:
            problem = paper_example()
            methods = ["fast", "paper"] if args.method in (None, "both") else [args.method]
        retime = getattr(args, "retime", False) if args.command == "solve" else not args.no_retime
        check_problem(problem, args.threads)  # start / goal postures and sizes, before any output
        return _run(problem, methods, args.out, args.threads, retime=retime, jerk_limit=jerk_limit)
    except ProblemError as error:
        print(f"growpath: error: {error}", file=sys.stderr)
        return EXIT_INPUT_ERROR


def _plot_command(results: str, out: str | None, retimed_file: str | None = None) -> int:
    """``growpath plot``: every input is checked before anything is written; bad input gets one
    line on stderr and exit status 2."""
    import json
    from pathlib import Path

    from growpath.retime import load_retimed
    from growpath.scene import Scene

    def fail(text: str) -> int:
        print(f"growpath: error: plot: {' '.join(str(text).split())}", file=sys.stderr)
        return EXIT_INPUT_ERROR

    try:
        data = load_results(results)
    except FileNotFoundError:
        return fail(f"{results}: file not found")
    except IsADirectoryError:
        return fail(f"{results}: is a folder, not a results file")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        return fail(f"{results}: not a results file ({error})")
    try:
        if not isinstance(data, dict):
            raise TypeError(f"a JSON {type(data).__name__}, not an object")
        if not data.get("paths"):
            raise KeyError("paths")
        from growpath.results import search_from_dict

        search_from_dict(data)
        Scene(data)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as error:
        what = f"missing field {error}" if isinstance(error, KeyError) else f"{type(error).__name__}: {error}"
        return fail(f"{results}: not a complete results file ({what})")
    retimed, retimed_dir = None, None
    default = Path(results).parent / "retimed" / "retimed.json"
    if retimed_file is not None or default.is_file():
        file = Path(retimed_file) if retimed_file is not None else default
        try:
            retimed = load_retimed(file, data)
            retimed_dir = str(file.parent)
        except FileNotFoundError:
            return fail(f"{file}: file not found")
        except (OSError, ValueError, KeyError, TypeError, IndexError) as error:
            if retimed_file is not None:
                return fail(f"--retimed: {error}")
            print(f"growpath: plot: ignoring {file}: {' '.join(str(error).split())}", file=sys.stderr)
            retimed = None
    target = out if out is not None else str(Path(results).parent)
    try:
        Path(target).mkdir(parents=True, exist_ok=True)
    except OSError as error:
        return fail(f"--out: cannot create the folder {target} ({error.strerror or error})")
    _plot(results, target, retimed, retimed_dir, data=data)
    return 0


if __name__ == "__main__":
    sys.exit(main())
