"""Time-optimal motion along a solved path: the future work of Park (1997), section 6.

    >>> import growpath
    >>> from growpath.retime import retime
    >>> problem = growpath.paper_example()
    >>> best = growpath.global_search(problem).best
    >>> r = retime(best, problem)              # the problem's tau^c and omega^c as limits
    >>> round(r.total_time, 3), r.feasible
    (0.404, True)

With the geometric path q(s) of a solution fixed (its quintic B-spline, s in [0, k] the paper's
path parameter), the time law s(t) is chosen to reach the end as fast as the limits allow:
``|tau_i| <= torque_limit_i`` (full inverse dynamics along the path), ``|qd_i| <= velocity_limit_i``
and optionally ``|qdd_i| <= acceleration_limit_i``, at rest (or a given path speed) at both ends.
The numerics are the native core's (``growpath._core.retime``, Rust module ``retiming``):
TOPP-RA (Pham & Pham 2018) with an exact 2-D LP; see that module for the method. Jerk limits are
added by ``jerk_limit``: then the time law is smooth (``x = sdot^2`` a cubic B-spline in s) and
solved by convex-concave iterations (Rust module ``jerk_retiming``), since TOPP-RA's joint
acceleration jumps at its grid points and its jerk is impulsive.

The limits are enforced at ``checks_per_interval`` points of each of the ``grid`` intervals; the
returned samples are the exact piecewise motion, so the torques recomputed from them by
``_core.rnea`` meet the limits densely to about 0.04 % (9 checks), or exactly with a
``safety_factor`` slightly below 1.

This module is the retiming API only: the command ``growpath retime`` and ``solve --retime`` are
:mod:`growpath.cli`'s, the figures of a retimed path :func:`growpath.figures.retime_figures`.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from growpath import _core
from growpath.planner import PathResult, _frozen, robot_model
from growpath.problem import Problem, problem_from_dict

__all__ = ["RetimingError", "RetimedTrajectory", "retime", "retime_results", "retime_table", "retime_table_data", "write_retimed",
           "load_retimed"]


class RetimingError(ValueError):
    """No motion along the path meets the limits. ``joint`` (1-based, or None), ``s`` (path
    parameter in [0, k]) and ``t`` (time of the original fixed-time path) say where, if known."""

    def __init__(self, message: str, joint: int | None = None, s: float | None = None, t: float | None = None, label: str | None = None):
        super().__init__(message if label is None else f"path {label!r}: {message}")
        self.joint, self.s, self.t, self.label = joint, s, t, label


@dataclass(frozen=True)
class RetimedTrajectory:
    """The time-optimal motion along one path.

    Grid (``grid + 1`` points): ``s``, ``sd`` (path speed), ``sdd`` (path acceleration, constant on
    ``[s_i, s_i+1]``; the last entry repeats the last interval's), ``t_grid``, the controllable
    set's upper speed ``sd_controllable`` and the maximum-velocity curve ``sd_max`` (the limits at
    each s alone; inf where they do not bound the speed). Samples: ``t`` (m,), ``q``, ``qd``,
    ``qdd``, ``tau`` (m, n), ``sample_s`` (m,). ``limits`` holds the torque, velocity and
    acceleration limits used (inf = none), and ``jerk`` if jerk limits were set.

    Jerk-limited motions (``jerk_limit``) also have the joint jerks ``qddd`` (m, n), the minimum
    time without jerk limits ``time_without_jerk`` and that motion's ``sd_without_jerk`` on the
    grid (the controllable set and the maximum-velocity curve are also that motion's); the grid's
    ``sdd`` is then the secant of sdot^2 on every interval; ``limit_ratios`` is the largest ratio
    to each limit (``torque``, ``velocity``, ``acceleration``, ``jerk``; 0 for none) of the final
    law at 64 points per B-spline interval."""

    label: str
    J_d: float | None
    feasible: bool
    message: str
    total_time: float
    original_time: float
    knot_intervals: int
    limits: dict = field(repr=False)
    s: np.ndarray = field(repr=False)
    sd: np.ndarray = field(repr=False)
    sdd: np.ndarray = field(repr=False)
    t_grid: np.ndarray = field(repr=False)
    sd_controllable: np.ndarray = field(repr=False)
    sd_max: np.ndarray = field(repr=False)
    t: np.ndarray = field(repr=False)
    sample_s: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)
    qd: np.ndarray = field(repr=False)
    qdd: np.ndarray = field(repr=False)
    tau: np.ndarray = field(repr=False)
    qddd: np.ndarray | None = field(default=None, repr=False)
    time_without_jerk: float | None = None
    sd_without_jerk: np.ndarray | None = field(default=None, repr=False)
    limit_ratios: dict | None = field(default=None, repr=False)

    @property
    def file_stem(self) -> str:
        """The label as a file-name stem (``retimed_<stem>.csv``, the figures' ``retime_<stem>_*``)."""
        return re.sub(r"[^A-Za-z0-9]+", "_", self.label).strip("_") or "path"

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in ("label", "J_d", "feasible", "message", "total_time", "original_time", "knot_intervals")}
        d["limits"] = {k: [None if not np.isfinite(x) else float(x) for x in v] for k, v in self.limits.items()}
        d["grid"] = {k: _json_list(getattr(self, k)) for k in ("s", "sd", "sdd", "t_grid", "sd_controllable", "sd_max")}
        d["trajectory"] = {"t": self.t.tolist(), "s": self.sample_s.tolist(), **{k: getattr(self, k).tolist() for k in ("q", "qd", "qdd", "tau")}}
        if self.qddd is not None:
            d["time_without_jerk"] = self.time_without_jerk
            if self.limit_ratios is not None:
                d["limit_ratios"] = dict(self.limit_ratios)
            d["grid"]["sd_without_jerk"] = _json_list(self.sd_without_jerk)
            d["trajectory"]["qddd"] = self.qddd.tolist()
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "RetimedTrajectory":
        """The inverse of :meth:`to_dict` (an entry of ``retimed.json``)."""
        inf = lambda v: [float("inf") if x is None else float(x) for x in v]  # noqa: E731
        limits = {k: inf(v) for k, v in d["limits"].items()}
        grid, tr = d.get("grid", {}), d.get("trajectory", {})
        n = len(limits.get("torque", []))
        g = lambda key: _frozen(inf(grid.get(key, [])))  # noqa: E731
        a = lambda key: _frozen(np.asarray(tr.get(key, []), dtype=float).reshape(-1, n))  # noqa: E731
        return cls(label=str(d["label"]), J_d=None if d.get("J_d") is None else float(d["J_d"]), feasible=bool(d["feasible"]),
                   message=str(d.get("message", "")), total_time=float(d["total_time"]) if d.get("total_time") is not None else float("inf"),
                   original_time=float(d["original_time"]), knot_intervals=int(d["knot_intervals"]), limits=limits,
                   s=g("s"), sd=g("sd"), sdd=g("sdd"), t_grid=g("t_grid"), sd_controllable=g("sd_controllable"), sd_max=g("sd_max"),
                   t=_frozen(tr.get("t", [])), sample_s=_frozen(tr.get("s", [])), q=a("q"), qd=a("qd"), qdd=a("qdd"), tau=a("tau"),
                   qddd=a("qddd") if "qddd" in tr else None,
                   time_without_jerk=None if d.get("time_without_jerk") is None else float(d["time_without_jerk"]),
                   sd_without_jerk=g("sd_without_jerk") if "sd_without_jerk" in grid else None,
                   limit_ratios=None if d.get("limit_ratios") is None else {k: float(v) for k, v in d["limit_ratios"].items()})

    def csv(self) -> str:
        """The sampled trajectory: t, s, then q, qd, qdd, tau (and qddd if jerk-limited) for each joint."""
        n = self.q.shape[1]
        names, arrays = ["q", "qd", "qdd", "tau"], [self.q, self.qd, self.qdd, self.tau]
        if self.qddd is not None:
            names.append("qddd")
            arrays.append(self.qddd)
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(["t", "s"] + [f"{name}{i + 1}" for name in names for i in range(n)])
        for m in range(len(self.t)):
            writer.writerow([repr(float(self.t[m])), repr(float(self.sample_s[m]))] + [repr(float(v)) for a in arrays for v in a[m]])
        return out.getvalue()


def _json_list(a: np.ndarray) -> list:
    return [None if not np.isfinite(x) else float(x) for x in np.asarray(a, dtype=float)]


def _limit(value, default, n: int, name: str) -> list[float]:
    if value is None:
        value = default
    if value is None:
        return [float("inf")] * n
    v = np.broadcast_to(np.asarray(value, dtype=float), (n,)) if np.ndim(value) == 0 else np.asarray(value, dtype=float)
    if v.shape != (n,):
        raise ValueError(f"{name}: expected a number or {n} values (one per joint), got {list(np.ravel(value))}")
    return [float(x) for x in v]


def _path_parts(path: PathResult | Mapping[str, Any]) -> tuple[np.ndarray, str, float | None]:
    if isinstance(path, PathResult):
        return np.asarray(path.coefficients, dtype=float), path.label, path.J_d
    if isinstance(path, Mapping) and "coefficients" in path:
        return np.asarray(path["coefficients"], dtype=float), str(path.get("label", "path")), (float(path["J_d"]) if path.get("J_d") is not None else None)
    raise TypeError("path: expected a PathResult or a results-file path entry with 'coefficients'")


def retime(path: PathResult | Mapping[str, Any], problem: Problem | Mapping[str, Any], torque_limit=None, velocity_limit=None,
           acceleration_limit=None, grid: int = 1000, samples: int = 1001, start_speed: float = 0.0, end_speed: float = 0.0,
           safety_factor: float = 1.0, checks_per_interval: int = 9, sample_times: Sequence[float] | None = None,
           raise_on_infeasible: bool = True, jerk_limit=None, jerk_intervals: int = 200) -> RetimedTrajectory:
    """The time-optimal motion along ``path`` (a :class:`PathResult` or an entry of a results
    file's ``paths``) of ``problem`` (a :class:`Problem` or a results file's ``problem`` dict).

    Limits: a number (every joint) or one value per joint, ``inf`` for none. ``torque_limit`` and
    ``velocity_limit`` default to the problem's tau^c and omega^c, ``acceleration_limit`` to none.
    ``start_speed``/``end_speed`` are path speeds sdot (s per second; the original motion runs at
    sdot = k / T). Infeasible limits raise :class:`RetimingError` naming the joint and the place
    (or, with ``raise_on_infeasible=False``, give a result with ``feasible=False``).

    ``jerk_limit`` (default none: TOPP-RA): a number, one value per joint, or ``"problem"`` for the
    problem's zeta^c (the paper's jerk normaliser, Table 1). The motion is then jerk-limited, with
    the time law a cubic B-spline of ``jerk_intervals`` intervals (see :class:`RetimedTrajectory`).
    The end speeds are held exactly, so the joint velocity at an end is ``q_s * speed`` (the
    problem's boundary velocity for ``speed = k / T``); the joint acceleration there,
    ``q_s * sddot + q_ss * speed**2``, is left to the optimisation (``sddot`` free), so it is not
    the problem's boundary acceleration in general. At an end where the path is at rest
    (``q_s = 0``, as the planner's paths from and to rest) with speed 0 the joints stop whatever
    sdot is, and sdot is left free there (the faster start, as before). End speeds that the
    limits cannot accommodate raise :class:`RetimingError` naming the end (and the joint).
    """
    if not isinstance(problem, Problem):
        problem = problem_from_dict(problem, source="<results problem>")
    coefficients, label, J_d = _path_parts(path)
    n = problem.dof
    limits = {
        "torque": _limit(torque_limit, problem.limits.torque, n, "torque_limit"),
        "velocity": _limit(velocity_limit, problem.limits.velocity, n, "velocity_limit"),
        "acceleration": _limit(acceleration_limit, None, n, "acceleration_limit"),
    }
    if isinstance(jerk_limit, str):
        if jerk_limit != "problem":
            raise ValueError(f"jerk_limit: expected a number, {n} values or 'problem', got {jerk_limit!r}")
        jerk_limit = problem.limits.jerk
    if jerk_limit is not None:
        limits["jerk"] = _limit(jerk_limit, None, n, "jerk_limit")
    out = _core.retime(
        robot_model(problem), coefficients.tolist(), float(problem.time), limits["torque"], limits["velocity"], limits["acceleration"],
        grid=int(grid), start_speed=float(start_speed), end_speed=float(end_speed), safety_factor=float(safety_factor),
        checks_per_interval=int(checks_per_interval), samples=int(samples), sample_times=None if sample_times is None else [float(t) for t in sample_times],
        jerk=limits.get("jerk"), jerk_intervals=int(jerk_intervals),
    )
    k = coefficients.shape[1] - 5
    if not out["feasible"]:
        joint = None if out["joint"] is None else int(out["joint"]) + 1
        if raise_on_infeasible:
            raise RetimingError(out["message"], joint, out["s"], out["t"], label)
        empty = _frozen(np.zeros(0))
        nothing = _frozen(np.zeros((0, n)))
        return RetimedTrajectory(label, J_d, False, out["message"], float("inf"), float(problem.time), k, limits,
                                 empty, empty, empty, empty, empty, empty, empty, empty, nothing, nothing, nothing, nothing)
    return RetimedTrajectory(
        label=label, J_d=J_d, feasible=True, message=out["message"], total_time=float(out["total_time"]),
        original_time=float(problem.time), knot_intervals=k, limits=limits,
        s=_frozen(out["s"]), sd=_frozen(out["sd"]), sdd=_frozen(out["sdd"]), t_grid=_frozen(out["t"]),
        sd_controllable=_frozen(np.sqrt(np.minimum(out["controllable_upper"], 1e12))), sd_max=_frozen(out["max_velocity_curve"]),
        t=_frozen(out["sample_t"]), sample_s=_frozen(out["sample_s"]), q=_frozen(out["q"]), qd=_frozen(out["qd"]),
        qdd=_frozen(out["qdd"]), tau=_frozen(out["tau"]),
        qddd=_frozen(out["qddd"]) if "qddd" in out else None, time_without_jerk=out.get("time_without_jerk"),
        sd_without_jerk=_frozen(out["sd_without_jerk"]) if "sd_without_jerk" in out else None,
        limit_ratios=dict(out["limit_ratios"]) if "limit_ratios" in out else None,
    )


def retime_results(results: Mapping[str, Any] | str | os.PathLike[str], **options) -> list[RetimedTrajectory]:
    """Retimes every path of a results file (or its dict), in the file's order."""
    if not isinstance(results, Mapping):
        results = json.loads(Path(results).read_text())
    problem = problem_from_dict(results["problem"], source="<results problem>")
    return [retime(p, problem, **options) for p in results["paths"]]


#: The columns of the minimum-time table: (title, width, alignment).
RETIME_COLUMNS = (("path", 12, "<"), ("J_d", 9, ">"), ("minimum time (s)", 17, ">"), ("vs T", 7, ">"), ("fastest?", 9, ">"))
#: Added when the motions are jerk-limited: the time without jerk limits and the difference.
JERK_COLUMNS = (("no jerk limit (s)", 18, ">"), ("jerk cost", 10, ">"))


def retime_table_data(retimed: Sequence[RetimedTrajectory], best_label: str | None = None) -> dict:
    """The cells of the minimum-time table (shared by the text table and the HTML report):
    ``columns`` (:data:`RETIME_COLUMNS`, plus :data:`JERK_COLUMNS` if any motion is
    jerk-limited), ``rows`` of {"label", "cells", "fastest", "best"} and the ``verdict`` line (or None)."""
    feasible = [r for r in retimed if r.feasible]
    fastest = min(feasible, key=lambda r: r.total_time) if feasible else None
    jerk = any(r.time_without_jerk is not None for r in retimed)
    rows = []
    for r in retimed:
        cells = [r.label, f"{r.J_d:.4f}" if r.J_d is not None else "-", f"{r.total_time:.4f}" if r.feasible else "infeasible",
                 f"{r.total_time / r.original_time:.3f}" if r.feasible else "-", "yes" if r is fastest else "no"]
        if jerk:
            known = r.feasible and r.time_without_jerk is not None
            cells += [f"{r.time_without_jerk:.4f}" if known else "-", f"{100 * (r.total_time / r.time_without_jerk - 1):+.2f} %" if known else "-"]
        rows.append({"label": r.label, "cells": cells, "fastest": r is fastest, "best": r.label == best_label})
    verdict = None
    if best_label is not None and fastest is not None:
        verdict = "is also the fastest" if fastest.label == best_label else f"is not the fastest: {fastest.label!r} is"
        verdict = f"the path of least J_d ({best_label!r}) {verdict}"
    return {"columns": RETIME_COLUMNS + (JERK_COLUMNS if jerk else ()), "rows": rows, "verdict": verdict}


def retime_table(retimed: Sequence[RetimedTrajectory], best_label: str | None = None) -> str:
    """path, J_d, minimum time, fastest?; with ``best_label`` (the path of least J_d), whether
    that path is also the fastest."""
    data = retime_table_data(retimed, best_label)
    line = lambda cells: " ".join(f"{c:{a}{w}}" for c, (_, w, a) in zip(cells, data["columns"]))  # noqa: E731
    header = line([c[0] for c in data["columns"]])
    lines = [header, "-" * len(header)] + [line(r["cells"]) for r in data["rows"]]
    if data["verdict"]:
        lines.append(data["verdict"])
    return "\n".join(lines)


def write_retimed(retimed: Sequence[RetimedTrajectory], out_dir: str | os.PathLike[str]) -> list[Path]:
    """``retimed.json`` (every path) and ``retimed_<label>.csv`` per feasible path (the figures of
    each are :func:`growpath.figures.retime_figures`)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "retimed.json"]
    written[0].write_text(json.dumps({"paths": [r.to_dict() for r in retimed]}, indent=1))
    for r in retimed:
        if not r.feasible:
            continue
        target = out / f"retimed_{r.file_stem}.csv"
        target.write_text(r.csv())
        written.append(target)
    return written


def load_retimed(file: str | os.PathLike[str], results: Mapping[str, Any] | None = None) -> list[RetimedTrajectory]:
    """The paths of a ``retimed.json``; with ``results``, checked to be a retiming of that search
    (every label known, the same J_d) or ValueError saying why not."""
    data = json.loads(Path(file).read_text())
    if not isinstance(data, dict) or not isinstance(data.get("paths"), list):
        raise ValueError(f"{file}: not a retimed.json (needs 'paths')")
    retimed = [RetimedTrajectory.from_dict(p) for p in data["paths"]]
    if results is not None:
        known = {p["label"]: p for p in results["paths"]}
        for r in retimed:
            p = known.get(r.label)
            if p is None:
                raise ValueError(f"{file}: path {r.label!r} is not in the results file")
            if r.J_d is not None and abs(r.J_d - float(p["J_d"])) > 1e-9 * max(1.0, abs(float(p["J_d"]))):
                raise ValueError(f"{file}: path {r.label!r} has J_d = {r.J_d}, the results file's {p['J_d']}: a retiming of another search")
    return retimed
