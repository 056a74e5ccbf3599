"""The URDF import cache (growpath.cache): whole-process wall time of `growpath solve CELL` and of
reading the problem alone, with an empty cache (the first run of a problem: meshes loaded, hulls
and circumscribed polytopes computed) and with the cache the first run wrote, side by side in one
run, in interleaved rounds (this machine's load drifts).

    .venv/bin/python benchmarks/urdf_cache.py [--rounds 3] [CELL ...]

Default cells: benchmarks/cells/panda_wall.toml (a search of about a second) and ur5_wall.toml.
Each round uses a fresh cache folder (GROWPATH_CACHE_DIR) for the first run and the same folder
for the second; the median over the rounds is printed with the ratio first / second.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEFAULT_CELLS = [HERE / "cells" / "panda_wall.toml", HERE / "cells" / "ur5_wall.toml"]
READ_ONLY = "import sys; from growpath.problem import load_problem; load_problem(sys.argv[1])"


def timed(command: list[str], cache: str) -> float:
    began = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, env={**os.environ, "GROWPATH_CACHE_DIR": cache})
    return time.perf_counter() - began


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("cells", nargs="*", type=Path, default=DEFAULT_CELLS)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    commands = {}
    for cell in args.cells:
        commands[f"{cell.stem}: read the problem"] = [sys.executable, "-c", READ_ONLY, str(cell)]
        commands[f"{cell.stem}: growpath solve --quiet"] = [sys.executable, "-m", "growpath", "solve", str(cell), "--quiet"]
    times = {name: ([], []) for name in commands}
    for _ in range(args.rounds):
        for name, command in commands.items():
            with tempfile.TemporaryDirectory() as cache:
                first = timed(command, cache)
                second = timed(command, cache)
            times[name][0].append(first)
            times[name][1].append(second)
    print(f"{'':44s} {'first run':>10s} {'second run':>11s} {'ratio':>7s}   (median of {args.rounds} rounds, wall s)")
    for name, (first, second) in times.items():
        a, b = statistics.median(first), statistics.median(second)
        print(f"{name:44s} {a:10.2f} {b:11.2f} {a / b:6.2f}x")
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
