"""The ``growpath`` command line.

    growpath solve FILE [--out DIR [--figures best|all|none]] [--method fast|paper] [--threads N] [--retime [--jerk-limit J]]
    growpath demo [--out DIR [--figures best|all|none]] [--method fast|paper|both] [--threads N] [--no-retime]
    growpath bench [--quick]
    growpath retime RESULT.json [--out DIR] [--torque-limit ...] [--jerk-limit ...] [--grid N]   (growpath.retime)
    growpath plot RESULT.json [--out DIR] [--retimed RETIMED.json] [--figures best|all|none]
    growpath export RESULTS.json --rate HZ --out DIR [--path best|LABEL] [--scene SCENE.yaml]
    growpath batch MANIFEST --out DIR [--workers N | --ray auto|ADDRESS [--ray-timeout S]] [--retries N] [--resume] [--figures]   (see growpath.batch)

``solve`` runs the global search of a problem file, shows progress, prints a table in the form
of the paper's Table 4 (beside the reference numbers the file gives) and, with ``--out``, writes
``results.json`` and ``best_trajectory.csv``, ``viewer.html`` (3-D animation) and ``report.html``
(the answer, within about a second of the search's end), then the paper's Figs. 3-6 (``fig*.png``,
``fig*.svg``) and the report again with them. ``--retime`` also computes the time-optimal
motion along every path (``DIR/retimed/``); the viewer then plays either timing and the report
shows the minimum times. ``--figures best`` (the default) draws the best optimum of each
homotopy class (a search of seed combinations: every path), ``--figures all`` every optimum,
``--figures none`` (or ``--no-figures``) no figures. ``demo`` does the same for the paper's
example without any file (both optimisers: one folder per method), retiming by default (a
fraction of a second; ``--no-retime``).
``plot`` writes the figures, viewer and report again from a results file, without solving
(default folder: the file's), with the retiming of ``--retimed FILE`` or, if present, of
``retimed/retimed.json`` beside the results file.
``export`` resamples a solved path at a control rate into CSV, JSON and a ROS-style
JointTrajectory YAML (growpath.export); ``--scene`` writes the obstacles as a MoveIt planning
scene YAML (with or without --rate and --out).
Bad input gets one line on stderr and exit status 2; nothing is written.

Exit status (:data:`EXIT_STATUS_HELP`): 0 when a path is found (``solve``, ``demo``: every search;
``batch``: every task), 1 when none is (results.json, the viewer and the report are still written,
with the search's best candidate marked as failed and what it violates), 2 on bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import dataclasses
import math
import sys
import time
from pathlib import Path

from growpath import __version__
from growpath.commands import COMMANDS, DESCRIPTION, EPILOG, EXIT_STATUS_HELP
from growpath.extras import MissingExtra
from growpath.planner import SearchResult, automatic_search, check_problem, global_search
from growpath.progress import Progress, add_progress_arguments, progress_mode
from growpath.problem import Problem, ProblemError, load_problem, paper_example
from growpath.results import FIGURE_CHOICES, REFERENCE_COLUMNS, load_results, table_data, write_results
from growpath.retime import RetimedTrajectory, load_retimed, retime, retime_results, retime_table, write_retimed

EXIT_INPUT_ERROR = 2
EXIT_NO_PATH = 1
#: Each command's help line (growpath.commands, which growpath.__main__ reads too).
HELP = dict(COMMANDS)


def _cells(cells, columns) -> str:
    return " ".join(f"{c:{align}{width}}" for c, (_, width, align) in zip(cells, columns))


def table(result: SearchResult) -> str:
    """The search as the paper's Table 4, with the problem's reference numbers beside ours (an
    automatic search: one row per homotopy class, :func:`growpath.results.table_data`)."""
    data = table_data(result)
    columns = data["columns"]
    header = _cells([c[0] for c in columns], columns)
    if data["has_reference"]:
        header += "  | " + _cells([c[0] for c in REFERENCE_COLUMNS], REFERENCE_COLUMNS)
    lines = [header, "-" * len(header)]
    for row in data["rows"]:
        line = _cells(row["cells"], columns)
        if row["reference"] is not None:
            line += "  | " + _cells(row["reference"], REFERENCE_COLUMNS)
        lines.append(line)
    return "\n".join(lines + data["notes"])


def _search(problem: Problem, method: str | None, threads: int | None, progress: Progress) -> SearchResult:
    """The search of ``problem`` with its candidates, local-solves and certificate lines."""
    watch = progress.search(problem, method or problem.optimizer.method)
    try:
        if problem.automatic is not None:
            result = automatic_search(problem, method=method, threads=threads, on_event=watch)
        else:
            result = global_search(problem, method=method, threads=threads, on_event=watch)
    finally:
        watch.finish()
    progress.certificate(result)
    return result


def _with_budgets(problem: Problem, max_candidates: str | None, time_budget: str | None) -> Problem:
    """The problem with the command line's automatic-search budgets (ProblemError on bad ones)."""
    if max_candidates is None and time_budget is None:
        return problem
    if problem.automatic is None:
        flag = "--max-candidates" if max_candidates is not None else "--time-budget"
        raise ProblemError("<command line>", flag, "the problem gives seeds or search.combinations, so it runs no automatic search",
                           max_candidates if max_candidates is not None else time_budget)
    budgets = problem.automatic
    if max_candidates is not None:
        text = max_candidates.strip()
        if not text.isdigit() or int(text) < 1:
            raise ProblemError("<command line>", "--max-candidates", "must be an integer >= 1", max_candidates)
        budgets = dataclasses.replace(budgets, max_candidates=int(text))
    if time_budget is not None:
        try:
            seconds = float(time_budget)
        except ValueError:
            seconds = math.nan
        if not math.isfinite(seconds) or seconds <= 0:
            raise ProblemError("<command line>", "--time-budget", "must be a positive number of seconds", time_budget)
        budgets = dataclasses.replace(budgets, time_budget=seconds)
    return dataclasses.replace(problem, automatic=budgets)


