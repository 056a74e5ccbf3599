"""``report.html``: one file to send: the search as the paper's Table 4 (the same cells as the
command line's table, :func:`growpath.results.table_data`; an automatic search one row per homotopy
class), for an automatic search the list of every distinct optimum (J_d, class, how and in which
phase each was found; folded under the table) and its summary (candidates tried, budgets,
failures with their reasons; :func:`growpath.results.automatic_cells`), Figs. 3-6 embedded as
PNG, a link to ``viewer.html`` and the problem's parameters; with retiming results
(:mod:`growpath.retime`), the minimum-time table and, per path drawn, the path speed against the
velocity limit curve and the torques against their limits.

:func:`write_all` writes the viewer and the report first (the answer, within about a second of
the search's end), then the figures, then the report again with them.

    from growpath import load_results, report
    report.write_all(load_results("out/results.json"), "out")   # viewer, report, figures of each class's best
    report.write_all(data, "out", figures="all")                  # ... of every optimum
    report.write_all(data, "out", retimed=retime_results(data))  # ... and the time-optimal motions
"""

from __future__ import annotations

import base64
import html
import importlib.util
import json
import os
import time
from pathlib import Path
from typing import Callable

from growpath.results import (FAILURE_COLUMNS, FIGURE_CHOICES, OPTIMA_COLUMNS, REFERENCE_COLUMNS, automatic_cells, failed_label,
                              search_from_dict, shown_paths, table_data)
from growpath.violations import violation_text

__all__ = ["report_html", "write_report", "write_all", "WrittenOutputs", "figure_choice"]

_CAPTIONS = {
    "fig3_paths": "Fig. 3: the optimal paths in 3-D, one panel per path drawn: obstacles (grey), the arm's "
                  "collision boxes at six instants (lighter = earlier), the tip's trace (black; circle = start, "
                  "triangle = goal) and the obstacles' seed points of that path (stars).",
    "fig4_convergence": "Fig. 4: convergence of the global path per line search: (a) |gradient of J|, (b) decrease of J, "
                        "(c) J_d, (d) J_o; dashed: start of the second BFGS run (obstacle weight w_o x 100).",
    "fig5_joints": "Fig. 5: joint displacements against the path parameter s = k t / T for every path drawn (global: solid).",
    "fig6_dynamics": "Fig. 6: torque, velocity, acceleration and jerk of the global path against time, with the actuator "
                     "limits (dashed); the paper sets no limit on the acceleration.",
}

_STYLE = """
body { font: 14px/1.45 system-ui, sans-serif; color: #222; max-width: 1150px; margin: 20px auto; padding: 0 16px; }
h1 { font-size: 22px; } h2 { font-size: 17px; margin-top: 28px; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: 8px 0; }
td, th { border: 1px solid #ccc; padding: 3px 8px; text-align: right; font-variant-numeric: tabular-nums; }
table.results td, table.results th { white-space: nowrap; }
th { background: #f0f0f0; } td.l, th.l { text-align: left; }
tr.best td { font-weight: bold; background: #fff4f4; }
th.ref, td.ref { background: #f6f8ff; }
table.results th.check { white-space: normal; max-width: 150px; }
figure { margin: 16px 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { color: #444; font-size: 13px; }
.note { color: #555; } code { background: #f4f4f4; padding: 0 3px; }
.failed { background: #c62828; color: #fff; font-weight: bold; padding: 6px 10px; } ul.violations { color: #c62828; }
"""


def _failed_html(search) -> str:
    """A search in which no path converged: the label in the failed colour and each violation of
    its best candidate ("" when a path converged)."""
    label = failed_label(search)
    if label is None:
        return ""
    items = "" if search.least_violating is None else "".join(
        f"<li>{_e(violation_text(v))}</li>" for v in search.paths[search.least_violating].violations)
    return f'<p class="failed" id="failed">{_e(label)}</p>' + (f'<ul class="violations">{items}</ul>' if items else "")


def _e(x) -> str:
    return html.escape(str(x))


