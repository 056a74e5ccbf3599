"""Result files: the JSON of a whole search and the CSV of its best trajectory.

The JSON holds the problem (``Problem.to_dict()``), and for every path its label, seed points,
J_d, J_o, convergence, BFGS runs with their line-search histories, the hard-constraint report
(``constraints``: largest scaled violation per family, ``feasible``; null in the penalty mode),
the clearance certificate (``certificate``: ``certified``, ``min_clearance`` in m, a lower bound
on the Euclidean distance of every checked body pair over all of [0, T], and ``parts``: one dict
per limit part the constraints impose, ``part`` "position limits" / "velocity limits" / "torque
limits", ``held``, ``worst`` margin to the limit (positive inside) in ``unit``, its ``instant``
(s) and joint (``where``), ``refinements``; null when there are no body pairs to check), the sampling ``samples`` actually used, the full coefficient matrix
(with the knot convention stated) and the trajectory at the l + 1 samples; ``robot`` holds the
joint names and, for a URDF robot, the collision-geometry conversion and its largest inflation.
A path that did not converge (or whose clearance is not certified) lists its ``violations``
(growpath.violations: kind, URDF link, obstacle or link, instant, depth in mm; or a joint limit);
a search in which no path converged keeps its best candidate, ``least_violating`` (the index of
the path of least violation; null when a path converged). Files are written
to a temporary name and renamed, so a failed run never leaves a partial file.

The cells of a search's Table 4 (:func:`table_data`, with the constraint report and certificate
of :func:`check_cells`) are made here too: the command line's table, ``report.html`` and
``viewer.html`` show the same cells. An automatic search's table is *classes first*: one row per
homotopy class (:func:`class_groups`: its best optimum, how many local optima fell into it and how
far above the best they lie, how the best was found); results.json keeps every optimum with its
class, and :func:`shown_paths` says which paths the figures draw (``"best"``: each class's best,
``"all"``: every optimum).
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import numpy as np

from growpath._version import __version__
from growpath.planner import KNOT_CONVENTION, BfgsRun, PathResult, SearchResult, Trajectory, _frozen, robot_model
from growpath.violations import violation_text

__all__ = ["search_to_dict", "search_from_dict", "write_results", "load_results", "trajectory_csv", "TABLE_COLUMNS",
           "CLASS_COLUMNS", "REFERENCE_COLUMNS", "check_cells", "table_data", "automatic_cells", "failed_label", "class_groups",
           "data_class_groups", "FIGURE_CHOICES", "shown_paths"]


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
        "class": path.path_class,
        "found_by": path.found_by,
        "postures": path.postures,
        "found_in": path.found_in,
        "violations": [_json_safe(v) for v in path.violations],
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
    arm = problem.arm()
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
        "least_violating": result.least_violating,
        "knot_convention": KNOT_CONVENTION,
        "problem": result.problem.to_dict(),
        "paths": [_path_to_dict(p) for p in result.paths],
        "automatic": _json_safe(result.automatic),
        "ik_branches": ik_branches_used(result.problem),
    }


def ik_branches_used(problem) -> dict:
    """Per pose boundary, the IK branch its posture is (1: the nearest to the reference posture),
    of how many, and why the branches before it were left out (``PoseGoal.branch``)."""
    out = {}
    for end in ("start", "goal"):
        pose = getattr(problem, end).pose
        if pose is not None:
            out[end] = {"branch": pose.branch + 1, "branches": len(pose.ik_solutions), "skipped": list(pose.skipped)}
    return out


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
            path_class=p.get("class"),
            found_by=p.get("found_by"),
            postures=p.get("postures"),
            found_in=p.get("found_in"),
            violations=tuple(p.get("violations") or ()),
        )
        for p in data["paths"]
    )
    return SearchResult(problem, str(data["method"]), paths, data["best"], float(data.get("wall_time_s", 0.0)), data.get("automatic"),
                        data.get("least_violating"))


SOLVER_NAMES = {"sqp": "the SQP", "augmented": "the augmented Lagrangian"}


def posture_notes(postures: dict, solver: str | None = None) -> list[str]:
    """The table's notes on free boundary postures: each free end's final posture and the
    reached pose error, and which constrained solver answered (``constraints.solver``)."""
    lines = []
    for end in ("start", "goal"):
        error = postures["pose_errors"].get(end)
        if error is not None:
            q = ", ".join(f"{x:.4f}" for x in postures[end])
            lines.append(f"  free {end} posture [{q}]: pose reached to {error[0]:.1e} m, {error[1]:.1e} rad"
                         f"{'' if postures['within_tolerance'] else ' (NOT within the tolerances)'}"
                         + (f" (solved by {SOLVER_NAMES.get(solver, solver)})" if solver else ""))
    return lines


# ---------------------------------------------------------------------------------------------
# The cells of a search's Table 4, shared by the command line's table, the report and the viewer


def _fmt_searches(searches) -> str:
    return " / ".join(str(s) for s in searches) if searches else "-"


#: The columns of the Table-4 form: (title, width, alignment) for the text table.
TABLE_COLUMNS = (("path", 12, "<"), ("seeds", 8, "<"), ("BFGS runs", 9, ">"), ("line searches", 15, ">"),
                 ("J_d*", 9, ">"), ("J_o*", 9, ">"), ("conv.", 5, ">"))
#: The columns of an automatic search's table, one row per homotopy class (its best optimum):
#: "optima" the local optima that fell into the class, "spread" how far the worst of them lies
#: above the best (J_d, relative), "found in" / "found by" the phase and candidate of the best.
CLASS_COLUMNS = (("class", 12, "<"), ("optima", 6, ">"), ("BFGS runs", 9, ">"), ("line searches", 15, ">"),
                 ("J_d*", 9, ">"), ("spread", 7, ">"), ("J_o*", 9, ">"), ("conv.", 5, ">"), ("found in", 15, "<"),
                 ("found by", 8, "<"))
REFERENCE_COLUMNS = (("ref. runs", 9, ">"), ("line searches", 15, ">"), ("J_d*", 7, ">"), ("J_o*", 9, ">"), ("dJ_d", 7, ">"))


def _mm(metres) -> str:
    return "-" if metres is None else f"{1000 * metres:.3f}"


def _violation(v) -> str:
    return "-" if v is None else "0" if v == 0 else f"{v:.1e}"


def _finite(value) -> bool:
    return value is not None and bool(np.isfinite(value))


def part_line(part: dict) -> str:
    """One part of a certificate in words: what it covers, held or not, its worst value, instant
    and where."""
    unit = part.get("unit", "m")
    worst = f"{1000 * part['worst']:.3f} mm" if unit == "m" else f"{part['worst']:.4g} {unit}"
    margin = f" (margin {1000 * part['required']:.2f} mm)" if unit == "m" and "required" in part else ""
    count = f"{part['pairs']} " if "pairs" in part else ""
    at = "" if part.get("instant") is None else f" at t = {part['instant']:.4g} s"
    where = f" ({part['where']})" if part.get("where") else ""
    verdict = "held" if part["held"] else "NOT held"
    kind = "" if unit == "m" else " margin"
    between = f", {part['refinements']} instants between samples" if "refinements" in part else ""
    return f"{count}{part['part']} over [0, T]: {verdict}, worst{kind} {worst}{margin}{at}{where}{between}"


def part_lines(certificate: dict | None) -> list[str]:
    """Every part the certificate covers (obstacle pairs, self pairs, limits), one line each."""
    return [part_line(p) for p in (certificate or {}).get("parts", [])]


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
    for part in (certificate or {}).get("parts", []):
        if part.get("unit") == "m":
            continue  # the clearance's parts: in the cells above and the notes
        cells += [(f"{part['part']} held over [0, T]", "yes" if part["held"] else "NO"),
                  (f"worst {part['part']} margin", _part_worst(part))]
    return cells


def failed_label(result: SearchResult) -> str | None:
    """"no path found: best candidate 'LABEL', N violations" for a search in which no path
    converged (None otherwise; "no path found: no candidate solved in full" without one)."""
    if result.best is not None:
        return None
    if result.least_violating is None:
        return "no path found: no candidate solved in full"
    path = result.paths[result.least_violating]
    count = len(path.violations)
    return f"no path found: best candidate {path.label!r}, {count} violation{'' if count == 1 else 's'}"


def failed_search_notes(result: SearchResult) -> list[str]:
    """The table's notes on a failed search: :func:`failed_label` and each violation of the best
    candidate in words."""
    label = failed_label(result)
    if label is None:
        return []
    notes = [label]
    if result.least_violating is not None:
        notes += [f"  {violation_text(v)}" for v in result.paths[result.least_violating].violations]
    return notes


def _part_worst(part: dict) -> str:
    """A certificate part's worst margin (positive inside), its unit, instant and place."""
    return f"{part['worst']:.4g} {part['unit']} at t = {part['instant']:.4g} s ({part['where']})"