def _robot_line(problem: Problem) -> str | None:
    """For a URDF robot: its chain, how far its collision polytopes over-approximate, its self pairs."""
    if problem.urdf is None:
        return None
    arm = problem.arm()
    bodies = sum(len(b) for b in arm.link_bodies_info)
    return (f"robot {arm.name!r} from {arm.file}: {arm.base} -> {arm.tip}, {arm.dof} joints, {bodies} collision "
            f"polytopes (<= {arm.max_vertices} vertices each, containing their geometry), max inflation "
            f"{1000 * arm.max_inflation:.2f} mm; {_self_pair_summary(problem)}"
            + (f" (SRDF {problem.urdf.srdf})" if problem.urdf.srdf else ""))


def _self_pair_summary(problem) -> str:
    """The robot's own checked pairs in words: body pairs of the moving links, and with the base."""
    pairs = problem.native_pairs()
    with_base = len(pairs.robot_bodies) * sum(len(b) for b in problem.arm().link_bodies_info) - sum(
        1 for _, j in pairs.allowed if j >= len(problem.obstacles))
    margin = 0.0 if problem.constraints is None else problem.constraints.self_clearance
    return (f"{len(pairs.self_body_pairs)} self body pairs and {with_base} with the base link "
            f"(self margin {1e3 * margin:.2f} mm)")


def _approximation_lines(problem: Problem) -> list[str]:
    """One line per mesh or cone that obstacles stand in for: pieces and deviation."""
    lines, seen = [], set()
    for obstacle in problem.obstacles:
        a = obstacle.approximation
        if a is None or (a.get("source"), obstacle.name.split("/")[0]) in seen:
            continue
        seen.add((a.get("source"), obstacle.name.split("/")[0]))
        lines.append(f"obstacle {obstacle.name!r}: {a.get('source')} as {a.get('pieces')} convex piece(s) ({a.get('method')}), "
                     f"deviation {1000 * a.get('deviation', 0.0):.3f} mm (clearance is certified against the pieces), "
                     f"sticking out by <= {1000 * a.get('outside', 0.0):.3f} mm")
    return lines


