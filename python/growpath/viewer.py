"""``viewer.html``: a self-contained 3-D viewer of a stored search, opened from disk with no
network and no server.

The page plays the precomputed link poses of every path (no kinematics in JavaScript: the poses are
evaluated in Python at :data:`FRAMES_PER_SAMPLE` frames per sampling interval from the stored
B-spline coefficients, and the page only interpolates between frames, positions linearly and
orientations by slerp), optionally with each path's time-optimal motion (``retimed``, see
:mod:`growpath.retime`) beside its fixed-time one: the frames are uniform in the path parameter s
and each timing is just the time of every frame (t = s T / k, or the retimed t(s)), so a toggle
switches the time law while the geometry stays the same. It shows the
obstacles, the arm's collision bodies, the seed points, and on demand the grown bodies of a
link/obstacle pair at the current instant (A(sigma) = p + sigma (x - p) about each seed, with that
instant's sigma*), with a side panel of J_d, J_o and the clearance (see :mod:`growpath.scene`), and where the results
have them the hard-constraint report and the clearance certificate of each path
(:func:`growpath.results.check_cells`). For an automatic search the panel lists every distinct
optimum (J_d, class, how and in which phase it was found; a click shows it) and the search's
summary and failures (:func:`growpath.results.automatic_cells`, the report's cells). Classes come
first: the path list and the list of optima show the best optimum of each homotopy class (with
how many optima it stands for); a checkbox shows every optimum.

three.js (pinned in ``viewer/package.json`` and ``viewer/package-lock.json``) is inlined into the
page: its ES modules ``three.module.js``, ``three.core.js`` and ``OrbitControls.js`` become
``data:`` URLs of an import map. They are vendored in ``growpath/assets/three`` with three's
LICENSE and package.json (``make three-update`` refreshes them from ``npm ci`` after a change of
the pin; tests/test_install.py checks them against npm's), so every wheel or sdist carries them
and no npm is needed to install growpath.
"""

from __future__ import annotations

import base64
import html
import json
import os
from importlib import resources
from pathlib import Path

import numpy as np

from growpath._version import __version__
from growpath.results import automatic_cells, check_cells, data_class_groups, failed_label, search_from_dict
from growpath.violations import violation_text
from growpath.scene import Scene, dynamic_integrand

__all__ = ["three_files", "viewer_data", "viewer_html", "write_viewer", "retimed_time_at"]

#: The three.js files the page inlines, by their path inside the npm package.
THREE_FILES = {
    "core": "build/three.core.js",
    "module": "build/three.module.js",
    "orbit": "examples/jsm/controls/OrbitControls.js",
}


def _three_roots() -> list[Path]:
    roots = []
    if os.environ.get("GROWPATH_THREE_DIR"):
        roots.append(Path(os.environ["GROWPATH_THREE_DIR"]))
    roots.append(Path(str(resources.files("growpath") / "assets" / "three")))
    return roots


def three_files() -> dict[str, str]:
    """The text of the three.js files to inline (and "version", "license"). Raises
    FileNotFoundError naming where it looked if they are not there (an incomplete install)."""
    tried = []
    for root in _three_roots():
        paths = {key: root / rel for key, rel in THREE_FILES.items()}
        if all(p.is_file() for p in paths.values()):
            out = {key: p.read_text(encoding="utf-8") for key, p in paths.items()}
            package = root / "package.json"
            out["version"] = json.loads(package.read_text())["version"] if package.is_file() else "unknown"
            license_file = root / "LICENSE"
            out["license"] = license_file.read_text(encoding="utf-8") if license_file.is_file() else "MIT"
            return out
        tried.append(str(root))
    raise FileNotFoundError("three.js build files not found: an incomplete growpath package (reinstall it: "
                            "`pip install .` or `make install` in a source checkout); looked in: " + ", ".join(tried))


def _data_url(text: str) -> str:
    return "data:text/javascript;base64," + base64.b64encode(text.encode("utf-8")).decode("ascii")


def _import_map(three: dict[str, str]) -> str:
    module = three["module"].replace("from './three.core.js'", "from 'three/core'")
    if "./three.core.js" in module:
        raise ValueError("three.module.js imports three.core.js in an unexpected way")
    return json.dumps({"imports": {
        "three": _data_url(module),
        "three/core": _data_url(three["core"]),
        "three/addons/controls/OrbitControls.js": _data_url(three["orbit"]),
    }})