def _vec(a, digits=4) -> str:
    return "(" + ", ".join(f"{float(v):.{digits}g}" for v in a) + ")"


def _table_html(search) -> str:
    data = table_data(search)
    columns = data["columns"]
    head = "".join(f'<th class="{"l" if a == "<" else ""}">{_e(t)}</th>' for t, _, a in columns)
    head += "".join(f'<th class="check">{_e(t)}</th>' for t in data["check_columns"])
    if data["has_reference"]:
        head += "".join(f'<th class="ref">{_e(t)}</th>' for t, _, _ in REFERENCE_COLUMNS)
    rows = []
    for row in data["rows"]:
        cells = list(row["cells"])
        cells[0] = cells[0].rstrip(" *") + (" ★ (global)" if row["best"] else "")
        tds = "".join(f'<td class="{"l" if a == "<" else ""}">{_e(c)}</td>' for c, (_, _, a) in zip(cells, columns))
        tds += "".join(f'<td class="check">{_e(c)}</td>' for c in row["checks"])
        if data["has_reference"]:
            ref = row["reference"] or ["-"] * len(REFERENCE_COLUMNS)
            tds += "".join(f'<td class="ref">{_e(c)}</td>' for c in ref)
        rows.append(f'<tr class="{"best" if row["best"] else ""}">{tds}</tr>')
    notes = "".join(f"<li>{_e(n)}</li>" for n in data["notes"])
    group = ""
    if data["has_reference"]:
        group = (f'<tr><th colspan="{len(columns) + len(data["check_columns"])}">this search</th>'
                 f'<th class="ref" colspan="{len(REFERENCE_COLUMNS)}">reference (from the problem file)</th></tr>')
    return f"<table class=\"results\">{group}<tr>{head}</tr>{''.join(rows)}</table><ul class=\"note\">{notes}</ul>"


def _automatic_html(search) -> str:
    """The automatic search's distinct optima, its summary and its failures ("" for a search of
    seed combinations)."""
    cells = automatic_cells(search)
    if cells is None:
        return ""
    head = "".join(f'<th class="l">{_e(t)}</th>' for t in OPTIMA_COLUMNS)
    rows = "".join(f'<tr class="{"best" if row["best"] else ""}">' + "".join(f'<td class="l">{_e(c)}</td>' for c in row["cells"]) + "</tr>"
                   for row in cells["optima"])
    summary = "".join(f'<tr><td class="l">{_e(t)}</td><td class="l">{_e(c)}</td></tr>' for t, c in cells["summary"])
    folded = sum(1 for row in cells["optima"] if not row["class_best"])
    parts = ["<h2>Automatic search: every local optimum</h2>",
             "<p>No seed points were given, so the planner searched for them (<code>growpath::search::automatic</code>): "
             "candidate seed points near the faces and vertices of the obstacles the initial path penetrates and bumped "
             "initial paths, screened at a coarse sampling, the best classes solved in full, the best class polished by "
             "perturbed restarts. Two optima are in the same class when the straight segment between their coefficients "
             "keeps every link and obstacle apart by the growth function σ* ≥ 1/2; only converged paths are ranked.</p>",
             f'<details id="every-optimum"{"" if folded else " open"}><summary>the {len(cells["optima"])} distinct local optima '
             f'({folded} folded into the row of their class above)</summary>'
             f'<table class="results" id="optima"><tr>{head}</tr>{rows}</table>'
             '<p class="note">class: 1 = the class of the least J<sub>d</sub>; found by: the candidate (seed points moved '
             'towards a face (±1 on one axis) or a vertex of an obstacle, or the initial path bumped on one joint); found in: '
             'the phase of the search whose full solve gave it.</p></details>',
             f'<table id="automatic-summary">{summary}</table>']
    if cells["failures"]:
        fhead = "".join(f'<th class="l">{_e(t)}</th>' for t in FAILURE_COLUMNS)
        frows = "".join("<tr>" + "".join(f'<td class="l">{_e(c)}</td>' for c in row) + "</tr>" for row in cells["failures"])
        parts.append(f'<h3>Candidates that did not converge</h3><table id="automatic-failures"><tr>{fhead}</tr>{frows}</table>')
    return "\n".join(parts)


