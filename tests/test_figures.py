"""Figs. 3-6, the report and `growpath plot`, all from a stored results file (nothing re-solved)."""

import json
import subprocess
import sys
import xml.etree.ElementTree as ET

import matplotlib.image as mpimg
import numpy as np
import pytest

import growpath
from growpath import figures
from growpath.cli import table, table_data
from growpath.results import search_from_dict
from growpath.scene import Scene


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    """A results file of the fast global search of the paper's example."""
    out = tmp_path_factory.mktemp("results")
    result = growpath.global_search(growpath.paper_example(), method="fast")
    written = growpath.write_results(result, out)
    return {"file": written["json"], "data": growpath.load_results(written["json"]), "result": result}


@pytest.fixture(scope="module")
def drawn(stored, tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    return figures.write_figures(stored["data"], out)


def _content(png):
    """Fraction of pixels that differ from the background (the most common colour), and pixel std."""
    image = mpimg.imread(png)[..., :3]
    flat = (image.reshape(-1, 3) * 255).round().astype(np.int32)
    keys = flat[:, 0] * 65536 + flat[:, 1] * 256 + flat[:, 2]
    values, counts = np.unique(keys, return_counts=True)
    background = values[np.argmax(counts)]
    return float(np.mean(keys != background)), float(image.std())


@pytest.mark.parametrize("name", list(figures.FIGURES))
def test_every_figure_is_a_real_drawn_image_and_valid_svg(drawn, name):
    files = drawn[name]
    image = mpimg.imread(files["png"])
    width, height = figures.FIGURES[name]
    assert image.shape[:2] == (round(height * figures.DPI), round(width * figures.DPI))
    drawn_fraction, std = _content(files["png"])
    assert drawn_fraction > 0.03, f"{name}: only {drawn_fraction:.1%} of the pixels are drawn"
    assert std > 0.05
    root = ET.parse(files["svg"]).getroot()
    assert root.tag.endswith("svg")
    assert len(list(root.iter())) > 100


def test_fig3_panels_and_tip(stored):
    scene = Scene(stored["data"])
    fig = figures.fig3_paths(scene)
    try:
        axes = [ax for ax in fig.axes if ax.name == "3d"]
        assert len(axes) == 4
        titles = [ax.get_title() for ax in axes]
        assert sum("\u2605" in t for t in titles) == 1 and "\u2605" in titles[stored["data"]["best"]]
        assert all("J_d" in t for t in titles)
    finally:
        figures.plt.close(fig)
    # Depth order: one collection of faces per panel (depth-sorted face by face), the trace and
    # the seed points drawn after it in an explicit order.
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = figures.fig3_paths(scene)
    try:
        for ax in (a for a in fig.axes if a.name == "3d"):
            assert ax.computed_zorder is False
            collections = [c for c in ax.collections if isinstance(c, Poly3DCollection)]
            assert len(collections) == 1
            faces = sum(len(o.faces) for o in scene.obstacles) + 6 * sum(len(b.faces) for b in scene.bodies)
            assert len(collections[0].get_facecolor()) == faces
            alphas = collections[0].get_facecolor()[:, 3]
            assert alphas.min() < 0.2 < 0.6 < alphas.max()  # lighter = earlier
            trace = [ln for ln in ax.get_lines() if ln.get_label() == "tip trace"][0]
            assert trace.get_zorder() > collections[0].get_zorder()
    finally:
        figures.plt.close(fig)
    # The tip is link 3's far end: at q = start it is the FK of (0.5, 0, 0) in link 3's frame.
    assert np.allclose(scene.tip_point, [0.5, 0.0, 0.0])
    T = growpath._core.forward_kinematics(scene.robot, scene.paths[0]["trajectory"]["q"][0])[-1]
    assert np.allclose(scene.tip_trace(0)[0], T[:3, :3] @ [0.5, 0, 0] + T[:3, 3])


def test_fig4_marks_the_bfgs_runs(stored):
    scene = Scene(stored["data"])
    fig = figures.fig4_convergence(scene)
    try:
        best = stored["data"]["paths"][stored["data"]["best"]]
        assert len(best["runs"]) == 2
        ax = fig.axes[0]
        lines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]
        assert len(lines) == 2  # one curve per BFGS run
        total = sum(len(r["history"]["J"]) for r in best["runs"])
        assert lines[-1].get_xdata()[-1] == total
        assert ax.get_yscale() == "log"
    finally:
        figures.plt.close(fig)