def _groups(paths) -> list[list[int]]:
    """Path indices grouped by class from (class or None, J_d, converged) per path: the classes
    by number, then each path without a class alone, in path order; within a group the best
    first (converged before not, then the least J_d), the others by J_d."""
    members: dict = {}
    for i, (path_class, _, _) in enumerate(paths):
        members.setdefault(("path", i) if path_class is None else ("class", path_class), []).append(i)
    order = sorted((k for k in members if k[0] == "class"), key=lambda k: k[1]) + [k for k in members if k[0] == "path"]
    rank = lambda i: (not paths[i][2], paths[i][1], i)  # noqa: E731
    return [sorted(members[k], key=rank) for k in order]


def class_groups(result: SearchResult) -> list[list[int]]:
    """The search's paths grouped by homotopy class (``path_class``), as path indices with each
    class's best optimum first (converged, least J_d). Paths without a class (a search of seed
    combinations, a failed candidate) are each a group of their own, in path order, so a seed
    search's groups are its paths one by one."""
    return _groups([(p.path_class, p.J_d, p.converged) for p in result.paths])


def data_class_groups(data: dict) -> list[list[int]]:
    """:func:`class_groups` of a results dict (as :func:`load_results` returns it)."""
    return _groups([(p.get("class"), float(p["J_d"]), bool(p["converged"])) for p in data["paths"]])