def _r(a, digits: int = 6):
    """Rounded nested lists (keeps the page small)."""
    return np.round(np.asarray(a, dtype=float), digits).tolist()


#: Frames per sampling interval of the stored path at which the poses are precomputed (the page
#: interpolates between frames: slerp of the orientations, lerp of the positions).
FRAMES_PER_SAMPLE = 4


def _retimed_arrays(r) -> dict | None:
    """The grid and samples of a retimed path (a RetimedTrajectory or an entry of retimed.json),
    or None if it is infeasible."""
    if isinstance(r, dict):
        if not r.get("feasible"):
            return None
        grid, tr = r["grid"], r["trajectory"]
        out = {key: np.asarray(grid[key], dtype=float) for key in ("s", "sd", "sdd", "t_grid")}
        out.update(total_time=float(r["total_time"]), t=np.asarray(tr["t"], dtype=float), qd=np.asarray(tr["qd"], dtype=float),
                   tau=np.asarray(tr["tau"], dtype=float), limits=r["limits"], label=r["label"], J_d=r.get("J_d"),
                   qddd=np.asarray(tr["qddd"], dtype=float) if "qddd" in tr else None)
        return out
    if not r.feasible:
        return None
    return {"s": r.s, "sd": r.sd, "sdd": r.sdd, "t_grid": r.t_grid, "total_time": r.total_time, "t": r.t, "qd": r.qd, "tau": r.tau,
            "limits": {k: [None if not np.isfinite(x) else float(x) for x in v] for k, v in r.limits.items()}, "label": r.label, "J_d": r.J_d,
            "qddd": r.qddd}