def _shape_text(o) -> str:
    """An obstacle's shape in one line (base frame, m)."""
    if o.kind == "box":
        return f"box, centre {_vec(o.centre)}, size {_vec(o.size)}, rpy {_vec(o.rpy)}"
    if o.kind == "polytope":
        return f"polytope, {len(o.vertices)} vertices, centroid {_vec(o.centre)}"
    values = ", ".join(f"{k.replace('_', ' ')} {_vec(v) if isinstance(v, tuple) else f'{v:.4g}'}" for k, v in o.parameters.items())
    return f"{o.kind}, {values}"


def _parameters_html(search) -> str:
    p = search.problem
    n = p.dof
    rows = [("robot", p.robot), ("motion time T (s)", f"{p.time:g}"), ("knot intervals k", p.knot_intervals),
            ("sampling intervals l", p.samples)]
    best = search.best
    for name, s in (("start", p.start), ("goal", p.goal)):
        if s.pose is not None:
            pose = s.pose
            rows.append((f"{name}: pose of {pose.frame}", f"position {_vec(pose.position)}, "
                         f"{'free posture' if pose.free else 'posture fixed at the IK solution'}"))
        rows.append((f"{name}: position (rad)" + (" (IK, initial)" if s.pose is not None and s.pose.free else ""), _vec(s.position)))
        if best is not None and best.postures is not None and best.postures["pose_errors"].get(name) is not None:
            error = best.postures["pose_errors"][name]
            rows.append((f"{name}: best path's posture (rad)", f"{_vec(best.postures[name])}, pose reached to {error[0]:.1e} m, {error[1]:.1e} rad"))
        rows.append((f"{name}: velocity, acceleration", f"{_vec(s.velocity)}, {_vec(s.acceleration)}"))
    general = "".join(f'<tr><td class="l">{_e(k)}</td><td class="l">{_e(v)}</td></tr>' for k, v in rows)
    limits = "".join(
        f"<tr><td class=\"l\">joint {j + 1}</td><td>{p.limits.torque[j]:g}</td><td>{p.limits.velocity[j]:g}</td><td>{p.limits.jerk[j]:g}</td></tr>"
        for j in range(n))
    obstacles = []
    for o in p.obstacles:
        shape = _shape_text(o)
        seeds = "; ".join(f"{i}: {_vec(s)}" for i, s in enumerate(o.seeds))
        obstacles.append(f'<tr><td class="l">{_e(o.name)}</td><td class="l">{_e(shape)}</td><td class="l">{_e(seeds)}</td></tr>')
    combos = "".join(
        f'<tr><td class="l">{_e(label)}</td><td class="l">{_e(list(c))}</td><td class="l">'
        f'{_e("; ".join(_vec(s) for s in p.seed_points(c)))}</td></tr>' for label, c in zip(p.labels, p.combinations))
    if search.automatic is not None:  # the seeds of each optimum, as the search chose them
        combos = "".join(
            f'<tr><td class="l">{_e(q.label)}</td><td class="l">{_e(q.found_by or "-")}</td><td class="l">'
            f'{_e("; ".join(_vec(s) for s in q.seeds))}</td></tr>' for q in search.paths)
    opt = json.dumps({k: v for k, v in vars(p.optimizer).items()}, indent=None)
    return (f"<table>{general}</table>"
            f"<h3>Actuator limits</h3><table><tr><th class=\"l\">joint</th><th>τ<sup>c</sup> (N m)</th><th>ω<sup>c</sup> (rad/s)</th>"
            f"<th>ζ<sup>c</sup> (rad/s³)</th></tr>{limits}</table>"
            f"<h3>Obstacles</h3><table><tr><th class=\"l\">name</th><th class=\"l\">shape (base frame, m)</th>"
            f"<th class=\"l\">seed candidates (obstacle frame)</th></tr>{''.join(obstacles)}</table>"
            f"<h3>{'Seed points of each optimum (automatic search)' if search.automatic is not None else 'Seed-point combinations searched'}</h3>"
            f"<table><tr><th class=\"l\">path</th><th class=\"l\">{'found by' if search.automatic is not None else 'combination'}</th>"
            f"<th class=\"l\">seed points (obstacle frames)</th></tr>{combos}</table>"
            f"<h3>Optimiser</h3><p><code>{_e(opt)}</code> (method of this search: <code>{_e(search.method)}</code>)</p>")


