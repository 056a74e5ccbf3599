"""Export a solved path for a controller: CSV and JSON at a control rate, and a ROS-style
JointTrajectory YAML.

    growpath export out/results.json --rate 1000 --out out/export [--path best|LABEL]
    growpath export out/results.json --scene out/cell.scene.yaml    (the obstacles, for MoveIt)

The path is resampled exactly from its B-spline coefficients in ``results.json`` (the convention
is the file's ``knot_convention``: uniform quintic B-splines on s = k t / T in [0, k], column c
the B-spline centred at s = c - 2, i.e. knots s_j = j - 5, j = 0 .. k + 10), evaluated with
scipy.interpolate.BSpline; velocities, accelerations and jerks are its derivatives times
(k / T)^order. The instants are t_j = j / rate for j = 0 .. floor(T rate), and T itself when it
is not on that grid, so the last point is always the goal.

Files written into the output folder (each written whole, then renamed):

- ``trajectory.csv``: ``t``, then ``q_<joint>``, ``qd_<joint>``, ``qdd_<joint>``, ``jerk_<joint>``
  per joint;
- ``trajectory.json``: ``rate_hz``, ``time``, ``joint_names``, ``t`` and the arrays
  ``positions``, ``velocities``, ``accelerations``, ``jerks`` (one row per instant), and where
  they came from (path label, combination, results file);
- ``joint_trajectory.yaml``: a ``trajectory_msgs/JointTrajectory`` message: ``header``
  (``frame_id`` empty, zero stamp), ``joint_names`` and ``points``, each with ``positions``,
  ``velocities``, ``accelerations``, an empty ``effort`` and ``time_from_start: {sec, nanosec}``.

``--scene FILE`` writes the problem's obstacles as a moveit_msgs/PlanningScene YAML in the
robot's base frame (growpath.problem.moveit.scene_yaml), which ``[scene] moveit = FILE`` reads back.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path

import numpy as np

__all__ = ["ExportError", "resample", "export_files", "joint_trajectory_yaml", "export_results", "export_scene",
           "read_results", "scene_target", "scene_text"]


class ExportError(ValueError):
    """A results file or option that cannot be exported: one line naming the file and field."""

    def __init__(self, file, field: str, what: str, value=None):
        self.file, self.field = str(file), field
        super().__init__(f"{file}: {field}: {' '.join(what.split())} (got {value!r})")


def _knots(k: int) -> np.ndarray:
    return np.arange(-5.0, k + 6.0)


def resample(coefficients, time: float, rate: float) -> dict:
    """The path of an n x (k+5) coefficient matrix at t_j = j / rate (and T): a dict of ``t``
    (m,) and ``q``, ``qd``, ``qdd``, ``jerk`` (m, n)."""
    from scipy.interpolate import BSpline

    c = np.asarray(coefficients, dtype=float)
    n, columns = c.shape
    k = columns - 5
    if k < 1:
        raise ValueError(f"a coefficient matrix needs k + 5 >= 6 columns, got {columns}")
    count = math.floor(time * rate + 1e-9)
    t = np.arange(count + 1) / rate
    if time - t[-1] > 1e-12 * max(1.0, time):
        t = np.append(t, time)
    t[-1] = min(t[-1], time)
    s = np.clip(t * (k / time), 0.0, float(k))
    spline = BSpline(_knots(k), c.T, 5, extrapolate=False)
    out = {"t": t}
    for order, key in enumerate(("q", "qd", "qdd", "jerk")):
        out[key] = (spline.derivative(order)(s) if order else spline(s)) * (k / time) ** order
    return out


def _path_of(results: dict, which: str, file) -> dict:
    paths = results.get("paths")
    if not isinstance(paths, list) or not paths:
        raise ExportError(file, "paths", "the results file holds no paths", None)
    if which == "best":
        best = results.get("best")
        if best is None:
            raise ExportError(file, "best", "no path converged; name one with --path LABEL", None)
        return paths[int(best)]
    for path in paths:
        if path.get("label") == which:
            return path
    labels = [p.get("label") for p in paths]
    raise ExportError(file, "paths", f"no path labelled {which!r} (labels: {labels})", which)


def _yaml_float(x: float) -> str:
    """A float that YAML 1.1 and 1.2 parsers read back exactly (a '.' in the mantissa and a
    signed exponent, as PyYAML requires)."""
    if not math.isfinite(x):
        return ".nan" if math.isnan(x) else (".inf" if x > 0 else "-.inf")
    text = repr(float(x))
    mantissa, _, exponent = text.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    if exponent and exponent[0] not in "+-":
        exponent = "+" + exponent
    return mantissa + ("e" + exponent if exponent else "")


def _yaml_string(text: str) -> str:
    return json.dumps(text)  # a JSON string is a valid YAML double-quoted scalar


def joint_trajectory_yaml(joint_names, t, q, qd, qdd, rate: float | None = None) -> str:
    """A trajectory_msgs/JointTrajectory message as YAML text."""
    row = lambda values: "[" + ", ".join(_yaml_float(v) for v in values) + "]"  # noqa: E731
    lines = [
        "header:",
        "  stamp: {sec: 0, nanosec: 0}",
        '  frame_id: ""',
        "joint_names: [" + ", ".join(_yaml_string(n) for n in joint_names) + "]",
        "points:",
    ]
    for j in range(len(t)):
        on_grid = rate is not None and abs(float(t[j]) - j / rate) <= 1e-12 * max(1.0, float(t[j]))
        nanoseconds = round(j * 1e9 / rate) if on_grid else round(float(t[j]) * 1e9)
        sec, nanosec = divmod(int(nanoseconds), 1_000_000_000)
        lines += [
            f"  - positions: {row(q[j])}",
            f"    velocities: {row(qd[j])}",
            f"    accelerations: {row(qdd[j])}",
            "    effort: []",
            f"    time_from_start: {{sec: {sec}, nanosec: {nanosec}}}",
        ]
    return "\n".join(lines) + "\n"


def _csv(joint_names, sampled) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["t"] + [f"{key}_{name}" for key in ("q", "qd", "qdd", "jerk") for name in joint_names])
    for j, t in enumerate(sampled["t"]):
        writer.writerow([repr(float(t))] + [repr(float(v)) for key in ("q", "qd", "qdd", "jerk") for v in sampled[key][j]])
    return out.getvalue()


def _write(target: Path, text: str) -> None:
    temporary = target.with_name(f".{target.name}.partial")
    temporary.write_text(text)
    os.replace(temporary, target)


def export_files(results: dict, rate: float, which: str = "best", file="<results>") -> dict[str, str]:
    """The export file contents (name -> text) of one path of a results dict."""
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        raise ExportError("<command line>", "--rate", "must be a positive number of samples per second (Hz)", rate)
    path = _path_of(results, which, file)
    try:
        problem = results["problem"]
        time = float(problem["motion"]["time"])
        coefficients = np.asarray(path["coefficients"], dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        raise ExportError(file, "problem", f"not a growpath results file: {exc}", None) from None
    n = coefficients.shape[0]
    names = results.get("robot", {}).get("joint_names") or [f"joint{i + 1}" for i in range(n)]
    if coefficients.ndim != 2 or len(names) != n:
        raise ExportError(file, "coefficients", f"expected {len(names)} rows (one per joint)", coefficients.shape)
    if time * rate > 1e8:
        raise ExportError("<command line>", "--rate", f"gives more than 1e8 samples over T = {time} s", rate)
    sampled = resample(coefficients, time, rate)
    source = {"results": str(file), "label": path.get("label"), "combination": path.get("combination")}
    document = {
        "rate_hz": rate, "time": time, "joint_names": list(names), **source,
        "knot_convention": results.get("knot_convention"),
        "t": sampled["t"].tolist(), "positions": sampled["q"].tolist(), "velocities": sampled["qd"].tolist(),
        "accelerations": sampled["qdd"].tolist(), "jerks": sampled["jerk"].tolist(),
    }
    return {
        "trajectory.csv": _csv(names, sampled),
        "trajectory.json": json.dumps(document, indent=1),
        "joint_trajectory.yaml": joint_trajectory_yaml(names, sampled["t"], sampled["q"], sampled["qd"], sampled["qdd"], rate),
    }


def export_results(results_file, rate: float, out_dir, which: str = "best") -> dict[str, Path]:
    """Reads ``results_file`` and writes the three export files into ``out_dir``; nothing is
    written if anything fails."""
    results = read_results(results_file)
    files = export_files(results, rate, which, results_file)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    for name, text in files.items():
        _write(out / name, text)
        written[name] = out / name
    return written


def scene_text(results: dict, file="<results>") -> str:
    """The problem's obstacles as a moveit_msgs/PlanningScene YAML, in the robot's base frame, and
    the objects the robot carries as its ``robot_state.attached_collision_objects``."""
    from growpath.problem.moveit import BUILTIN_BASE_FRAME, scene_yaml

    try:
        obstacles = results["problem"].get("obstacles", [])
        # A URDF robot's base link; a built-in robot's base frame is "world" (it has no links).
        frame = results.get("robot", {}).get("base") or BUILTIN_BASE_FRAME
        attached = results["problem"].get("robot", {}).get("attached", [])
        return scene_yaml(obstacles, frame, robot=str(results.get("robot", {}).get("name", "")), attached=attached)
    except (KeyError, TypeError, AttributeError, ValueError) as exc:
        raise ExportError(file, "problem.obstacles", f"cannot write them as a planning scene: {exc}", None) from None


def scene_target(scene_file) -> Path:
    """The scene file's path, which must name a file in an existing folder."""
    target = Path(scene_file)
    if target.is_dir() or not target.parent.is_dir():
        raise ExportError("<command line>", "--scene", "must be a file path in an existing folder", str(scene_file))
    return target


def export_scene(results_file, scene_file) -> Path:
    """Reads ``results_file`` and writes its obstacles to ``scene_file`` (whole, then renamed)."""
    text = scene_text(read_results(results_file), results_file)
    target = scene_target(scene_file)
    _write(target, text)
    return target


def read_results(results_file) -> dict:
    """A results JSON file as a dict (ExportError if it cannot be read)."""
    try:
        results = json.loads(Path(results_file).read_text())
    except FileNotFoundError:
        raise ExportError(results_file, "<file>", "file not found", str(results_file)) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ExportError(results_file, "<file>", f"cannot read a results JSON file: {exc}", str(results_file)) from None
    if not isinstance(results, dict):
        raise ExportError(results_file, "<document>", "not a growpath results file", type(results).__name__)
    return results