def retimed_time_at(r: dict, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Time and path speed of the retimed motion at path positions ``s``: exact for its piecewise
    constant path acceleration (sdot^2 = sdot_i^2 + 2 sddot_i (s - s_i) on [s_i, s_i+1], and
    t = t_i + 2 (s - s_i) / (sdot_i + sdot))."""
    grid_s, sd, sdd, tg = r["s"], r["sd"], r["sdd"], r["t_grid"]
    s = np.clip(np.asarray(s, dtype=float), grid_s[0], grid_s[-1])
    i = np.clip(np.searchsorted(grid_s, s, side="right") - 1, 0, len(grid_s) - 2)
    ds = s - grid_s[i]
    speed = np.sqrt(np.maximum(sd[i] ** 2 + 2.0 * sdd[i] * ds, 0.0))
    total = sd[i] + speed
    t = tg[i] + np.where(total > 0, 2.0 * ds / np.where(total > 0, total, 1.0), 0.0)
    return t, speed


def _ratio(values: np.ndarray, limits) -> np.ndarray:
    """max_i |values_i| / limit_i per row (limits None or inf: not counted)."""
    lim = np.array([np.inf if x is None else float(x) for x in limits])
    return np.max(np.abs(values) / lim, axis=1) if np.isfinite(lim).any() else np.zeros(len(values))


def _match_retimed(scene: Scene, retimed) -> list[dict | None]:
    """Per path of the scene, its retimed arrays (None: not retimed or infeasible). ``retimed``: a
    list in the scene's path order or a dict {label: retimed}; entries as :func:`_retimed_arrays`
    takes. A retimed path must carry the same label and J_d as the scene's path."""
    if retimed is None:
        return [None] * len(scene.paths)
    if isinstance(retimed, dict) and "paths" in retimed:
        retimed = retimed["paths"]
    by_label = retimed if isinstance(retimed, dict) else {(r["label"] if isinstance(r, dict) else r.label): r for r in retimed}
    out = []
    for p in scene.paths:
        r = by_label.get(p["label"])
        arrays = None if r is None else _retimed_arrays(r)
        if arrays is not None and arrays["J_d"] is not None and abs(float(arrays["J_d"]) - float(p["J_d"])) > 1e-9 * max(1.0, abs(float(p["J_d"]))):
            raise ValueError(f"retimed path {p['label']!r} has J_d = {arrays['J_d']}, the results file's has {p['J_d']}: "
                             "the retiming is of another search")
        out.append(arrays)
    return out


def viewer_data(scene: Scene, retimed=None, frames_per_sample: int = FRAMES_PER_SAMPLE) -> dict:
    """Everything the page plays, as JSON-ready data (poses as column-major 4x4 = 16 numbers).

    Per path, ``poses``, ``q``, ``sigma`` and ``clearance`` are given at frames uniform in the path
    parameter s (``frame_s``; ``frames_per_sample`` per sampling interval of the stored path, frame
    ``frames_per_sample * m`` = sample m); the motions are time laws over those frames:
    ``motions.fixed`` (the optimised fixed-time motion, t = s T / k) and, with ``retimed`` (see
    :func:`_match_retimed`), ``motions.optimal`` (the time-optimal motion along the same geometry).
    Each motion has ``duration``, ``t`` and ``sd`` (path speed) at the frames, and the largest
    torque and velocity ratios |tau_i|/tau_i^c, |omega_i|/omega_i^c at its own samples; the
    time-optimal one also ``Fd`` there (the paper's F_d; None unless jerk-limited). ``class_best``
    says whether a path is its class's best optimum (shown by default), ``class_size`` how many
    optima its class holds (:func:`growpath.results.data_class_groups`)."""
    problem = scene.problem
    lim = problem.limits
    matched = _match_retimed(scene, retimed)
    paths = []
    per_sample = frames_per_sample
    group_of = {i: group for group in data_class_groups(scene.data) for i in group}
    for i, p in enumerate(scene.paths):
        frames = scene.frames(i, frames_per_sample)
        per_sample = frames["per_sample"]
        poses = scene.body_poses_at(frames["q"])  # (frames, bodies, 4, 4)
        sigma = scene.sigma_at(i, poses)
        column_major = np.transpose(poses, (0, 1, 3, 2)).reshape(poses.shape[0], poses.shape[1], 16)
        tr = p["trajectory"]
        motions = {"fixed": {
            "name": f"fixed time T = {problem.time:g} s", "duration": float(problem.time), "t": _r(frames["t"], 8),
            "sd": _r(np.full(len(frames["t"]), problem.knot_intervals / problem.time)),
            "sample_t": _r(tr["t"], 8), "torque_ratio": _r(_ratio(np.asarray(tr["tau"]), lim.torque), 5),
            "velocity_ratio": _r(_ratio(np.asarray(tr["qd"]), lim.velocity), 5),
        }}
        r = matched[i]
        if r is not None:
            t, speed = retimed_time_at(r, frames["s"])
            t[0], t[-1] = 0.0, r["total_time"]
            motions["optimal"] = {
                "name": f"time-optimal {r['total_time']:.4f} s", "duration": r["total_time"], "t": _r(t, 8), "sd": _r(speed, 5),
                "sample_t": _r(r["t"], 8), "torque_ratio": _r(_ratio(r["tau"], r["limits"]["torque"]), 5),
                "velocity_ratio": _r(_ratio(r["qd"], r["limits"]["velocity"]), 5),
                # F_d of this motion at its samples; None for TOPP-RA, whose jerk is impulsive.
                "Fd": None if r["qddd"] is None else _r(dynamic_integrand(r["tau"], r["qd"], r["qddd"], lim), 8),
            }
        paths.append({
            "label": p["label"],
            "combination": p["combination"],
            "path_class": p.get("class"), "found_by": p.get("found_by"), "found_in": p.get("found_in"),
            "class_best": group_of[i][0] == i, "class_size": len(group_of[i]),
            "J_d": p["J_d"], "J_o": p["J_o"], "converged": p["converged"],
            "checks": check_cells(p.get("constraints"), p.get("certificate")),
            "violations": [violation_text(v) for v in p.get("violations") or ()],
            "bfgs_runs": p["bfgs_runs"], "line_searches": p["line_searches"],
            "minimum_time": None if r is None else r["total_time"],
            "retimed": "feasible" if r is not None else ("infeasible" if retimed is not None else "not retimed"),
            "frame_s": _r(frames["s"], 8),
            "q": _r(frames["q"]),
            "poses": _r(column_major),
            "sigma": _r(sigma, 8),
            "clearance": _r((sigma - 1.0) * scene.pair_half_diameters, 8),
            "motions": motions,
            "tip": _r(scene.tip_trace(i)),
            "obstacleSeeds": _r(scene.obstacle_seeds_world(i)),
            "obstacleSeedsLocal": _r(scene.obstacle_seeds(i)),
            "Fd": _r(scene.dynamic_integrand(i), 8),
            "Jo_sample": np.asarray(scene.obstacle_term(i)).tolist(),
        })
    every = np.vstack([o.placed(P) for o, P in zip(scene.obstacles, scene.obstacle_poses)] + [scene.tip_trace(i) for i in range(len(scene.paths))])
    lo, hi = every.min(axis=0), every.max(axis=0)
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(hi - lo))
    search = search_from_dict(scene.data)
    return {
        "failed": failed_label(search),
        "least_violating": search.least_violating,
        "meta": {"T": problem.time, "k": problem.knot_intervals, "l": problem.samples, "dof": problem.dof, "framesPerSample": per_sample,
                 "retimed": retimed is not None,
                 "method": scene.data.get("method"), "growpath_version": scene.data.get("growpath_version", __version__)},
        "best": scene.best,
        "automatic": automatic_cells(search) if scene.data.get("automatic") is not None else None,
        "view": {"target": _r(centre), "camera": _r(centre + radius * np.array([0.55, -0.95, 0.5]))},
        "bodies": [{"name": b.name, "link": link, "vertices": _r(b.vertices), "triangles": b.triangles(),
                    "seed": _r(b.seed), "d": b.half_diameter, "type": b.kind, "smooth": b.smooth}
                   for b, link in zip(scene.bodies, scene.body_link)],
        "obstacles": [{"name": o.name, "vertices": _r(o.vertices), "triangles": o.triangles(), "d": o.half_diameter,
                       "type": o.kind, "smooth": o.smooth, "pose": _r(np.asarray(P).T.reshape(16))}
                      for o, P in zip(scene.obstacles, scene.obstacle_poses)],
        "paths": paths,
    }


