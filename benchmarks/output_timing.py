"""How long `growpath solve --out` keeps the user waiting after the search: per cell of
benchmarks/cells/ (or the cells given), the automatic search's wall time (2 threads), then from the
search's end the time until results.json, viewer.html and report.html are written (the answer)
and until the figures are (and the report again with them), with ``--figures best`` (each class's
best optimum, the default) and ``--figures all`` (every optimum).

Each measurement runs in a fresh process, as the command does: the steps of growpath.cli's
``solve --out`` (write_results, then growpath.report.write_all on the file just written), so
matplotlib's import is paid where the command pays it, after the answer.

    .venv/bin/python benchmarks/output_timing.py [--baseline PYTHON_DIR] [ROUNDS] [CELL.toml ...]

ROUNDS (default 1) repeats every cell and mode in interleaved rounds and prints the medians.
``--baseline`` runs the same steps under another build's ``python`` folder too (the package of
an older commit with this build's ``_core`` copied in, e.g. ``git archive COMMIT python/growpath |
tar -x -C DIR``: the output code is pure Python), in the same rounds, and prints the ratios:
before classes first, the figures of every optimum came first and the viewer and report after
them, so its answer and its figures are one time.
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CELLS = Path(__file__).resolve().parent / "cells"

CHILD = r"""
import json, sys, time
import growpath
from growpath.problem import load_problem
from growpath.report import write_all
from growpath.results import load_results, write_results

problem = load_problem(sys.argv[1])
began = time.perf_counter()
result = growpath.automatic_search(problem, threads=2)
searched, searched_cpu = time.perf_counter(), time.process_time()
written = write_results(result, sys.argv[2])
data = load_results(written["json"])
# results.json written and read back, as the command does
before_all, before_all_cpu = time.perf_counter() - searched, time.process_time() - searched_cpu
outputs = write_all(data, sys.argv[2], figures=sys.argv[3] if sys.argv[3] != "baseline" else True)
if not hasattr(outputs, "answer_seconds"):  # a build before classes first: everything at once
    wall, cpu = time.perf_counter() - searched, time.process_time() - searched_cpu
    print(json.dumps({"search": searched - began, "answer": wall, "figures": wall, "answer_cpu": cpu, "figures_cpu": cpu,
                      "optima": len(result.paths), "classes": len({p.path_class for p in result.paths}), "drawn": len(result.paths)}))
    sys.exit(0)
print(json.dumps({
    "search": searched - began,
    "answer": before_all + outputs.answer_seconds,
    "figures": None if outputs.figure_seconds is None else before_all + outputs.figure_seconds,
    "answer_cpu": before_all_cpu + outputs.answer_cpu_seconds,
    "figures_cpu": None if outputs.figure_cpu_seconds is None else before_all_cpu + outputs.figure_cpu_seconds,
    "optima": len(result.paths),
    "classes": len({p.path_class for p in result.paths}),
    "drawn": len(outputs.figure_paths),
}))
"""


def measure(cell: Path, figures: str, baseline: str | None = None) -> dict:
    """One fresh process: the cell's search and its outputs with ``--figures figures`` ("baseline":
    the build in ``baseline``, its default figures)."""
    env = dict(os.environ, PYTHONPATH=baseline) if figures == "baseline" else None
    with tempfile.TemporaryDirectory(prefix="growpath-output-timing-") as out:
        run = subprocess.run([sys.executable, "-c", CHILD, str(cell), out, figures], capture_output=True, text=True, env=env)
        if run.returncode != 0:
            raise RuntimeError(f"{cell.name} ({figures}): {run.stderr.strip().splitlines()[-1] if run.stderr.strip() else run.returncode}")
        return json.loads(run.stdout.strip().splitlines()[-1])


def main(argv: list[str]) -> None:
    baseline = None
    if argv[:1] == ["--baseline"]:
        baseline, argv = argv[1], argv[2:]
    rounds = int(argv[0]) if argv and argv[0].isdigit() else 1
    cells = [Path(a) for a in argv[1 if argv and argv[0].isdigit() else 0:]] or sorted(CELLS.glob("*.toml"))
    modes = ("best", "all") + (("baseline",) if baseline else ())
    runs = {(c, m): [] for c in cells for m in modes}
    for _ in range(rounds):
        for cell in cells:
            for mode in modes:
                runs[cell, mode].append(measure(cell, mode, baseline))
    median = lambda values: statistics.median(values) if values else float("nan")  # noqa: E731
    print(f"output timing, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {rounds} round(s), medians; seconds from the search's end")
    header = (f"{'cell':<16} {'optima':>6} {'classes':>7} {'search':>7} | {'--figures best: answer':>22} {'figures':>13} {'drawn':>5} | "
              f"{'--figures all: answer':>21} {'figures':>13} {'drawn':>5}"
              + (f" | {'baseline: all written':>21} {'ratio: answer':>14} {'figures':>12}" if baseline else ""))
    print(header)
    print("-" * len(header))
    for cell in cells:
        best, every = runs[cell, "best"], runs[cell, "all"]
        cols = [f"{cell.stem:<16}", f"{best[0]['optima']:>6}", f"{best[0]['classes']:>7}", f"{median([r['search'] for r in best + every]):>7.2f}"]
        for width, values in ((22, best), (21, every)):
            answer = f"{median([r['answer'] for r in values]):.2f} ({median([r['answer_cpu'] for r in values]):.2f})"
            figures = f"{median([r['figures'] for r in values]):.2f} ({median([r['figures_cpu'] for r in values]):.2f})"
            cols.append(f"| {answer:>{width}} {figures:>13} {values[0]['drawn']:>5}")
        if baseline:
            old = runs[cell, "baseline"]
            total = median([r["answer"] for r in old])
            written = f"{total:.2f} ({median([r['answer_cpu'] for r in old]):.2f})"
            cpu = median([r["answer_cpu"] for r in old])
            answer = f"{total / median([r['answer'] for r in best]):.1f}x ({cpu / median([r['answer_cpu'] for r in best]):.1f}x)"
            figures = f"{total / median([r['figures'] for r in best]):.1f}x ({cpu / median([r['figures_cpu'] for r in best]):.1f}x)"
            cols.append(f"| {written:>21} {answer:>14} {figures:>12}")
        print(" ".join(cols))
    print("seconds of wall time (CPU time of the process in brackets); search: the automatic search on 2 threads; answer: from its end "
          "to results.json, viewer.html and report.html written; figures: to Figs. 3-6 (PNG + SVG) and the report again with them; "
          "drawn: the paths the figures draw" + ("; ratio: the baseline's time to all its outputs over this build's to the answer "
                                                 "and to the figures (--figures best)" if baseline else ""))


if __name__ == "__main__":
    main(sys.argv[1:])