def _run(problem: Problem, methods: list[str | None], out: str | None, threads: int | None, retiming: bool = False, jerk_limit=None,
         figures: str = "best", progress: Progress | None = None) -> int:
    progress = Progress() if progress is None else progress
    if progress.mode == "text":
        line = _robot_line(problem)
        if line:
            print(line)
        for line in _approximation_lines(problem):
            print(line)
    results = [_search(problem, m, threads, progress) for m in methods]
    for result in results:
        print(table(result))
        print()
    retimed = [None] * len(results)
    targets = [None if out is None else (out if len(results) == 1 else f"{out}/{r.method}") for r in results]
    if retiming:
        for n, (result, target) in enumerate(zip(results, targets)):
            status, retimed[n] = retime_search(result, target, jerk_limit)
            if status != 0:
                progress.answer(results, [[] for _ in results], status)
                return status
    if len(results) == 2:
        worst = max(abs(a.J_d - b.J_d) / abs(b.J_d) for a, b in zip(results[0].paths, results[1].paths))
        print(f"{results[0].method} vs {results[1].method}: largest relative difference of J_d* {worst:.2e}")
    outputs = [[] for _ in results]
    if out is not None:
        for result, target, timed, paths in zip(results, targets, retimed, outputs):
            written = write_results(result, target)
            print("wrote " + ", ".join(str(p) for p in written.values()))
            paths += [str(p) for p in written.values()]
            retimed_dir = None if timed is None else f"{target}/retimed"
            paths += _plot(written["json"], target, timed, retimed_dir, figures=figures, retimed_figures_dir=retimed_dir, progress=progress)
            progress.outputs(paths)
    status = 0 if all(r.best is not None for r in results) else EXIT_NO_PATH
    progress.answer(results, outputs, status)
    return status


def _plot(results_file, out, retimed=None, retimed_dir=None, data=None, figures: str = "best", retimed_figures_dir=None,
          progress: Progress | None = None) -> list[str]:
    """Viewer, report and then figures (``figures``: best, all, none) of a results file into
    ``out``, with progress on stderr (text mode; with ``retimed``: the time-optimal motions too,
    their figures from ``retimed_dir``, those missing drawn into ``retimed_figures_dir``, default
    ``out``). Returns the paths written."""
    from growpath.report import write_all

    began = time.perf_counter()
    data = load_results(results_file) if data is None else data
    talk = progress is None or progress.mode == "text"
    written = write_all(data, out, progress=lambda step: talk and print(f"plotting {out}: {step} ({time.perf_counter() - began:.1f} s)",
                                                                         file=sys.stderr, flush=True),
                        retimed=retimed, retimed_dir=retimed_dir, figures=figures, retimed_figures_dir=retimed_figures_dir)
    print("wrote " + ", ".join(str(p) for p in written.values()))
    return [str(p) for p in written.values()]


# ---------------------------------------------------------------------------------------------
# growpath retime, and solve/demo --retime (growpath.retime)


def add_retime_arguments(parser) -> None:
    """The options of ``growpath retime RESULT.json``."""
    parser.add_argument("results", help="results.json written by 'growpath solve' or 'growpath demo'")
    parser.add_argument("--out", help="folder for retimed.json, retimed_<path>.csv, the figures, and viewer.html and report.html "
                                      "(both timings of every path)")
    parser.add_argument("--torque-limit", help="comma-separated per-joint torque limits (default: the problem's tau^c)")
    parser.add_argument("--velocity-limit", help="comma-separated per-joint velocity limits (default: the problem's omega^c)")
    parser.add_argument("--acceleration-limit", help="comma-separated per-joint acceleration limits (default: none)")
    add_jerk_argument(parser)
    parser.add_argument("--grid", type=int, default=1000, help="grid intervals (default 1000)")
    parser.add_argument("--safety-factor", type=float, default=1.0, help="scale every limit by this factor in (0, 1]")
    add_figure_arguments(parser)


