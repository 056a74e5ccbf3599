"""How long `growpath solve --out` keeps the user waiting after the search: per cell of
benchmarks/cells/ (or the cells given), the automatic search's wall time (2 threads), then from the
search's end the time until results.json, viewer.html and report.html are written (the answer)
and until the figures are (and the report again with them), with ``--figures best`` (each class's
best optimum, the default) and ``--figures all`` (every optimum).

Each measurement runs in a fresh process, as the command does: the steps of growpath.cli's
``solve --out`` (write_results, then growpath.report.write_all on the file just written), so
matplotlib's import is paid where the command pays it, after the answer.

    .venv/bin/python benchmarks/output_timing.py [ROUNDS] [CELL.toml ...]

ROUNDS (default 1) repeats every cell and mode in interleaved rounds and prints the medians.
"""

import json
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
outputs = write_all(data, sys.argv[2], figures=sys.argv[3])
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


def measure(cell: Path, figures: str) -> dict:
    """One fresh process: the cell's search and its outputs with ``--figures figures``."""
    with tempfile.TemporaryDirectory(prefix="growpath-output-timing-") as out:
        run = subprocess.run([sys.executable, "-c", CHILD, str(cell), out, figures], capture_output=True, text=True)
        if run.returncode != 0:
            raise RuntimeError(f"{cell.name} ({figures}): {run.stderr.strip().splitlines()[-1] if run.stderr.strip() else run.returncode}")
        return json.loads(run.stdout.strip().splitlines()[-1])


def main(argv: list[str]) -> None:
    rounds = int(argv[0]) if argv and argv[0].isdigit() else 1
    cells = [Path(a) for a in argv[1 if argv and argv[0].isdigit() else 0:]] or sorted(CELLS.glob("*.toml"))
    modes = ("best", "all")
    runs = {(c, m): [] for c in cells for m in modes}
    for _ in range(rounds):
        for cell in cells:
            for mode in modes:
                runs[cell, mode].append(measure(cell, mode))
    median = lambda values: statistics.median(values) if values else float("nan")  # noqa: E731
    print(f"output timing, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {rounds} round(s), medians; seconds from the search's end")
    header = (f"{'cell':<16} {'optima':>6} {'classes':>7} {'search':>7} | {'--figures best: answer':>22} {'figures':>13} {'drawn':>5} | "
              f"{'--figures all: answer':>21} {'figures':>13} {'drawn':>5}")
    print(header)
    print("-" * len(header))
    for cell in cells:
        best, every = runs[cell, "best"], runs[cell, "all"]
        cols = [f"{cell.stem:<16}", f"{best[0]['optima']:>6}", f"{best[0]['classes']:>7}", f"{median([r['search'] for r in best + every]):>7.2f}"]
        for width, values in ((22, best), (21, every)):
            answer = f"{median([r['answer'] for r in values]):.2f} ({median([r['answer_cpu'] for r in values]):.2f})"
            figures = f"{median([r['figures'] for r in values]):.2f} ({median([r['figures_cpu'] for r in values]):.2f})"
            cols.append(f"| {answer:>{width}} {figures:>13} {values[0]['drawn']:>5}")
        print(" ".join(cols))
    print("seconds of wall time (CPU time of the process in brackets); search: the automatic search on 2 threads; answer: from its end "
          "to results.json, viewer.html and report.html written; figures: to Figs. 3-6 (PNG + SVG) and the report again with them; "
          "drawn: the paths the figures draw")


if __name__ == "__main__":
    main(sys.argv[1:])