def _script_json(value) -> str:
    # Safe inside <script>: no "</script", no "<!--".
    return json.dumps(value, separators=(",", ":")).replace("<", "\\u003c")


def viewer_html(data: dict | Scene, title: str | None = None, retimed=None) -> str:
    """The page's HTML text; ``retimed``: the time-optimal motions of the paths (see
    :func:`viewer_data`), played beside the fixed-time ones."""
    scene = data if isinstance(data, Scene) else Scene(data)
    three = three_files()
    template = (resources.files("growpath") / "templates" / "viewer.html").read_text(encoding="utf-8")
    method = scene.data.get("method", "?")
    automatic = scene.data.get("automatic") is not None
    title = title or (f"automatic search, {len(scene.paths)} distinct optima ({method})" if automatic else f"{len(scene.paths)} paths ({method})")
    best = scene.paths[scene.best]["label"] if scene.best is not None else (failed_label(search_from_dict(scene.data)) or "none converged")
    subtitle = (f"robot {scene.problem.robot}, {len(scene.obstacles)} obstacles, T = {scene.problem.time:g} s, "
                f"k = {scene.problem.knot_intervals}, l = {scene.problem.samples}; global optimum: {best}. "
                f"three.js r{three['version']} (MIT) inlined.")
    data = viewer_data(scene, retimed)
    license_note = "three.js " + three["version"] + " license:\n" + three["license"].replace("--", "- -")
    # The small placeholders first, then the two large parts spliced in once (each replace of the
    # whole page would copy its megabytes again).
    template = template.replace("@FRAMES@", str(data["meta"]["framesPerSample"])).replace("@TITLE@", html.escape(title))
    template = template.replace("@SUBTITLE@", html.escape(subtitle))
    template = template.replace("<html lang=\"en\">", "<html lang=\"en\">\n<!--\n" + license_note + "\n-->", 1)
    head, rest = template.split("@IMPORTMAP@", 1)
    middle, tail = rest.split("@DATA@", 1)
    return "".join((head, _import_map(three).replace("<", "\\u003c"), middle, _script_json(data), tail))


def write_viewer(data: dict | Scene, out_dir: str | os.PathLike[str], name: str = "viewer.html", retimed=None) -> Path:
    """Writes ``out_dir/viewer.html`` (with ``retimed``: each path's time-optimal motion too);
    returns its path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    target = out / name
    temporary = target.with_name(f".{target.name}.partial")
    temporary.write_text(viewer_html(data, retimed=retimed), encoding="utf-8")
    os.replace(temporary, target)
    return target