def add_figure_arguments(parser) -> None:
    """``--figures best|all|none`` and ``--no-figures`` (the same as ``--figures none``)."""
    parser.add_argument("--figures", choices=FIGURE_CHOICES, help="with --out: the figures of the best optimum of each homotopy "
                        "class (best, the default; of a seed search every path), of every optimum (all) or none; viewer.html "
                        "and report.html are written first in any case")
    parser.add_argument("--no-figures", action="store_true", help="the same as --figures none")


def figure_option(args) -> str:
    """The figures asked for by ``--figures`` / ``--no-figures``; ValueError if they contradict."""
    if args.no_figures and args.figures not in (None, "none"):
        raise ValueError(f"--no-figures: contradicts --figures {args.figures}")
    return "none" if args.no_figures else args.figures or "best"


def add_jerk_argument(parser) -> None:
    """``--jerk-limit`` (``growpath retime`` and ``growpath solve --retime``)."""
    parser.add_argument("--jerk-limit", help="comma-separated per-joint jerk limits, or 'problem' for the problem's zeta^c "
                                             "(default: none, TOPP-RA); the motion is then jerk-limited")


def jerk_option(text: str | None, dof: int | None = None):
    """The value of ``--jerk-limit`` for :func:`retime`: None, "problem" or per-joint numbers
    (``dof`` of them, if given); ValueError naming the option otherwise."""
    if text is None or text.strip() == "problem":
        return None if text is None else "problem"
    values = _numbers(text, "--jerk-limit")
    if dof is not None and len(values) != dof:
        raise ValueError(f"--jerk-limit: expected {dof} values (one per joint) or 'problem', got {text!r}")
    return values


def _numbers(text: str | None, option: str):
    if text is None:
        return None
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise ValueError(f"{option}: expected comma-separated numbers, got {text!r}") from None


def _show_retimed(retimed: list[RetimedTrajectory], best_label: str | None, out: str | None) -> None:
    """The minimum-time table; with ``out``, retimed.json and the CSVs (the figures come after the
    viewer and the report: :func:`growpath.report.write_all`)."""
    print(retime_table(retimed, best_label))
    if out is not None:
        written = write_retimed(retimed, out)
        print(f"wrote {len(written)} files to {out} (retimed.json, CSV per path)")


def _check_options(args) -> None:
    if args.grid < 1:
        raise ValueError(f"--grid: must be an integer >= 1, got {args.grid}")
    if not (0.0 < args.safety_factor <= 1.0):
        raise ValueError(f"--safety-factor: must be in (0, 1], got {args.safety_factor}")


def run_retime_command(args) -> int:
    """``growpath retime RESULT.json``: retime every path; one line and status 2 on bad input.
    With ``--out``, also viewer.html (both timings) and report.html (with Figs. 3-6) there."""
    try:
        _check_options(args)
        figures = figure_option(args)
        try:
            results = json.loads(Path(args.results).read_text())
        except FileNotFoundError:
            raise ValueError(f"{args.results}: file not found") from None
        except (UnicodeDecodeError, json.JSONDecodeError) as error:
            raise ValueError(f"{args.results}: not a results JSON file ({error})") from None
        if not isinstance(results, dict) or "problem" not in results or not isinstance(results.get("paths"), list) or not results["paths"]:
            raise ValueError(f"{args.results}: not a growpath results file (needs 'problem' and a non-empty 'paths')")
        options = dict(
            torque_limit=_numbers(args.torque_limit, "--torque-limit"), velocity_limit=_numbers(args.velocity_limit, "--velocity-limit"),
            acceleration_limit=_numbers(args.acceleration_limit, "--acceleration-limit"), grid=args.grid, safety_factor=args.safety_factor,
            jerk_limit=jerk_option(args.jerk_limit),
        )
        retimed = retime_results(results, **options)
        best = results.get("best")
        best_label = results["paths"][best]["label"] if isinstance(best, int) else None
        if args.out is not None:
            from growpath.scene import Scene

            Scene(results)  # the viewer's geometry: fails here, before anything is written
    except (OSError, ValueError, KeyError, TypeError, IndexError) as error:
        text = " ".join(str(error).split()) if not isinstance(error, KeyError) else f"missing field {error}"
        if not text.startswith("--") and args.results not in text:
            text = f"{args.results}: {text}"
        print(f"growpath: error: retime: {text}", file=sys.stderr)
        return EXIT_INPUT_ERROR
    _show_retimed(retimed, best_label, args.out)
    if args.out is not None:
        from growpath.report import write_all

        began = time.perf_counter()
        written = write_all(results, args.out, progress=lambda step: print(f"plotting {args.out}: {step} ({time.perf_counter() - began:.1f} s)",
                                                                             file=sys.stderr, flush=True),
                            retimed=retimed, retimed_dir=args.out, figures=figures)
        print(f"wrote {written['viewer']} (fixed-time and time-optimal motions) and {written['report']}")
    return 0