def test_fig4_draws_a_path_whose_J_o_stays_zero(stored):
    """A collision-free history (as in the constrained mode) cannot be log-scaled: drawn linear."""
    import copy

    data = copy.deepcopy(stored["data"])
    for run in data["paths"][data["best"]]["runs"]:
        run["history"]["J_o"] = [0.0] * len(run["history"]["J_o"])
    fig = figures.fig4_convergence(Scene(data))
    try:
        ax = fig.axes[3]
        assert ax.get_yscale() == "linear" and "all zero" in ax.get_title()
        assert fig.axes[0].get_yscale() == "log"
    finally:
        figures.plt.close(fig)


def test_fig4_labels_the_weight_of_each_kind_of_run(stored):
    import copy

    data = copy.deepcopy(stored["data"])
    runs = data["paths"][data["best"]]["runs"]
    assert [r["kind"] for r in runs] == ["penalty", "penalty"]
    runs[1]["kind"] = "augmented_lagrangian"
    fig = figures.fig4_convergence(Scene(data))
    try:
        labels = [ln.get_label() for ln in fig.axes[0].get_lines() if len(ln.get_xdata()) > 2]
        assert "$w_o$" in labels[0] and "$\\rho$" in labels[1], labels
    finally:
        figures.plt.close(fig)


def test_fig6_draws_the_limits(stored):
    scene = Scene(stored["data"])
    fig = figures.fig6_dynamics(scene)
    try:
        torque = fig.axes[0]
        levels = {round(abs(ln.get_ydata()[0]), 6) for ln in torque.get_lines() if len(set(ln.get_ydata())) == 1}
        assert {1000.0, 200.0} <= levels
        acceleration = fig.axes[2]
        assert any("no actuator limit on the acceleration" in t.get_text() for t in acceleration.texts)
    finally:
        figures.plt.close(fig)


def test_clearance_and_sigma_agree_with_the_stored_J_o(stored):
    scene = Scene(stored["data"])
    for i, p in enumerate(stored["data"]["paths"]):
        assert scene.sigma(i).shape == (len(p["trajectory"]["t"]), 3, 2)
        # J_o is the plain sum over the samples of sum D^P^2 (PAPER.md eq. 10).
        assert scene.obstacle_term(i).sum() == pytest.approx(p["J_o"], rel=1e-6, abs=1e-14)
        assert scene.clearance(i).min() > -1e-3  # a converged path barely touches


def test_table_data_from_the_file_matches_the_cli_table(stored):
    rebuilt = search_from_dict(stored["data"])
    assert table(rebuilt).splitlines()[:-1] == table(stored["result"]).splitlines()[:-1]
    rows = table_data(rebuilt)["rows"]
    assert [r["best"] for r in rows] == [True, False, False, False]


def test_report_holds_table_figures_link_and_parameters(stored, tmp_path):
    from growpath.report import write_all

    written = write_all(stored["data"], tmp_path)
    text = written["report"].read_text()
    best = stored["data"]["paths"][stored["data"]["best"]]
    assert f"{best['J_d']:.4f}" in text and "0.214" in text  # ours and the paper's
    assert text.count("data:image/png;base64,") == 4
    assert 'href="viewer.html"' in text
    assert "Actuator limits" in text and "0.4722" in text
    assert (tmp_path / "viewer.html").exists()
    # Penalty mode: the certificate's columns (the paths graze the cubes between samples), no
    # hard-constraint columns.
    assert '<th class="check">clearance certified over [0, T]</th>' in text and "hard constraints met" not in text
    rows = table_data(search_from_dict(stored["data"]))["rows"]
    assert [r["checks"][0] for r in rows] == ["yes" if p["certificate"]["certified"] else "NO" for p in stored["data"]["paths"]]


def test_plot_command_regenerates_from_a_results_file(stored, tmp_path):
    run = subprocess.run([sys.executable, "-m", "growpath.cli", "plot", str(stored["file"]), "--out", str(tmp_path)],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "plotting" in run.stderr
    for name in figures.FIGURES:
        assert (tmp_path / f"{name}.png").exists() and (tmp_path / f"{name}.svg").exists()
    assert (tmp_path / "viewer.html").exists() and (tmp_path / "report.html").exists()


def test_plot_command_rejects_a_missing_or_bad_file(tmp_path):
    missing = subprocess.run([sys.executable, "-m", "growpath.cli", "plot", str(tmp_path / "nope.json")], capture_output=True, text=True)
    assert missing.returncode == 2 and "not found" in missing.stderr
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"paths": []}))
    run = subprocess.run([sys.executable, "-m", "growpath.cli", "plot", str(bad)], capture_output=True, text=True)
    assert run.returncode == 2 and "results file" in run.stderr
    assert not (tmp_path / "report.html").exists()


