"""The paper's Figs. 3-6 from a results dict (``growpath.load_results``), as PNG and SVG.

    from growpath import figures, load_results
    written = figures.write_figures(load_results("out/results.json"), "out")

The paths drawn are by default the best optimum of each homotopy class (an automatic search's
near-equal optima of one class are one panel, one curve; a search of seed combinations draws every
path), every optimum with ``paths="all"`` (:func:`drawn_scene`).

- Fig. 3 (``fig3_paths``): every path drawn in 3-D, one panel each: the obstacles, the arm's
  collision boxes at several instants (lighter = earlier), the tip's trace and the obstacles'
  seed points of that path; the global optimum's panel is marked.
- Fig. 4 (``fig4_convergence``): the best path's convergence per line search: (a) |gradient|,
  (b) decrease of J, (c) J_d, (d) J_o; the boundary between BFGS runs is marked.
- Fig. 5 (``fig5_joints``): joint displacements against the path parameter s = k t / T, every path drawn.
- Fig. 6 (``fig6_dynamics``): torque, velocity, acceleration and jerk of the best path against time,
  with the actuator limits tau^c, omega^c, zeta^c (the paper sets no acceleration limit).

The time-optimal motion of a path (a :class:`growpath.retime.RetimedTrajectory` ``r``, given as the
argument: this module does not import growpath.retime, which calls it) gets its own figures:
``retime_<label>_speed`` (the path speed against the maximum-velocity curve and the controllable
set), ``_torque``, ``_velocity`` (and ``_jerk`` if jerk-limited) against their limits over time
(:func:`retime_figures`).

Only the data of the file is used (link poses by the native forward kinematics): nothing is
re-solved. matplotlib runs on its Agg backend.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from growpath.results import data_class_groups, shown_paths  # noqa: E402
from growpath.scene import Scene  # noqa: E402

__all__ = ["FIGURES", "DPI", "write_figures", "drawn_scene", "fig3_paths", "fig4_convergence", "fig5_joints", "fig6_dynamics",
           "retime_figures", "retime_figure_files"]

#: Figure name -> size in inches; PNGs are written at :data:`DPI`.
FIGURES = {
    "fig3_paths": (11.0, 9.0),
    "fig4_convergence": (10.0, 7.0),
    "fig5_joints": (10.0, 7.5),
    "fig6_dynamics": (11.0, 8.0),
}
DPI = 100
#: Fixed subplot margins (figure fractions) of the 2-D figures: matplotlib's constrained layout
#: measured every text of a figure for a second full pass, about half of its drawing time.
_MARGINS = {
    "fig4_convergence": dict(left=0.07, right=0.98, bottom=0.08, top=0.9, wspace=0.18, hspace=0.2),
    "fig5_joints": dict(left=0.08, right=0.98, bottom=0.07, top=0.94, hspace=0.12),
    "fig6_dynamics": dict(left=0.07, right=0.98, bottom=0.07, top=0.92, wspace=0.16, hspace=0.18),
}

PATH_COLOURS = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"]
JOINT_COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2"]


def _path_order(scene: Scene) -> list[int]:
    return list(range(len(scene.paths)))


def _label(scene: Scene, i: int) -> str:
    p = scene.paths[i]
    mark = " \u2605" if i == scene.best else ""
    conv = "" if p["converged"] else ", NOT converged"
    folded = f" (best of {scene.stands_for[i]})" if scene.stands_for[i] > 1 else ""
    return f"{p['label']}{mark}{folded}: $J_d$ = {p['J_d']:.4f}{conv}"


class _Faces:
    """The translucent faces of one 3-D panel, gathered into a single Poly3DCollection so that
    mplot3d depth-sorts every face against every other (painter's algorithm over all bodies and
    instants): one collection per body would be sorted as a whole, which draws far boxes of one
    instant over near boxes of another."""

    def __init__(self):
        self.polys, self.face, self.edge, self.width = [], [], [], []

    def add(self, vertices: np.ndarray, faces, facecolor, edgecolor, alpha, linewidth=0.6):
        from matplotlib.colors import to_rgba

        for f in faces:
            self.polys.append(vertices[f])
            self.face.append(to_rgba(facecolor, alpha))
            self.edge.append(to_rgba(edgecolor, min(1.0, 0.35 + alpha)))
            self.width.append(linewidth)

    def add_body(self, body, pose: np.ndarray, facecolor, edgecolor, alpha, linewidth=0.6):
        """A body (``scene.Body``) placed by ``pose``; a curved body's tessellation is drawn
        without its facet edges."""
        if body.smooth:
            edgecolor, linewidth = facecolor, 0.0
        self.add(body.placed(pose), body.faces, facecolor, edgecolor, alpha, linewidth)

    def draw(self, ax, zorder=1):
        """Adds the faces to ``ax``, whose limits the caller sets: matplotlib pads faces of fewer
        vertices than the largest (a curved body's triangles beside quadrilaterals) with
        uninitialised memory, which its data-limit update would read (``autolim``)."""
        collection = Poly3DCollection(self.polys, facecolors=self.face, edgecolors=self.edge, linewidths=self.width)
        collection.set_zorder(zorder)
        ax.add_collection3d(collection, autolim=False)
        return collection


def _instants(samples: int, count: int = 6) -> list[int]:
    return sorted(set(int(round(x)) for x in np.linspace(0, samples - 1, count)))


def fig3_paths(scene: Scene, instants: int = 6):
    """Fig. 3: the optimal paths in 3-D, one panel per path."""
    n = len(scene.paths)
    cols = 2 if n > 1 else 1
    rows = (n + cols - 1) // cols
    fig = plt.figure(figsize=FIGURES["fig3_paths"], dpi=DPI)
    fig.subplots_adjust(left=0.0, right=0.97, bottom=0.05, top=0.93, wspace=0.02, hspace=0.1)
    fig.suptitle(f"Fig. 3  Optimal paths amid the obstacles: the arm at {instants} instants (lighter = earlier), "
                 "the tip's trace; \u2605 = global optimum")
    everything = np.vstack([o.placed(P) for o, P in zip(scene.obstacles, scene.obstacle_poses)]
                           + [b.placed(T) for i in range(n) for T_m in scene.body_poses(i)[::5] for b, T in zip(scene.bodies, T_m)])
    lo, hi = everything.min(axis=0) - 0.02, everything.max(axis=0) + 0.02
    for k, i in enumerate(_path_order(scene)):
        # Explicit drawing order: the faces (depth-sorted among themselves), then the tip's trace
        # and the seed points on top of them.
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d", computed_zorder=False)
        colour = PATH_COLOURS[i % len(PATH_COLOURS)]
        faces = _Faces()
        for o, P in zip(scene.obstacles, scene.obstacle_poses):
            faces.add_body(o, P, "#7f7f7f", "#404040", 0.3)
        poses = scene.body_poses(i)
        picks = _instants(poses.shape[0], instants)
        for r, m in enumerate(picks):
            shade = 0.15 + 0.55 * r / max(1, len(picks) - 1)
            for b, body in enumerate(scene.bodies):
                faces.add_body(body, poses[m, b], colour, "#202020", shade, 0.4)
        faces.draw(ax, zorder=1)
        tip = scene.tip_trace(i)
        ax.plot(tip[:, 0], tip[:, 1], tip[:, 2], color="black", lw=1.6, label="tip trace", zorder=3)
        ax.scatter(*tip[0], color="black", marker="o", s=18, zorder=4, depthshade=False)
        ax.scatter(*tip[-1], color="black", marker="^", s=24, zorder=4, depthshade=False)
        seeds = np.array(scene.obstacle_seeds_world(i)).reshape(-1, 3)  # (0, 3) without obstacles
        ax.scatter(seeds[:, 0], seeds[:, 1], seeds[:, 2], color="gold", edgecolor="black", s=40, marker="*", label="obstacle seed points",
                   depthshade=False, zorder=5)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(hi - lo), zoom=1.0)  # equal scale on the three axes
        ax.view_init(elev=22, azim=-28)
        ax.set_xlabel("$X_B$ (m)")
        ax.set_ylabel("$Y_B$ (m)")
        ax.set_zlabel("$Z_B$ (m)")
        ax.tick_params(labelsize=7)
        title = _label(scene, i)
        ax.set_title(title, fontsize=11, y=0.98, fontweight="bold" if i == scene.best else "normal",
                     color="#b00000" if i == scene.best else "black")
        if k == 0:
            handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=9)
    return fig


def _history(path: dict, key: str) -> list[np.ndarray]:
    return [np.asarray(r["history"][key], dtype=float) for r in path["runs"]]


def fig4_convergence(scene: Scene, path: int | None = None):
    """Fig. 4: convergence of one path (default the best) per line search."""
    i = scene.best if path is None else path
    if i is None:
        i = 0
    p = scene.paths[i]
    fig, axes = plt.subplots(2, 2, figsize=FIGURES["fig4_convergence"], dpi=DPI, sharex=True)
    fig.subplots_adjust(**_MARGINS["fig4_convergence"])
    fig.suptitle(f"Fig. 4  Convergence of the {p['label']!r} path per line search ({len(p['runs'])} BFGS runs; "
                 "J = $J_d$ + $w_o J_o$ with the run's $w_o$)")
    panels = [
        ("gradient_norm", "(a) |gradient of J| at the line-search minimum", True),
        ("decrease", "(b) decrease of J per line search, $J^{i-1} - J^i$", True),
        ("J_d", "(c) $J_d$", False),
        ("J_o", "(d) $J_o$ (m$^2$)", True),
    ]
    for ax, (key, title, log) in zip(axes.flat, panels):
        start = 1
        for r, values in enumerate(_history(p, key)):
            x = np.arange(start, start + len(values))
            y = values.copy()
            if log:
                y = np.where(y > 0, y, np.nan)
            run = p["runs"][r]
            weight = "\\rho" if run.get("kind") == "augmented_lagrangian" else "w_o"
            ax.plot(x, y, marker=".", ms=3, lw=1, color=PATH_COLOURS[(r + 1) % len(PATH_COLOURS)],
                    label=f"BFGS run {r + 1} (${weight}$ = {run['obstacle_weight']:.3g})")
            if r > 0:
                ax.axvline(start - 0.5, color="black", ls="--", lw=1)
            start += len(values)
        if log and any((values > 0).any() for values in _history(p, key)):
            ax.set_yscale("log")
        elif log:
            title += " (all zero)"
        ax.set_title(title)
        ax.grid(True, which="major", alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("line search (cumulative; dashed = start of the next BFGS run)")
    axes[0, 0].legend(fontsize=8)
    return fig


def fig5_joints(scene: Scene):
    """Fig. 5: joint displacements against s = k t / T for every path."""
    n = scene.problem.dof
    k, T = scene.problem.knot_intervals, scene.problem.time
    fig, axes = plt.subplots(n, 1, figsize=FIGURES["fig5_joints"], dpi=DPI, sharex=True)
    fig.subplots_adjust(**_MARGINS["fig5_joints"])
    axes = np.atleast_1d(axes)
    fig.suptitle("Fig. 5  Joint displacements against the path parameter s = k t / T")
    for i, p in enumerate(scene.paths):
        t = np.asarray(p["trajectory"]["t"])
        q = np.asarray(p["trajectory"]["q"])
        s = k * t / T
        best = i == scene.best
        for j in range(n):
            axes[j].plot(s, np.degrees(q[:, j]), color=PATH_COLOURS[i % len(PATH_COLOURS)], lw=2.4 if best else 1.3,
                         ls="-" if best else "--", label=_label(scene, i))
    for j, ax in enumerate(axes):
        ax.set_ylabel(rf"$\theta_{j + 1}$ (deg)")
        ax.grid(True, alpha=0.3)
        ax.set_xlim(0, k)
    axes[-1].set_xlabel("s")
    axes[0].legend(fontsize=8, ncol=2)
    return fig


def fig6_dynamics(scene: Scene, path: int | None = None):
    """Fig. 6: torque, velocity, acceleration and jerk of one path (default the best) against time."""
    i = scene.best if path is None else path
    if i is None:
        i = 0
    p = scene.paths[i]
    tr = {key: np.asarray(v, dtype=float) for key, v in p["trajectory"].items()}
    lim = scene.problem.limits
    n = scene.problem.dof
    fig, axes = plt.subplots(2, 2, figsize=FIGURES["fig6_dynamics"], dpi=DPI, sharex=True)
    fig.subplots_adjust(**_MARGINS["fig6_dynamics"])
    fig.suptitle(f"Fig. 6  Torque, velocity, acceleration and jerk of the {p['label']!r} path (dashed: actuator limits ±)")
    panels = [
        (axes[0, 0], "tau", lim.torque, r"(a) torque $\tau$ (N m)", r"\tau^c"),
        (axes[0, 1], "qd", lim.velocity, r"(b) velocity $\omega$ (rad/s)", r"\omega^c"),
        (axes[1, 0], "qdd", None, r"(c) acceleration $\alpha$ (rad/s$^2$)", None),
        (axes[1, 1], "jerk", lim.jerk, r"(d) jerk $\zeta$ (rad/s$^3$)", r"\zeta^c"),
    ]
    for ax, key, limit, title, name in panels:
        for j in range(n):
            c = JOINT_COLOURS[j % len(JOINT_COLOURS)]
            ax.plot(tr["t"], tr[key][:, j], color=c, lw=1.6, label=f"joint {j + 1}")
        if limit is not None:
            # One dashed pair of lines per distinct limit, in the joint's colour (grey if shared).
            for value in sorted(set(float(v) for v in limit), reverse=True):
                joints = [j for j in range(n) if float(limit[j]) == value]
                c = JOINT_COLOURS[joints[0] % len(JOINT_COLOURS)] if len(joints) == 1 else "#555555"
                which = ", ".join(str(j + 1) for j in joints)
                for sign in (1, -1):
                    ax.axhline(sign * value, color=c, ls="--", lw=1.1,
                               label=f"$\\pm{name}$ joint{'s' if len(joints) > 1 else ''} {which} = {value:g}" if sign > 0 else None)
        else:
            ax.text(0.98, 0.97, "no actuator limit on the acceleration in the paper\n(only its boundary values: 0 at t = 0 and T)",
                    transform=ax.transAxes, ha="right", va="top", fontsize=8.5,
                    bbox=dict(boxstyle="round", fc="#fff8dc", ec="#999999"))
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        ax.axhline(0, color="black", lw=0.5)
        ax.legend(fontsize=7.5, ncol=2, loc="upper right" if limit is not None else "lower left")
    for ax in axes[1]:
        ax.set_xlabel("t (s)")
    return fig


_MAKERS = {"fig3_paths": fig3_paths, "fig4_convergence": fig4_convergence, "fig5_joints": fig5_joints, "fig6_dynamics": fig6_dynamics}


def drawn_scene(data: dict | Scene, paths: str | Sequence[int] = "best") -> Scene:
    """The scene of the paths the figures draw: ``paths`` "best" (the best optimum of each
    homotopy class, each standing for its class's optima; a search of seed combinations: every
    path), "all", or path indices (:func:`growpath.results.shown_paths`)."""
    scene = data if isinstance(data, Scene) else Scene(data)
    if not isinstance(paths, str):
        return scene.with_paths(list(paths))
    indices = shown_paths(scene.data, paths)
    if paths != "best":
        return scene.with_paths(indices)
    size = {group[0]: len(group) for group in data_class_groups(scene.data)}
    return scene.with_paths(indices, [size[i] for i in indices])


def _save(fig, out: Path, name: str, formats) -> dict[str, Path]:
    """Writes one figure in each format (to a temporary name, then renamed)."""
    files = {}
    for fmt in formats:
        target = out / f"{name}.{fmt}"
        temporary = target.with_name(f".{target.name}.partial")
        fig.savefig(temporary, format=fmt, dpi=DPI)
        os.replace(temporary, target)
        files[fmt] = target
    return files


def write_figures(data: dict | Scene, out_dir: str | os.PathLike[str], formats=("png", "svg"),
                  paths: str | Sequence[int] = "best") -> dict[str, dict[str, Path]]:
    """Writes each figure as ``out_dir/NAME.png`` and ``.svg`` of the paths ``paths`` (see
    :func:`drawn_scene`: by default the best optimum of each class); returns {name: {format: path}}."""
    scene = drawn_scene(data, paths)
    if not scene.paths:
        raise ValueError("figures: no path to draw")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, dict[str, Path]] = {}
    for name, make in _MAKERS.items():
        fig = make(scene)
        try:
            written[name] = _save(fig, out, name, formats)
        finally:
            plt.close(fig)
    return written


# ---------------------------------------------------------------------------------------------
# The time-optimal motion along a path (growpath.retime)


def _figure_kinds(r) -> tuple[str, ...]:
    return ("speed", "torque", "velocity") + (("jerk",) if r.qddd is not None else ())


def retime_figure_files(r, out_dir: str | os.PathLike[str], stem: str | None = None) -> list[Path]:
    """The files :func:`retime_figures` writes for ``r`` into ``out_dir`` (in its order)."""
    stem = stem or f"retime_{r.file_stem}"
    return [Path(out_dir) / f"{stem}_{kind}.{ext}" for kind in _figure_kinds(r) for ext in ("png", "svg")]


def _joint_figure(r, values: np.ndarray, limits, symbol: str, unit: str, title: str, targets: list[Path]) -> None:
    """One panel per joint: ``values`` (m, n) over the samples' time against +-``limits``."""
    n = values.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(7, 1.9 * n + 0.6), sharex=True)
    for j, ax in enumerate(np.atleast_1d(axes)):
        ax.plot(r.t, values[:, j], color="tab:blue", lw=1.2)
        if np.isfinite(limits[j]):
            for sign in (1, -1):
                ax.axhline(sign * limits[j], color="tab:red", lw=0.8, ls="--")
        ax.set_ylabel(f"{symbol}{j + 1} ({unit})")
    np.atleast_1d(axes)[-1].set_xlabel("t (s)")
    np.atleast_1d(axes)[0].set_title(f"{r.label}: {title}")
    fig.tight_layout()
    for target in targets:
        fig.savefig(target, dpi=130)
    plt.close(fig)