def retime_search(result, out: str | None, jerk_limit=None) -> tuple[int, list[RetimedTrajectory] | None]:
    """``growpath solve FILE --retime``: retime every path of a search with the problem's limits
    (and ``jerk_limit``, see :func:`retime`); writes ``out/retimed/`` (retimed.json and the CSVs;
    their figures come with the others', after the answer: :func:`growpath.report.write_all`).
    Returns (exit status, the retimed paths or None)."""
    try:
        retimed = [retime(p, result.problem, jerk_limit=jerk_limit) for p in result.paths]
    except ValueError as error:
        print(f"growpath: error: retime: {' '.join(str(error).split())}", file=sys.stderr)
        return EXIT_INPUT_ERROR, None
    _show_retimed(retimed, result.best.label if result.best is not None else None, None if out is None else f"{out}/retimed")
    return 0, retimed


def main(argv: list[str] | None = None) -> int:
    """The ``growpath`` command (also ``python -m growpath``): its exit status. An optional
    package that a command needs and is not installed (growpath.extras) is one line, status 2."""
    try:
        return _command(argv)
    except MissingExtra as error:
        print(f"growpath: error: {error}", file=sys.stderr)
        return EXIT_INPUT_ERROR


def _command(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="growpath", description=DESCRIPTION, epilog=EPILOG)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    solve = commands.add_parser("solve", help=HELP["solve"], epilog=EXIT_STATUS_HELP + ".")
    solve.add_argument("file", help="problem file (TOML)")
    demo = commands.add_parser("demo", help=HELP["demo"], epilog=EXIT_STATUS_HELP + ".")
    for sub, methods in ((solve, ["fast", "paper"]), (demo, ["fast", "paper", "both"])):
        sub.add_argument("--out", help="folder for results.json and best_trajectory.csv")
        sub.add_argument("--method", choices=methods, help="optimiser (default: the problem's; demo: both)")
        sub.add_argument("--threads", type=int, help="worker threads (0 = all cores)")
        add_figure_arguments(sub)
        add_progress_arguments(sub)
    solve.add_argument("--max-candidates", help="automatic search: screened candidates at most (integer >= 1)")
    solve.add_argument("--time-budget", help="automatic search: wall time budget in seconds (> 0)")
    solve.add_argument("--retime", action="store_true", help="also retime every path time-optimally under tau^c and omega^c")
    demo.add_argument("--no-retime", action="store_true", help="skip the time-optimal retiming of every path (done by default)")
    add_jerk_argument(solve)

    add_retime_arguments(commands.add_parser("retime", help=HELP["retime"]))
    from growpath.batch import add_batch_arguments

    add_batch_arguments(commands.add_parser("batch", help=HELP["batch"], epilog=EXIT_STATUS_HELP + "; 130 after Ctrl-C."))
    bench = commands.add_parser("bench", help=HELP["bench"])
    bench.add_argument("--quick", action="store_true", help="fewer repeats and smaller grids (CI)")
    plot = commands.add_parser("plot", help=HELP["plot"])
    plot.add_argument("results", help="results.json written by solve or demo")
    plot.add_argument("--out", help="folder for the figures, viewer.html and report.html (default: the results file's)")
    plot.add_argument("--retimed", help="retimed.json of these results (default: retimed/retimed.json beside the results file, if there)")
    add_figure_arguments(plot)
    export = commands.add_parser("export", help=HELP["export"])
    export.add_argument("results", help="results.json written by solve or demo")
    export.add_argument("--rate", type=float, help="control rate (Hz), e.g. 1000")
    export.add_argument("--out", help="folder for trajectory.csv, trajectory.json, joint_trajectory.yaml")
    export.add_argument("--path", default="best", help="the path to export: best (default) or a label")
    export.add_argument("--scene", help="also (or only) write the obstacles as a MoveIt planning scene YAML file")
    args = parser.parse_args(argv)
    if args.command in ("solve", "demo", "plot"):
        try:
            args.figures = figure_option(args)
        except ValueError as error:
            print(f"growpath: error: {error}", file=sys.stderr)
            return EXIT_INPUT_ERROR
    if args.command == "export":
        from growpath.export import ExportError, export_results, export_scene, read_results, scene_target, scene_text

        try:
            if (args.rate is None) != (args.out is None) or args.rate is None and args.scene is None:
                raise ExportError("<command line>", "--rate/--out", "give --rate and --out together (the trajectory "
                                  "files), --scene, or both", [args.rate, args.out])
            written = {}
            if args.scene is not None:  # checked before anything is written
                scene_target(args.scene)
                scene_text(read_results(args.results), args.results)
            if args.rate is not None:
                written = export_results(args.results, args.rate, args.out, args.path)
            if args.scene is not None:
                written["scene"] = export_scene(args.results, args.scene)
        except ExportError as error:
            print(f"growpath: error: {error}", file=sys.stderr)
            return EXIT_INPUT_ERROR
        print("wrote " + ", ".join(str(p) for p in written.values()))
        return 0
    if args.command == "plot":
        return _plot_command(args.results, args.out, args.retimed, figures=args.figures)
    if args.command == "retime":
        return run_retime_command(args)
    if args.command == "batch":
        from growpath.batch import run_batch_command

        return run_batch_command(args)
    if args.command == "bench":
        from growpath.bench import run as run_bench

        run_bench(quick=args.quick)
        return 0
    progress = Progress(progress_mode(args))
    if progress.mode != "json":
        return _solve_command(args, progress)
    with open(os.devnull, "w") as sink, contextlib.redirect_stdout(sink):  # stdout holds the JSON lines alone
        return _solve_command(args, progress)