#: The ``--figures`` choices: each class's best path, every optimum, no figures.
FIGURE_CHOICES = ("best", "all", "none")


def shown_paths(data: dict, which: str = "best") -> list[int]:
    """The indices of the paths a results dict's figures draw: ``"best"`` each class's best
    optimum (a search of seed combinations: every path), ``"all"`` every path, ``"none"`` none;
    in path order."""
    if which not in FIGURE_CHOICES:
        raise ValueError(f"figures: expected one of {', '.join(FIGURE_CHOICES)}, got {which!r}")
    if which == "none":
        return []
    if which == "all":
        return list(range(len(data["paths"])))
    return sorted(group[0] for group in data_class_groups(data))


def _spread(paths, group: list[int]) -> str:
    """How far the converged optima of a class lie above its best, relative ("-" for one)."""
    values = [paths[i].J_d for i in group if paths[i].converged]
    if len(group) == 1 or len(values) < 2:
        return "-"
    return f"+{100 * (max(values) - min(values)) / abs(min(values)):.2f}%"


def _class_rows(result: SearchResult, checks: list[dict], check_columns: list[str]) -> list[dict]:
    """An automatic search's rows, one per class (:data:`CLASS_COLUMNS`; see :func:`table_data`)."""
    rows = []
    for group in class_groups(result):
        i = group[0]
        p = result.paths[i]
        mark = "*" if i == result.best_index else " "
        name = p.label if p.path_class is None else f"class {p.path_class + 1}"
        cells = [name + mark, str(len(group)), str(p.bfgs_runs), _fmt_searches(p.line_searches), f"{p.J_d:.4f}",
                 _spread(result.paths, group), f"{p.J_o:.2e}", "yes" if p.converged else "NO", p.found_in or "-", p.found_by or "-"]
        rows.append({"label": p.label, "index": i, "members": group, "best": i == result.best_index, "converged": p.converged,
                     "cells": cells, "reference": None, "checks": [checks[i].get(title, "-") for title in check_columns]})
    return rows