def _carried_html(search) -> str:
    """The objects the robot carries (``[[robot.attached]]``) and, for the best path, each joint's
    torque peak with them and with the empty hand (the same path scored without them,
    :func:`growpath.planner.score`); empty when the robot carries nothing."""
    p = search.problem
    if not p.attached:
        return ""
    from growpath.planner import score

    rows = "".join(
        f'<tr><td class="l">{_e(o.name)}</td><td class="l">{_e(o.frame)}</td><td>{o.mass:g}</td><td class="l">{_vec(o.com)}</td>'
        f'<td class="l">{_e(", ".join(s.kind for s in o.shapes))}</td><td class="l">{_e(", ".join(o.touch_links) or "-")}</td></tr>'
        for o in p.attached)
    out = ("<h2>Carried objects</h2><table><tr><th class='l'>name</th><th class='l'>held by</th><th>mass (kg)</th>"
           f"<th class='l'>centre of mass (link frame, m)</th><th class='l'>shapes</th><th class='l'>touch links</th></tr>{rows}</table>")
    best = search.best
    if best is None:
        return out
    loaded, empty = score(p, best), score(p.with_attached(), best)
    torque = p.limits.torque
    joints = "".join(
        f'<tr><td class="l">joint {j + 1}</td><td>{loaded.torque_peak[j]:.3f}</td><td>{empty.torque_peak[j]:.3f}</td>'
        f'<td>{loaded.torque_peak[j] - empty.torque_peak[j]:+.3f}</td><td>{torque[j]:g}</td></tr>' for j in range(p.dof))
    return (out + f"<p>Torque peak of the best path ({_e(best.label)}) over the samples, with the payload and with the "
            f"empty hand (the same path); J<sub>d</sub> {loaded.J_d:.6f} with it, {empty.J_d:.6f} without.</p>"
            "<table><tr><th class='l'>joint</th><th>peak |τ| with (N m)</th><th>without (N m)</th><th>change</th>"
            f"<th>τ<sup>c</sup></th></tr>{joints}</table>")


def _png(path) -> str:
    return "data:image/png;base64," + base64.b64encode(Path(path).read_bytes()).decode("ascii")