def retime_figures(r, out_dir: str | os.PathLike[str], stem: str | None = None) -> list[Path]:
    """PNG and SVG each: the path speed sdot(s) against the maximum-velocity curve and the
    controllable set (and the motion without jerk limits, if jerk-limited), and the joint
    torques, velocities (and jerks, if jerk-limited) against their limits over time."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = stem or f"retime_{r.file_stem}"
    written = []

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(r.s, np.where(np.isfinite(r.sd_max), r.sd_max, np.nan), color="tab:red", lw=1, label="maximum-velocity curve (limits at s)")
    ax.plot(r.s, r.sd_controllable, color="tab:green", lw=1, ls="--", label="controllable set (upper)")
    if r.sd_without_jerk is not None:
        ax.plot(r.s, r.sd_without_jerk, color="tab:orange", lw=1, label=r"time-optimal $\dot s(s)$ without jerk limits")
    ax.plot(r.s, r.sd, color="tab:blue", lw=1.6, label=r"jerk-limited $\dot s(s)$" if r.qddd is not None else r"time-optimal $\dot s(s)$")
    ax.axhline(r.knot_intervals / r.original_time, color="grey", lw=0.8, ls=":", label=f"original motion (T = {r.original_time:g} s)")
    ax.set_ylim(0, 2.0 * float(np.max(r.sd)))
    ax.set_xlim(0, r.knot_intervals)
    ax.set_xlabel("path parameter s")
    ax.set_ylabel(r"path speed $\dot s$ (1/s)")
    ax.set_title(f"{r.label}: minimum time {r.total_time:.4f} s")
    ax.legend(fontsize=8, loc="upper center")
    fig.tight_layout()
    for ext in ("png", "svg"):
        target = out / f"{stem}_speed.{ext}"
        fig.savefig(target, dpi=130)
        written.append(target)
    plt.close(fig)

    panels = [("torque", r.tau, r.limits["torque"], "tau", "N m", "joint torques (rnea) and limits"),
              ("velocity", r.qd, r.limits["velocity"], "qd", "rad/s", "joint velocities and limits")]
    if r.qddd is not None:
        panels.append(("jerk", r.qddd, r.limits["jerk"], "qddd", "rad/s^3", "joint jerks and limits"))
    for kind, values, limits, symbol, unit, title in panels:
        targets = [out / f"{stem}_{kind}.{ext}" for ext in ("png", "svg")]
        _joint_figure(r, values, limits, symbol, unit, title, targets)
        written += targets
    return written
