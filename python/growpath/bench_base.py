"""One constrained local solve on real cells, this tree against a reference commit (issue 13).

The reference is commit 92b8edd (the state issue 13's figures were measured on), built in a
worktree of its own:

    git worktree add ../base-92b8edd 92b8edd
    cd ../base-92b8edd && cargo build --release -p growpath-python
    cp $CARGO_TARGET_DIR/release/lib_core.so python/growpath/_core.abi3.so

and found by ``GROWPATH_BENCH_BASE`` (its ``python`` folder; default ``../base-92b8edd/python``
beside this repository). Both trees run ``benchmarks/solve_worker.py`` (one solve and one
certificate per problem file, first combination, one thread) in child processes under this
interpreter, alternating round by round (the machine's speed drifts), on
``examples/panda_table.toml``, ``examples/ur5_cell.toml`` and the constrained cells of ``benchmarks/cells/``. The table has,
per cell, the median wall time of each tree and their ratio, line searches, cost evaluations,
exact pair evaluations per evaluation and the certificate's time, and J_d of both. This tree runs twice, with each constrained solver of
``[optimizer] constrained_solver`` (the SQP, the default, and the augmented Lagrangian), and each
has its rows.

A file the reference cannot read (a key added since, such as ``robot.locked_joints``) is replaced,
for both trees, by the reference's own version of it (the same path in the reference worktree),
so that both solve the same problem; the table names such a cell "(92b8edd's file)". A file
either tree cannot solve gets a row saying so.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
WORKER = REPO / "benchmarks" / "solve_worker.py"
DEFAULT_BASE = REPO.parent / "base-92b8edd" / "python"


def base_tree() -> Path | None:
    """The reference tree's python folder, if it is built."""
    path = Path(os.environ.get("GROWPATH_BENCH_BASE", DEFAULT_BASE))
    return path if any((path / "growpath").glob("_core*.so")) else None


def cells() -> list[Path]:
    """examples/panda_table.toml, examples/ur5_cell.toml and the cells of benchmarks/cells/ with
    hard constraints."""
    files = [REPO / "examples" / "panda_table.toml", REPO / "examples" / "ur5_cell.toml"] + sorted((REPO / "benchmarks" / "cells").glob("*.toml"))
    return [f for f in files if f.is_file() and "[constraints]" in f.read_text()]


SOLVERS = ("augmented", "sqp")


def _run(python_path: Path, files: list[Path], *flags: str) -> list[dict]:
    env = dict(os.environ, PYTHONPATH=str(python_path), RAYON_NUM_THREADS="1")
    out = subprocess.run([sys.executable, str(WORKER), *flags, *map(str, files)], env=env, check=True, capture_output=True, text=True, cwd=REPO)
    return [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]


def readable_files(base: Path, files: list[Path]) -> list[Path]:
    """`files`, each one the reference tree cannot read replaced by the reference's own version
    of it (dropped where it has none)."""
    out = []
    for f, result in zip(files, _run(base, files, "--check")):
        if result["error"] is None:
            out.append(f)
            continue
        own = base.parent / f.resolve().relative_to(REPO)
        if own.is_file() and not _run(base, [own], "--check")[0]["error"]:
            out.append(own)
    return out


def cell_name(file: str) -> str:
    path = Path(file).resolve()
    return path.stem if path.is_relative_to(REPO) else f"{path.stem} (92b8edd's file)"


def measure(rounds: int = 3, files: list[Path] | None = None) -> dict:
    """{"base": [[per file] per round], "augmented": ..., "sqp": ...} or {"skipped": why}."""
    base = base_tree()
    if base is None:
        return {"skipped": f"reference tree not built (set GROWPATH_BENCH_BASE; see {__name__}'s docstring)"}
    files = readable_files(base, cells() if files is None else files)
    runs = {"base": [], **{solver: [] for solver in SOLVERS}}
    for _ in range(rounds):
        runs["base"].append(_run(base, files))
        for solver in SOLVERS:
            runs[solver].append(_run(REPO / "python", files, "--solver", solver))
    return runs


def _median(runs: list[list[dict]], i: int, key: str):
    values = [r[i][key] for r in runs if r[i].get(key) is not None]
    return statistics.median(values) if values else None


def rows(rounds: int = 3):
    """The bench table's rows: (section, measure, ours, reference, ratio, goal, met) tuples."""
    runs = measure(rounds)
    if "skipped" in runs:
        return [("10 local solve", "one constrained local solve vs 92b8edd", "skipped", runs["skipped"], "", ">= 8x", "")]
    out = []
    for solver in SOLVERS:
        out += _solver_rows(runs, solver, rounds)
    return out


def _solver_rows(runs: dict, solver: str, rounds: int) -> list[tuple]:
    """The rows of this tree with one constrained solver against the reference."""
    section = f"10 local solve ({solver})"
    out = []
    ratios = []
    for i, first in enumerate(runs[solver][0]):
        name = cell_name(first["file"])
        b = runs["base"][0][i]
        if "error" in first or "error" in b:
            which, error = ("ours", first["error"]) if "error" in first else ("92b8edd", b["error"])
            out.append((section, f"{name}: {which} cannot solve it: {error}", "", "", "", ">= 8x, J_d within 1 %", "no" if which == "ours" else ""))
            continue
        ours = _median(runs[solver], i, "solve") + _median(runs[solver], i, "certify")
        base = _median(runs["base"], i, "solve") + _median(runs["base"], i, "certify")
        ratio = base / ours
        ratios.append(ratio)
        evaluations = _median(runs[solver], i, "evaluations")
        pairs = _median(runs[solver], i, "pair_evaluations")
        j_d, j_base = first["J_d"], b["J_d"]
        what = (f"{name}: one local solve + certificate (hard limits, margin); ours {first['line_searches']} line searches or SQP steps, "
                f"{evaluations:.0f} evaluations, {'-' if pairs is None else f'{pairs / evaluations:.1f}'} exact pair evaluations per evaluation, "
                f"certificate {1e3 * _median(runs[solver], i, 'certify'):.1f} ms (certified {first['certified']}, {1e3 * first['min_clearance']:.2f} mm); "
                f"92b8edd {b['line_searches']} line searches, {b['evaluations']} evaluations, certificate {1e3 * _median(runs['base'], i, 'certify'):.1f} ms "
                f"({1e3 * b['min_clearance']:.2f} mm); J_d {j_d:.5g} vs {j_base:.5g} ({100 * (j_d - j_base) / j_base:+.2f} %), "
                f"converged {first['converged']} / {b['converged']}")
        met = ratio >= 8.0 and first["converged"] and first["certified"] and j_d <= 1.01 * j_base
        out.append((section, what, f"{ours:.3f} s", f"{base:.3f} s", f"{ratio:.2f}x", ">= 8x, J_d within 1 %", "yes" if met else "no"))
    if ratios:
        out.append((section, f"geometric mean over {len(ratios)} cells, {rounds} interleaved rounds", "", "",
                    f"{statistics.geometric_mean(ratios):.2f}x", ">= 8x", "yes" if min(ratios) >= 8.0 else "no"))
    return out


if __name__ == "__main__":
    for row in rows(int(sys.argv[1]) if len(sys.argv) > 1 else 3):
        print(" | ".join(row))