def _retimed_html(retimed, best_label, figures: dict[str, list[Path]] | None, out_dir: Path | None) -> str:
    from growpath.retime import retime_table_data

    table = retime_table_data(retimed, best_label)
    columns = table["columns"]
    head = "".join(f'<th class="{"l" if a == "<" else ""}">{_e(t)}</th>' for t, _, a in columns)
    rows = "".join(
        f'<tr class="{"best" if row["fastest"] else ""}">'
        + "".join(f'<td class="{"l" if a == "<" else ""}">{_e(c)}</td>' for c, (_, _, a) in zip(row["cells"], columns)) + "</tr>"
        for row in table["rows"])
    limits = retimed[0].limits if retimed else {}
    lim_text = "; ".join(f"{name} {_vec(v)}" for name, v in limits.items() if any(x != float("inf") for x in v))
    method = ("jerk-limited: a smooth time law (sdot^2 a cubic B-spline in s) by convex-concave iterations, its time beside "
              "TOPP-RA's without the jerk limits" if "jerk" in limits else "TOPP-RA")
    parts = ["<h2>Time-optimal motion along each path (the paper's future work)</h2>",
             "<p>With the geometric path of each solution fixed, the fastest time law s(t) from rest to rest under the joint "
             f"limits ({_e(lim_text)}); {_e(method)}, <code>growpath retime</code>. The viewer plays both timings (toggle "
             "“time-optimal”).</p>",
             f'<table class="results" id="minimum-times"><tr>{head}</tr>{rows}</table>']
    if table["verdict"]:
        parts.append(f'<p class="note">{_e(table["verdict"])}; bold: the fastest. vs T: the minimum time over the problem\'s fixed time T.</p>')
    infeasible = [r for r in retimed if not r.feasible]
    for r in infeasible:
        parts.append(f'<p class="note">{_e(r.label)}: infeasible: {_e(r.message)}</p>')
    for r in retimed:
        files = (figures or {}).get(r.label, [])
        pngs = [f for f in files if str(f).endswith(".png")]
        for png in pngs:
            kind = Path(png).stem.rsplit("_", 1)[-1]
            captions = {
                "speed": f"{r.label}: path speed ṡ(s) of the time-optimal motion (blue) against the maximum-velocity curve of the limits "
                         "(red) and the controllable set (green)" + ("; orange: the time-optimal motion without jerk limits"
                                                                     if r.sd_without_jerk is not None else "")
                         + "; dotted: the fixed-time motion's ṡ = k/T.",
                "torque": f"{r.label}: joint torques of the time-optimal motion (recomputed by inverse dynamics) against their limits (dashed).",
                "velocity": f"{r.label}: joint velocities of the time-optimal motion against their limits (dashed).",
                "jerk": f"{r.label}: joint jerks of the jerk-limited motion against their limits (dashed).",
            }
            caption = captions.get(kind, f"{r.label}: {kind}")
            svg = Path(png).with_suffix(".svg")
            link = ""
            if out_dir is not None and svg.exists():
                try:
                    link = f' (<a href="{_e(svg.resolve().relative_to(out_dir.resolve()).as_posix())}">SVG</a>)'
                except ValueError:
                    link = ""
            parts.append(f'<figure id="retime-{_e(r.label)}-{kind}"><img alt="{_e(r.label)} {kind}" src="{_png(png)}">'
                         f"<figcaption>{_e(caption)}{link}</figcaption></figure>")
    return "\n".join(parts)


def _drawn_html(search, figure_paths: list[int] | None) -> str:
    """Which paths the figures draw, in a sentence."""
    if figure_paths is None or len(figure_paths) == len(search.paths):
        return f'<p class="note" id="figures-drawn">The figures draw every path ({len(search.paths)}).</p>'
    labels = ", ".join(search.paths[i].label for i in figure_paths)
    return (f'<p class="note" id="figures-drawn">The figures draw the best optimum of each class ({_e(labels)}): '
            f'{len(figure_paths)} of the {len(search.paths)} optima; <code>growpath plot results.json --figures all</code> '
            "draws every one.</p>")


