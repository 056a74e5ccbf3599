"""Result files: the JSON of a whole search and the CSV of its best trajectory.

The JSON holds the problem (``Problem.to_dict()``), and for every path its label, seed points,
J_d, J_o, convergence, BFGS runs with their line-search histories, the hard-constraint report
(``constraints``: largest scaled violation per family, ``feasible``; null in the penalty mode),
the clearance certificate (``certificate``: ``certified``, ``min_clearance`` in m, a lower bound
on the Euclidean distance of every checked body pair over all of [0, T]; null when there are
no body pairs to check), the sampling ``samples`` actually used, the full coefficient matrix
(with the knot convention stated) and the trajectory at the l + 1 samples; ``robot`` holds the
joint names and, for a URDF robot, the collision-geometry conversion and its largest inflation. Files are written
to a temporary name and renamed, so a failed run never leaves a partial file.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import numpy as np

from growpath import __version__
from growpath.planner import KNOT_CONVENTION, BfgsRun, PathResult, SearchResult, Trajectory, _frozen, robot_model

__all__ = ["search_to_dict", "search_from_dict", "write_results", "load_results", "trajectory_csv"]


def _path_to_dict(path: PathResult) -> dict:
    t = path.trajectory
    return {
        "label": path.label,
        "combination": list(path.combination),
        "seeds": [s.tolist() for s in path.seeds],
        "J_d": path.J_d,
        "J_o": path.J_o,
        "converged": path.converged,
        "message": path.message,
        "bfgs_runs": path.bfgs_runs,
        "line_searches": list(path.line_searches),
        "runs": [
            {
                "obstacle_weight": r.obstacle_weight,
                "kind": r.kind,
                "status": r.status,
                "converged": r.converged,
                "message": r.message,
                "evaluations": r.evaluations,
                "history": {k: np.asarray(v).tolist() for k, v in r.history.items()},
            }
            for r in path.runs
        ],
        "free_coefficients": path.free.tolist(),
        "coefficients": path.coefficients.tolist(),
        "trajectory": {k: getattr(t, k).tolist() for k in ("t", "q", "qd", "qdd", "jerk", "tau")},
        "samples": path.samples,
        "constraints": _json_safe(path.constraints),
        "certificate": _json_safe(path.certificate),
    }


def _json_safe(d):
    """None, or the dict with infinite numbers as None (JSON has no infinity)."""
    if d is None:
        return None
    fix = lambda v: None if isinstance(v, float) and not np.isfinite(v) else _json_safe(v) if isinstance(v, dict) else v  # noqa: E731
    return {k: fix(v) for k, v in d.items()}


def _robot_to_dict(result: SearchResult) -> dict:
    """The robot's joint names and, for a URDF robot, how its collision geometry was converted."""
    problem = result.problem
    if problem.urdf is None:
        return {"name": problem.robot, "joint_names": list(robot_model(problem).joint_names)}
    arm = problem.urdf.load()
    return {"name": arm.name, "joint_names": list(arm.joint_names), "urdf": arm.file, "base": arm.base,
            "tip": arm.tip, "collision": arm.collision_summary()}


def search_to_dict(result: SearchResult) -> dict:
    """Everything of a search as plain JSON-ready data."""
    return {
        "robot": _robot_to_dict(result),
        "growpath_version": __version__,
        "method": result.method,
        "wall_time_s": result.wall_time,
        "best": result.best_index,
        "knot_convention": KNOT_CONVENTION,
        "problem": result.problem.to_dict(),
        "paths": [_path_to_dict(p) for p in result.paths],
    }


def trajectory_csv(path: PathResult) -> str:
    """The sampled trajectory as CSV: t, then q, qd, qdd, jerk, tau for each joint."""
    t = path.trajectory
    n = t.q.shape[1]
    header = ["t"] + [f"{name}{i + 1}" for name in ("q", "qd", "qdd", "jerk", "tau") for i in range(n)]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    for m in range(len(t.t)):
        writer.writerow([repr(float(t.t[m]))] + [repr(float(v)) for a in (t.q, t.qd, t.qdd, t.jerk, t.tau) for v in a[m]])
    return out.getvalue()


def _write_atomically(target: Path, text: str) -> None:
    temporary = target.with_name(f".{target.name}.partial")
    temporary.write_text(text)
    os.replace(temporary, target)


def write_results(result: SearchResult, out_dir: str | os.PathLike[str]) -> dict[str, Path]:
    """Writes ``results.json`` and, if a path converged, ``best_trajectory.csv`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = {"json": out / "results.json"}
    _write_atomically(written["json"], json.dumps(search_to_dict(result), indent=1))
    if result.best is not None:
        written["csv"] = out / "best_trajectory.csv"
        _write_atomically(written["csv"], trajectory_csv(result.best))
    return written


def load_results(file: str | os.PathLike[str]) -> dict:
    """A results JSON file as a dict (arrays as nested lists)."""
    return json.loads(Path(file).read_text())


def search_from_dict(data: dict) -> SearchResult:
    """A :class:`SearchResult` rebuilt from a results dict (as :func:`load_results` returns it),
    without solving anything: the inverse of :func:`search_to_dict` for what the dict holds."""
    from growpath.problem import problem_from_dict

    problem = problem_from_dict(data["problem"], source="<results>")
    paths = tuple(
        PathResult(
            label=str(p["label"]),
            combination=tuple(int(i) for i in p["combination"]),
            seeds=tuple(_frozen(s) for s in p["seeds"]),
            J_d=float(p["J_d"]),
            J_o=float(p["J_o"]),
            converged=bool(p["converged"]),
            message=str(p["message"]),
            runs=tuple(BfgsRun.from_dict(r) for r in p["runs"]),
            free=_frozen(p["free_coefficients"]),
            coefficients=_frozen(p["coefficients"]),
            trajectory=Trajectory.from_dict(p["trajectory"]),
            constraints=p.get("constraints"),
            certificate=p.get("certificate"),
            samples=p.get("samples"),
        )
        for p in data["paths"]
    )
    return SearchResult(problem, str(data["method"]), paths, data["best"], float(data.get("wall_time_s", 0.0)))