def _combination_rows(result: SearchResult, checks: list[dict], check_columns: list[str], has_reference: bool) -> list[dict]:
    """A search of seed combinations' rows, one per combination in the problem's order
    (:data:`TABLE_COLUMNS`, the paper's Table 4, with the problem's reference numbers)."""
    rows = []
    for i, p in enumerate(result.paths):
        mark = "*" if i == result.best_index else " "
        cells = [p.label + mark, p.found_by if p.found_by is not None else str(list(p.combination)), str(p.bfgs_runs), _fmt_searches(p.line_searches),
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
        rows.append({"label": p.label, "index": i, "members": [i], "best": i == result.best_index, "converged": p.converged, "cells": cells,
                     "reference": reference, "checks": [checks[i].get(title, "-") for title in check_columns]})
    return rows


def table_data(result: SearchResult) -> dict:
    """The cells of the search's Table 4 (formatted numbers, unpadded) and its notes, shared by the
    command line's text table (:func:`growpath.cli.table`) and the HTML report: ``columns`` the
    table's columns, ``rows[r]`` has "cells" (one per column), "reference" (one per
    :data:`REFERENCE_COLUMNS`, or None), "checks" (one per title of "check_columns":
    :func:`check_cells`, "-" where a path lacks one; the report shows them, the text table keeps
    the paper's form and has the best path's in its notes), "label", "index" (the path shown),
    "members" (the paths the row stands for), "best" and "converged"; "has_reference" says whether
    the problem gives reference numbers at all. A search of seed combinations has one row per
    combination (:data:`TABLE_COLUMNS`, the paper's Table 4); an automatic search one row per
    homotopy class, its best optimum (:data:`CLASS_COLUMNS`, :func:`class_groups`)."""
    has_reference = bool(result.problem.references)
    checks = [dict(check_cells(p.constraints, p.certificate)) for p in result.paths]
    check_columns = list(dict.fromkeys(title for c in checks for title in c))
    rows = (_combination_rows(result, checks, check_columns, has_reference) if result.automatic is None
            else _class_rows(result, checks, check_columns))
    best = result.best
    notes = [f"* global optimum: {best.label!r}, J_d* = {best.J_d:.6f}"] if best else failed_search_notes(result)
    if best is not None and best.constraints is not None:
        c = best.constraints
        worst = ", ".join(f"{k} {v:.1e}" for k, v in c["max_violation"].items())
        notes.append(f"  hard constraints {'met' if c['feasible'] else 'NOT met'} at the {best.samples} + 1 samples "
                     f"(largest scaled violation: {worst}); sample clearance >= {1000 * c['min_clearance']:.2f} mm"
                     + (f", self pairs >= {1000 * c['min_self_clearance']:.2f} mm" if _finite(c.get("min_self_clearance")) else ""))
    if best is not None and best.certificate is not None and best.certificate.get("pairs"):
        cert = best.certificate
        if cert["certified"]:
            notes.append(f"  certified clearance over [0, T]: {1000 * cert['min_clearance']:.3f} mm "
                         f"(Euclidean lower bound, {cert['pairs']} body pairs, {cert['refinements']} instants between samples)")
        else:
            where = cert["penetration"] or cert["undecided"]
            what = "overlap" if cert["penetration"] else "not certified"
            notes.append(f"  continuous clearance: {what} at t = {where[0]:.4g} s ({where[1]})")
        notes.extend(f"    {line}" for line in part_lines(cert))
    if best is not None and best.postures is not None:
        notes.extend(posture_notes(best.postures, (best.constraints or {}).get("solver")))
    for end, used in ik_branches_used(result.problem).items():
        if used["skipped"]:
            notes.append(f"  {end} posture: IK branch {used['branch']} of {used['branches']} (nearest first): " + "; ".join(used["skipped"]))
    for p in result.paths:
        if not p.converged:
            notes.append(f"not converged: {p.label!r}: {p.message}")
    if result.automatic is not None:
        a = result.automatic
        notes.append(f"  automatic search: {a['candidates_screened']} candidates screened (l = {a['screen_samples']}), "
                     f"{a['full_solves']} full solves, {a['distinct_optima']} distinct optima in {a['classes']} classes"
                     + (f"; stopped by {a['stopped_by']} ({a['candidates_left_out']} candidates left out, {a['jobs_skipped']} jobs skipped)" if a["stopped_by"] else ""))
        for found_by, phase, J_d, message in a["failures"]:
            notes.append(f"  not converged ({phase}): {found_by}: J_d {J_d:.4f}: {message}")
        notes.append("  one row per homotopy class, its best optimum: optima = the local optima that fell into it, spread = how far "
                     "the worst lies above the best; results.json, the report and the viewer keep every optimum")
        notes.append(f"{result.method}: automatic search in {result.wall_time:.3f} s")
    else:
        notes.append(f"{result.method}: {len(result.paths)} combinations in {result.wall_time:.3f} s")
    columns = TABLE_COLUMNS if result.automatic is None else CLASS_COLUMNS
    return {"columns": columns, "has_reference": has_reference, "check_columns": check_columns, "rows": rows, "notes": notes}


#: The columns of the list of an automatic search's distinct optima (:func:`automatic_cells`).
OPTIMA_COLUMNS = ("path", "class", "J_d*", "converged", "found by", "found in")
#: The columns of its failures.
FAILURE_COLUMNS = ("candidate", "phase", "J_d", "reason")


def _screened_classes(bests) -> str:
    """The screened classes' count and best J_d (coarse sampling)."""
    if bests is None:
        return "-"
    return f"{len(bests)}" + (" (best J_d " + ", ".join(f"{b:.4f}" for b in bests) + ")" if bests else "")


def automatic_cells(result: SearchResult) -> dict | None:
    """The cells of an automatic search (None for a search of seed combinations), shared by the
    report and the viewer: ``summary`` (title, cell) pairs (candidates tried, full solves, distinct
    optima and classes, the budgets and the one that stopped the search, failures); ``optima``
    one row per distinct optimum (:data:`OPTIMA_COLUMNS`: its label, class counted from 1, J_d,
    convergence, the candidate it was found from (seed points or initial path) and the phase of
    the search that produced it) with "best", "index" (its path), "class_best" (whether it is
    its class's best optimum, the one the table, figures and viewer show by default) and
    "class_size" (the optima of its class); ``failures`` one row per
    candidate that did not converge (:data:`FAILURE_COLUMNS`), with its reason."""
    a = result.automatic
    if a is None:
        return None
    names = [o.name for o in result.problem.obstacles]
    penetrated = ", ".join(names[j] if 0 <= j < len(names) else str(j) for j in a.get("penetrated_obstacles", [])) or "none"
    budgets = []
    if a.get("max_candidates") is not None:
        budgets.append(f"max_candidates {a['max_candidates']}")
    if a.get("time_budget") is not None:
        budgets.append(f"time_budget {a['time_budget']:g} s")
    stopped = a.get("stopped_by")
    stop_cell = "no budget (every candidate tried)" if stopped is None else (
        f"{stopped} ({a.get('candidates_left_out', 0)} candidates left out, {a.get('jobs_skipped', 0)} jobs skipped)")
    summary = [
        ("candidates tried (screened)", f"{a['candidates_screened']} at l = {a['screen_samples']}"),
        ("classes among the screened candidates", _screened_classes(a.get("screened_classes"))),
        ("full solves", str(a["full_solves"]) + (f" (restarts chosen from {a['restarts_screened']} screened)" if a.get("restarts_screened") else "")),
        ("distinct optima / classes", f"{a.get('distinct_optima', len(result.paths))} / {a.get('classes', len({p.path_class for p in result.paths}))}"),
        ("obstacles the initial path penetrates", penetrated),
        ("budgets", ", ".join(budgets) or "-"),
        ("stopped by", stop_cell),
        ("not converged (listed below)", str(len(a.get("failures", [])))),
        ("wall time (s)", f"{result.wall_time:.3f}"
         + (" (" + ", ".join(f"{name} {seconds:.1f}" for name, seconds in a["phase_seconds"].items()) + ")" if a.get("phase_seconds") else "")),
    ]
    optima = []
    group_of = {i: group for group in class_groups(result) for i in group}
    for i, p in enumerate(result.paths):
        cells = [p.label, "-" if p.path_class is None else str(p.path_class + 1), f"{p.J_d:.6f}", "yes" if p.converged else "NO",
                 p.found_by or "-", p.found_in or "-"]
        optima.append({"index": i, "best": i == result.best_index, "cells": cells, "class_best": group_of[i][0] == i,
                       "class_size": len(group_of[i])})
    failures = [[str(found_by), str(phase), f"{J_d:.4f}", str(message)] for found_by, phase, J_d, message in a.get("failures", [])]
    return {"summary": summary, "optima": optima, "failures": failures}