def report_html(data: dict, figures: dict[str, dict[str, Path]] | None = None, viewer: str | None = "viewer.html",
                retimed=None, retimed_figures: dict[str, list[Path]] | None = None, out_dir=None, figures_pending: bool = False,
                figure_paths: list[int] | None = None) -> str:
    """The report's HTML text; ``figures`` as returned by :func:`growpath.figures.write_figures`
    (their PNGs are embedded), ``viewer`` the relative link to the viewer (None: no link);
    ``retimed`` (RetimedTrajectory list) adds the minimum-time table and ``retimed_figures``
    ({label: [files]}, as :func:`growpath.figures.retime_figures` writes them) its figures;
    ``figures_pending``: the figures are being drawn (the report is written again with them);
    ``figure_paths``: the indices of the paths the figures draw (None: every path)."""
    search = search_from_dict(data)
    best = search.best
    what = (f"Automatic global search ({len(search.paths)} distinct optima)" if search.automatic is not None
            else f"Global search over {len(search.paths)} seed-point combinations")
    parts = [f"<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>growpath report</title><style>{_STYLE}</style></head><body>",
             "<h1>growpath: optimal paths amid obstacles (Park 1997)</h1>",
             f"<p>{what} with the <code>{_e(search.method)}</code> optimiser "
             f"(growpath {_e(data.get('growpath_version', '?'))}); global optimum: <b>{_e(best.label) if best else 'none converged'}</b>"
             + (f", J<sub>d</sub>* = {best.J_d:.6f}" if best else "") + ".</p>", _failed_html(search)]
    if viewer:
        parts.append(f'<p>3-D animation of every path: <a href="{_e(viewer)}">{_e(viewer)}</a> (opens from disk, no network needed).</p>')
    parts.append("<h2>Results (the paper's Table 4)</h2>" if search.automatic is None else
                 "<h2>Results: one row per homotopy class (its best optimum)</h2>")
    parts.append(_table_html(search))
    parts.append('<p class="note">Line searches per BFGS run; J<sub>o</sub> in m²; dJ<sub>d</sub>: our J<sub>d</sub>* relative to the reference.</p>')
    parts.append(_automatic_html(search))
    parts.append(_carried_html(search))
    if figures:
        parts.append("<h2>Figures</h2>")
        parts.append(_drawn_html(search, figure_paths))
        for name, files in figures.items():
            png = files.get("png")
            if png is None:
                continue
            svg = files.get("svg")
            link = f' (<a href="{_e(Path(svg).name)}">SVG</a>)' if svg else ""
            parts.append(f'<figure id="{_e(name)}"><img alt="{_e(name)}" src="{_png(png)}">'
                         f"<figcaption>{_e(_CAPTIONS.get(name, name))}{link}</figcaption></figure>")
    elif figures_pending:
        parts.append('<h2>Figures</h2><p class="note" id="figures-pending">The figures are being drawn (fig3_paths, fig4_convergence, '
                     'fig5_joints, fig6_dynamics: PNG and SVG beside this file); this report is written again with them.</p>')
    if retimed:
        parts.append(_retimed_html(retimed, best.label if best else None, retimed_figures, None if out_dir is None else Path(out_dir)))
    parts.append("<h2>Problem</h2>")
    parts.append(_parameters_html(search))
    parts.append("</body></html>")
    return "\n".join(parts)