def _solve_command(args, progress: Progress) -> int:
    """``growpath solve`` and ``growpath demo``."""
    try:
        if args.threads is not None and args.threads < 0:
            raise ProblemError("<command line>", "--threads", "must be an integer >= 0 (0 = all cores)", args.threads)
        jerk_limit = None
        if args.command == "solve":
            problem = _with_budgets(load_problem(args.file), args.max_candidates, args.time_budget)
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
        retiming = getattr(args, "retime", False) if args.command == "solve" else not args.no_retime
        problem = check_problem(problem, args.threads)  # start / goal postures (a pose's free IK branch) and sizes, before any output
        progress.robot(problem)
        return _run(problem, methods, args.out, args.threads, retiming=retiming, jerk_limit=jerk_limit, figures=args.figures,
                    progress=progress)
    except ProblemError as error:
        print(f"growpath: error: {error}", file=sys.stderr)
        return EXIT_INPUT_ERROR


def _plot_command(results: str, out: str | None, retimed_file: str | None = None, figures: str = "best") -> int:
    """``growpath plot``: every input is checked before anything is written; bad input gets one
    line on stderr and exit status 2."""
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
    except ProblemError as error:  # the results' problem refused, e.g. a URDF robot without growpath[urdf]: its own line
        return fail(f"{results}: {error}")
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
    _plot(results, target, retimed, retimed_dir, data=data, figures=figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
