"""``viewer.html``: a self-contained 3-D viewer of a stored search, opened from disk with no
network and no server.

The page plays the precomputed link poses of every path (no kinematics in JavaScript), shows the
obstacles, the arm's collision bodies, the seed points, and on demand the grown bodies of a
link/obstacle pair at the current instant (A(sigma) = p + sigma (x - p) about each seed, with that
instant's sigma*), with a side panel of J_d, J_o and the clearance (see :mod:`growpath.scene`).

three.js (pinned in ``viewer/package.json`` and ``viewer/package-lock.json``) is inlined into the
page: its ES modules ``three.module.js``, ``three.core.js`` and ``OrbitControls.js`` become
``data:`` URLs of an import map. ``make install`` copies them from ``viewer/node_modules`` into
``growpath/assets/three`` so that the built package carries them; in a source checkout without that
copy they are read from ``viewer/node_modules/three`` directly.
"""

from __future__ import annotations

import base64
import html
import json
import os
from importlib import resources
from pathlib import Path

import numpy as np

from growpath import __version__
from growpath.scene import Scene

__all__ = ["three_files", "viewer_data", "viewer_html", "write_viewer"]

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
    roots.append(Path(__file__).resolve().parents[2] / "viewer" / "node_modules" / "three")
    return roots


def three_files() -> dict[str, str]:
    """The text of the three.js files to inline (and "version", "license"). Raises
    FileNotFoundError naming where it looked if they are not there (run ``make install``)."""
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
    raise FileNotFoundError("three.js build files not found (run `make install`, which runs `npm ci` in viewer/ "
                            "and copies them into the package); looked in: " + ", ".join(tried))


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


def viewer_data(scene: Scene) -> dict:
    """Everything the page plays, as JSON-ready data (poses as column-major 4x4 = 16 numbers)."""
    problem = scene.problem
    paths = []
    for i, p in enumerate(scene.paths):
        poses = scene.body_poses(i)  # (l+1, bodies, 4, 4)
        column_major = np.transpose(poses, (0, 1, 3, 2)).reshape(poses.shape[0], poses.shape[1], 16)
        paths.append({
            "label": p["label"],
            "combination": p["combination"],
            "J_d": p["J_d"], "J_o": p["J_o"], "converged": p["converged"],
            "bfgs_runs": p["bfgs_runs"], "line_searches": p["line_searches"],
            "t": _r(p["trajectory"]["t"]),
            "q": _r(p["trajectory"]["q"]),
            "poses": _r(column_major),
            "tip": _r(scene.tip_trace(i)),
            "obstacleSeeds": _r(scene.obstacle_seeds_world(i)),
            "obstacleSeedsLocal": _r(scene.obstacle_seeds(i)),
            "sigma": _r(scene.sigma(i), 8),
            "clearance": _r(scene.clearance(i), 8),
            "Fd": _r(scene.dynamic_integrand(i), 8),
            "Jo_sample": np.asarray(scene.obstacle_term(i)).tolist(),
        })
    every = np.vstack([o.placed(P) for o, P in zip(scene.obstacles, scene.obstacle_poses)] + [scene.tip_trace(i) for i in range(len(scene.paths))])
    lo, hi = every.min(axis=0), every.max(axis=0)
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(hi - lo))
    return {
        "meta": {"T": problem.time, "k": problem.knot_intervals, "l": problem.samples, "dof": problem.dof,
                 "method": scene.data.get("method"), "growpath_version": scene.data.get("growpath_version", __version__)},
        "best": scene.best,
        "view": {"target": _r(centre), "camera": _r(centre + radius * np.array([0.55, -0.95, 0.5]))},
        "bodies": [{"name": b.name, "link": link, "vertices": _r(b.vertices), "triangles": b.triangles(),
                    "seed": _r(b.seed), "d": b.half_diameter} for b, link in zip(scene.bodies, scene.body_link)],
        "obstacles": [{"name": o.name, "vertices": _r(o.vertices), "triangles": o.triangles(), "d": o.half_diameter,
                       "pose": _r(np.asarray(P).T.reshape(16))} for o, P in zip(scene.obstacles, scene.obstacle_poses)],
        "paths": paths,
    }


def _script_json(value) -> str:
    # Safe inside <script>: no "</script", no "<!--".
    return json.dumps(value, separators=(",", ":")).replace("<", "\\u003c")


def viewer_html(data: dict | Scene, title: str | None = None) -> str:
    """The page's HTML text."""
    scene = data if isinstance(data, Scene) else Scene(data)
    three = three_files()
    template = (resources.files("growpath") / "templates" / "viewer.html").read_text(encoding="utf-8")
    method = scene.data.get("method", "?")
    title = title or f"{len(scene.paths)} paths ({method})"
    best = scene.paths[scene.best]["label"] if scene.best is not None else "none converged"
    subtitle = (f"robot {scene.problem.robot}, {len(scene.obstacles)} obstacles, T = {scene.problem.time:g} s, "
                f"k = {scene.problem.knot_intervals}, l = {scene.problem.samples}; global optimum: {best}. "
                f"three.js r{three['version']} (MIT) inlined.")
    page = template.replace("@IMPORTMAP@", _import_map(three).replace("<", "\\u003c"))
    page = page.replace("@DATA@", _script_json(viewer_data(scene)))
    page = page.replace("@TITLE@", html.escape(title)).replace("@SUBTITLE@", html.escape(subtitle))
    license_note = "three.js " + three["version"] + " license:\n" + three["license"].replace("--", "- -")
    return page.replace("<html lang=\"en\">", "<html lang=\"en\">\n<!--\n" + license_note + "\n-->", 1)


def write_viewer(data: dict | Scene, out_dir: str | os.PathLike[str], name: str = "viewer.html") -> Path:
    """Writes ``out_dir/viewer.html``; returns its path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    target = out / name
    temporary = target.with_name(f".{target.name}.partial")
    temporary.write_text(viewer_html(data), encoding="utf-8")
    os.replace(temporary, target)
    return target