def write_report(data: dict, out_dir: str | os.PathLike[str], figures=None, viewer: str | None = "viewer.html",
                 retimed=None, retimed_figures=None, figures_pending: bool = False, figure_paths: list[int] | None = None) -> Path:
    """Writes ``out_dir/report.html`` (see :func:`report_html`); returns its path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    target = out / "report.html"
    temporary = target.with_name(f".{target.name}.partial")
    temporary.write_text(report_html(data, figures, viewer, retimed, retimed_figures, out, figures_pending, figure_paths), encoding="utf-8")
    os.replace(temporary, target)
    return target


class WrittenOutputs(dict):
    """The files :func:`write_all` wrote, {name: path}, with when: ``answer_seconds`` after the
    call began viewer.html and report.html were written (the answer: they and results.json are
    all a user needs to read it), ``figure_seconds`` when the figures were, and the report again
    with them (None without figures); the same as the process's CPU time in
    ``answer_cpu_seconds`` and ``figure_cpu_seconds`` (a measure a loaded machine inflates
    less); ``figure_paths`` the indices of the paths they draw."""

    def __init__(self):
        super().__init__()
        self.answer_seconds: float = 0.0
        self.figure_seconds: float | None = None
        self.answer_cpu_seconds: float = 0.0
        self.figure_cpu_seconds: float | None = None
        self.figure_paths: list[int] = []


def figure_choice(figures) -> str:
    """``figures`` as one of :data:`growpath.results.FIGURE_CHOICES` (True: "best", False: "none");
    ValueError otherwise."""
    if figures is True or figures is False:
        return "best" if figures else "none"
    if figures not in FIGURE_CHOICES:
        raise ValueError(f"figures: expected one of {', '.join(FIGURE_CHOICES)}, got {figures!r}")
    return figures


def _retimed_objects(retimed):
    """Retimed paths as RetimedTrajectory objects (from objects, entries of retimed.json or the
    file's dict), or None."""
    if retimed is None:
        return None
    from growpath.retime import RetimedTrajectory

    if isinstance(retimed, dict):
        retimed = retimed["paths"]
    return [r if isinstance(r, RetimedTrajectory) else RetimedTrajectory.from_dict(r) for r in retimed]


def _retime_figures(figures_module, retimed, labels, retimed_dir, out_dir, say, written) -> dict[str, list[Path]]:
    """The retiming figures of the feasible retimed paths among ``labels``: those ``growpath
    retime`` already drew into ``retimed_dir``, the others drawn into ``out_dir``."""
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    found = {}
    for r in retimed:
        if not r.feasible or r.label not in labels:
            continue
        existing = figures_module.retime_figure_files(r, retimed_dir) if retimed_dir is not None else []
        if existing and all(f.exists() for f in existing):
            found[r.label] = existing
        else:
            say(f"retiming figures of {r.label!r}")
            found[r.label] = figures_module.retime_figures(r, out_dir)
            for f in found[r.label]:
                written[f.name] = f
    return found


def write_all(data: dict, out_dir: str | os.PathLike[str], progress: Callable[[str], None] | None = None, retimed=None,
              retimed_dir: str | os.PathLike[str] | None = None, figures: str | bool = "best",
              retimed_figures_dir: str | os.PathLike[str] | None = None) -> WrittenOutputs:
    """``viewer.html`` and ``report.html`` of a results dict into ``out_dir``, then the figures
    (PNG + SVG) and the report again with them embedded, so that the answer is never kept waiting
    by matplotlib; ``progress(text)`` is told each step. ``figures``: "best" (default) the best
    optimum of each homotopy class (of a search of seed combinations: every path), "all" every
    optimum, "none" (or False) no figures (:func:`growpath.results.shown_paths`). With ``retimed``
    (RetimedTrajectory objects or entries of retimed.json, matched to the paths by label): the
    viewer plays the time-optimal motions too and the report shows the minimum times and the
    retiming figures of the paths drawn, taken from ``retimed_dir`` if ``growpath retime``
    (:func:`growpath.figures.retime_figures`) wrote them there, else drawn into
    ``retimed_figures_dir`` (default ``out_dir``). Returns the files and when they were written
    (:class:`WrittenOutputs`)."""
    from growpath.scene import Scene
    from growpath.viewer import write_viewer

    began, began_cpu = time.perf_counter(), time.process_time()
    which = figure_choice(figures)
    say = progress or (lambda text: None)
    scene = Scene(data)
    retimed = _retimed_objects(retimed)
    written = WrittenOutputs()
    say("viewer.html")
    written["viewer"] = write_viewer(scene, out_dir, retimed=retimed)
    drawing = which != "none" and importlib.util.find_spec("matplotlib") is not None
    say("report.html")
    written["report"] = write_report(data, out_dir, None, "viewer.html", retimed, None, figures_pending=drawing)
    written.answer_seconds, written.answer_cpu_seconds = time.perf_counter() - began, time.process_time() - began_cpu
    if not drawing:  # matplotlib is an optional dependency (extra "plot")
        say("figures left out" if which == "none" else "no figures: matplotlib is not installed (pip install 'growpath[plot]')")
        return written
    written.figure_paths = shown_paths(data, which)
    say(f"figures 3-6 of {len(written.figure_paths)} of the {len(scene.paths)} paths ({which})")
    from growpath import figures as figures_module
    figs = figures_module.write_figures(scene, out_dir, paths=which)
    for name, files in figs.items():
        for fmt, path in files.items():
            written[f"{name}.{fmt}"] = path
    retimed_figures = None
    if retimed is not None:
        labels = {scene.paths[i]["label"] for i in written.figure_paths}
        retimed_figures = _retime_figures(figures_module, retimed, labels, retimed_dir, retimed_figures_dir or out_dir, say, written)
    say("report.html with the figures")
    written["report"] = write_report(data, out_dir, figs, "viewer.html", retimed, retimed_figures, figure_paths=written.figure_paths)
    written.figure_seconds, written.figure_cpu_seconds = time.perf_counter() - began, time.process_time() - began_cpu
    return written