def test_report_with_retiming_shows_minimum_times_and_figures(stored, tmp_path):
    from growpath.report import write_all
    from growpath.retime import retime_results

    retimed = retime_results(stored["data"])
    written = write_all(stored["data"], tmp_path, retimed=retimed)
    text = written["report"].read_text()
    assert 'id="minimum-times"' in text and "the fastest" in text
    for r in retimed:
        assert f"{r.total_time:.4f}" in text
        assert all(f'id="retime-{r.label}-{kind}"' in text for kind in ("speed", "torque", "velocity"))
    assert text.count("data:image/png;base64,") == 4 + 3 * len(retimed)  # speed, torque, velocity per path
    assert (tmp_path / "retime_global_speed.png").exists()  # drawn here: no retimed_dir given
    viewer = written["viewer"].read_text()
    assert '"optimal":' in viewer and "time-optimal" in viewer


def test_spheres_and_capsules_are_tessellated_for_drawing():
    """scene.Body: a sphere or capsule spec gets an inscribed drawing mesh (vertices on the
    surface, faces oriented outwards) and keeps its exact spec, which sigma* uses."""
    from growpath.scene import Body, round_mesh

    for spec in ({"type": "sphere", "centre": [0.1, 0.2, 0.3], "radius": 0.05},
                 {"type": "capsule", "a": [0.0, 0.0, 0.0], "b": [0.3, 0.1, -0.2], "radius": 0.04, "seed": [0.1, 0.03, -0.06]}):
        body = Body.from_spec("b", spec)
        assert body.smooth and body.kind == spec["type"] and body.spec["type"] == spec["type"]
        a = np.asarray(spec.get("a", spec.get("centre")), dtype=float)
        b = np.asarray(spec.get("b", spec.get("centre")), dtype=float)
        e = b - a
        t = np.clip(((body.vertices - a) @ e) / max(e @ e, 1e-300), 0.0, 1.0)
        dist = np.linalg.norm(body.vertices - (a + t[:, None] * e), axis=1)
        assert np.allclose(dist, spec["radius"], rtol=0, atol=1e-12)
        centre = body.vertices.mean(axis=0)
        for f in body.triangles():
            p = body.vertices[f]
            assert np.cross(p[1] - p[0], p[2] - p[0]) @ (p.mean(axis=0) - centre) > 0
        assert body.half_diameter == pytest.approx(0.5 * np.linalg.norm(e) + spec["radius"])
    vertices, faces = round_mesh([0, 0, 0], [0, 0, 0], 1.0, segments=8, rings=4)
    assert len(vertices) == 2 + 3 * 8 and len(faces) == 8 + 2 * 8 + 8
    polytope = Body.make("box", np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float), [0.5, 0.5, 0.5])
    assert not polytope.smooth and len(polytope.faces) == 6


def test_cylinders_are_tessellated_for_drawing():
    """scene.Body: a cylinder spec gets the prism over an inscribed polygon (vertices on the rims,
    faces oriented outwards) and keeps its exact spec."""
    from growpath.scene import Body

    spec = {"type": "cylinder", "centre": [0.1, -0.2, 0.3], "axis": [1.0, 2.0, -0.5], "half_length": 0.2, "radius": 0.07}
    body = Body.from_spec("c", spec)
    assert body.smooth and body.kind == "cylinder" and body.spec["type"] == "cylinder"
    axis = np.asarray(spec["axis"]) / np.linalg.norm(spec["axis"])
    rel = body.vertices - spec["centre"]
    along = rel @ axis
    assert np.allclose(np.abs(along), 0.2, rtol=0, atol=1e-12)
    assert np.allclose(np.linalg.norm(rel - np.outer(along, axis), axis=1), 0.07, rtol=0, atol=1e-12)
    for f in body.triangles():
        p = body.vertices[f]
        assert np.cross(p[1] - p[0], p[2] - p[0]) @ (p.mean(axis=0) - np.asarray(spec["centre"])) > 0
    assert body.half_diameter == pytest.approx(np.hypot(0.2, 0.07))


def test_figures_of_a_problem_without_obstacles(tmp_path):
    """No obstacles, so no seed points: Fig. 3 draws the arm and its path all the same."""
    spec = growpath.paper_example().to_dict()
    del spec["obstacles"], spec["search"], spec["reference"]
    result = growpath.global_search(growpath.problem_from_dict(spec), method="fast")
    assert len(result.paths) == 1 and result.best is not None
    data = growpath.load_results(growpath.write_results(result, tmp_path)["json"])
    written = figures.write_figures(data, tmp_path)
    assert _content(written["fig3_paths"]["png"])[0] > 0.03
