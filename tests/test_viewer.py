"""viewer.html in headless Chromium (Debian's chromium + chromium-driver, `make test-deps`): it
loads from disk with no network, shows every collision body, plays the stored poses (fixed-time
and time-optimal), interpolates between frames, and draws."""

import base64
import io
import json
import os
import re
import shutil
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

import growpath
from growpath.export import resample
from growpath.retime import retime
from growpath.scene import Scene
from growpath.viewer import FRAMES_PER_SAMPLE, retimed_time_at, three_files, viewer_data, viewer_html, write_viewer

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    result = growpath.global_search(growpath.paper_example(), method="fast")
    written = growpath.write_results(result, out)
    data = growpath.load_results(written["json"])
    retimed = [retime(p, result.problem) for p in result.paths]
    return {"dir": out, "data": data, "viewer": write_viewer(data, out), "retimed": retimed,
            "viewer_retimed": write_viewer(data, out, name="viewer_retimed.html", retimed=retimed)}


def _fk(q, link=2):
    return np.asarray(growpath._core.forward_kinematics(growpath._core.Robot.park3r(), list(q))[link])


def test_page_is_self_contained(stored):
    text = stored["viewer"].read_text()
    # No fetch of anything: every script is inline or a data: URL; no http(s) resources.
    assert not re.search(r"""(src|href)\s*=\s*["']https?:""", text)
    assert "<script src" not in text
    importmap = json.loads(re.search(r'<script type="importmap">(.*?)</script>', text, re.S).group(1))
    assert set(importmap["imports"]) == {"three", "three/core", "three/addons/controls/OrbitControls.js"}
    assert all(url.startswith("data:text/javascript;base64,") for url in importmap["imports"].values())
    module = base64.b64decode(importmap["imports"]["three"].split(",", 1)[1]).decode()
    assert "./three.core.js" not in module
    version = three_files()["version"]
    lock = json.loads((Path(__file__).resolve().parents[1] / "viewer" / "package-lock.json").read_text())
    assert lock["packages"]["node_modules/three"]["version"] == version  # the pinned build is the one inlined
    data = json.loads(re.search(r'<script type="application/json" id="growpath-data">(.*?)</script>', text, re.S).group(1))
    assert len(data["paths"]) == 4 and len(data["bodies"]) == 3 and len(data["obstacles"]) == 2
    p = data["paths"][data["best"]]
    frames = stored["data"]["problem"]["path"]["samples"] * FRAMES_PER_SAMPLE + 1
    assert np.asarray(p["poses"]).shape == (frames, 3, 16)
    assert np.asarray(p["sigma"]).shape == (frames, 3, 2)
    assert list(p["motions"]) == ["fixed"] and p["minimum_time"] is None  # no retiming given
    # Column-major pose of link 3 at every 4th frame equals the forward kinematics of the stored sample.
    stored_q = stored["data"]["paths"][data["best"]]["trajectory"]["q"]
    for m in (0, 37, len(stored_q) - 1):
        assert np.allclose(np.asarray(p["poses"][FRAMES_PER_SAMPLE * m][2]).reshape(4, 4).T, _fk(stored_q[m]), atol=1e-5)
    # The frames between samples are the exact B-spline (export.resample) at t = s T / k.
    T = data["meta"]["T"]
    exact = resample(stored["data"]["paths"][data["best"]]["coefficients"], T, (frames - 1) / T)
    assert np.allclose(p["q"], exact["q"], atol=2e-6)
    assert np.allclose(np.asarray(p["poses"][123][2]).reshape(4, 4).T, _fk(exact["q"][123]), atol=1e-5)
    assert np.allclose(p["motions"]["fixed"]["t"], np.asarray(p["frame_s"]) * T / data["meta"]["k"], atol=1e-7)


def test_retimed_motion_data(stored):
    data = viewer_data(growpath.scene.Scene(stored["data"]), stored["retimed"])
    assert data["meta"]["retimed"]
    for p, r in zip(data["paths"], stored["retimed"]):
        optimal = p["motions"]["optimal"]
        assert p["minimum_time"] == optimal["duration"] == r.total_time
        t = np.asarray(optimal["t"])
        assert t[0] == 0 and t[-1] == pytest.approx(r.total_time) and np.all(np.diff(t) > 0)
        assert np.asarray(optimal["sd"]).max() <= r.sd.max() * (1 + 1e-6)
        assert max(optimal["torque_ratio"]) == pytest.approx(1.0, abs=2e-3)  # a torque limit is active
    # The time of a path position inverts the retimed s(t) at its own samples.
    r = stored["retimed"][0]
    arrays = {"s": r.s, "sd": r.sd, "sdd": r.sdd, "t_grid": r.t_grid}
    t, speed = retimed_time_at(arrays, r.sample_s)
    np.testing.assert_allclose(t, r.t, atol=1e-9)
    t, speed = retimed_time_at(arrays, r.s)
    np.testing.assert_allclose(t, r.t_grid, atol=1e-12)
    np.testing.assert_allclose(speed, r.sd, rtol=1e-9, atol=1e-4)  # sqrt of a rounded 0 at the end
    # A retiming of another search is refused.
    other = [dict(x.to_dict(), J_d=x.J_d + 0.1) for x in stored["retimed"]]
    with pytest.raises(ValueError, match="another search"):
        viewer_data(growpath.scene.Scene(stored["data"]), other)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    if not (Path(CHROMIUM).exists() and Path(CHROMEDRIVER).exists()):
        message = "chromium / chromedriver not installed (run `make test-deps`)"
        if os.environ.get("CI"):
            pytest.fail(message)  # CI must run the browser test, not skip it
        pytest.skip(message)
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    profile = tmp_path_factory.mktemp("chromium-profile")
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--no-first-run", "--disable-dev-shm-usage",
                 "--enable-unsafe-swiftshader", "--use-angle=swiftshader", f"--user-data-dir={profile}",
                 "--window-size=1280,800"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_page_load_timeout(120)
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


def _open(driver, page: Path):
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get(page.resolve().as_uri())
    WebDriverWait(driver, 120).until(lambda d: d.execute_script("return document.body.dataset.ready === 'true' || document.getElementById('error').textContent.length > 0"))
    assert driver.execute_script("return document.getElementById('error').textContent") == ""


def test_viewer_runs_in_chromium(stored, browser, tmp_path):
    from selenium.webdriver.common.by import By

    _open(browser, stored["viewer"])
    v = "return window.growpathViewer."
    assert browser.execute_script(v + "bodyCount()") == 5
    assert browser.execute_script(v + "robotBodyCount()") == 3 and browser.execute_script(v + "obstacleCount()") == 2
    assert browser.execute_script("return document.body.dataset.bodies") == "5"
    assert browser.execute_script(v + "revision") == three_files()["version"].split(".")[1]

    # Moving the slider (in seconds of the motion) changes the arm's pose.
    before = browser.execute_script(v + "bodyMatrix(2)")
    slider = browser.find_element(By.ID, "slider")
    browser.execute_script("const s = arguments[0]; s.value = 0.6; s.dispatchEvent(new Event('input'));", slider)
    after = browser.execute_script(v + "bodyMatrix(2)")
    assert browser.execute_script(v + "state()")["sample"] == 60
    assert not np.allclose(before, after)
    data = stored["data"]
    assert np.allclose(np.asarray(after).reshape(4, 4).T, _fk(data["paths"][data["best"]]["trajectory"]["q"][60]), atol=1e-5)
    assert not browser.find_element(By.ID, "timing").is_displayed()  # no retiming in this page

    # Switching the path, the grown bodies and play/pause work without errors.
    browser.find_element(By.ID, "path-3").click()
    assert browser.execute_script(v + "state()")["path"] == 3
    browser.find_element(By.ID, "show-grown").click()
    browser.find_element(By.ID, "play").click()
    assert browser.execute_script(v + "state()")["playing"] is True
    browser.find_element(By.ID, "play").click()
    assert browser.execute_script(v + "state()")["playing"] is False
    # The panel's clearance, at a sample (where the paused animation stopped depends on timing,
    # and between samples the penalised path may cut into an obstacle by millimetres): the least
    # (sigma* - 1)(d_i + d_j) over the pairs, as the stored results give it.
    browser.execute_script(v + "setSample(60)")
    clearance = float(browser.find_element(By.ID, "clearance").text)
    expected = Scene(data).clearance(3)[60].min()
    assert abs(clearance - expected) <= 6e-5 and -1e-3 < clearance < 2.0, (clearance, expected)

    browser.execute_script("window.growpathViewer.setPath(window.growpathViewer.data.best); window.growpathViewer.setSample(50); window.growpathViewer.render();")
    png = browser.get_screenshot_as_png()
    (tmp_path / "viewer.png").write_bytes(png)
    image = mpimg.imread(io.BytesIO(png), format="png")[..., :3]
    canvas = image[:, : image.shape[1] - 330]  # the 3-D view, left of the side panel
    assert canvas.std() > 0.05
    colourful = np.mean(canvas.max(axis=2) - canvas.min(axis=2) > 0.2)
    assert colourful > 0.01, "the scene shows no coloured bodies"

    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert errors == []


def _screenshot_not_blank(browser, target):
    png = browser.get_screenshot_as_png()
    target.write_bytes(png)
    image = mpimg.imread(io.BytesIO(png), format="png")[..., :3]
    canvas = image[:, : image.shape[1] - 330]
    assert canvas.std() > 0.05
    assert np.mean(canvas.max(axis=2) - canvas.min(axis=2) > 0.2) > 0.01, "the scene shows no coloured bodies"


def test_viewer_plays_the_time_optimal_motion(stored, browser, tmp_path):
    from selenium.webdriver.common.by import By

    _open(browser, stored["viewer_retimed"])
    v = "return window.growpathViewer."
    best = stored["data"]["best"]
    r = stored["retimed"][best]
    assert browser.find_element(By.ID, "timing").is_displayed()
    assert f"{r.total_time:.4f}" in browser.find_element(By.ID, "minimum-time").text  # the side panel's minimum time
    assert browser.execute_script(v + "seedMarkersOnTop()") is True

    browser.execute_script("window.growpathViewer.setFraction(0.3)")
    fixed = browser.execute_script(v + "state()")
    fixed_pose = browser.execute_script(v + "bodyMatrix(2)")
    assert fixed["motion"] == "fixed" and fixed["duration"] == pytest.approx(1.0)
    assert browser.find_element(By.ID, "time").text == "t = 0.300 / 1.000 s"

    browser.find_element(By.ID, "timing-optimal").click()
    optimal = browser.execute_script(v + "state()")
    optimal_pose = browser.execute_script(v + "bodyMatrix(2)")
    assert optimal["motion"] == "optimal" and optimal["duration"] == pytest.approx(r.total_time)
    assert optimal["time"] == pytest.approx(0.3 * r.total_time)  # the slider keeps its fraction
    assert browser.find_element(By.ID, "time").text == f"t = {0.3 * r.total_time:.3f} / {r.total_time:.3f} s"
    assert float(browser.find_element(By.ID, "slider").get_attribute("max")) == pytest.approx(r.total_time)
    assert "time-optimal" in browser.find_element(By.ID, "motion-name").text
    assert "impulsive" in browser.find_element(By.ID, "fd-now").text  # TOPP-RA's F_d has no finite value
    assert not np.allclose(fixed_pose, optimal_pose, atol=1e-3)  # another place on the path at 30 %

    # The played pose at a time of the retimed trajectory is the forward kinematics of its q there.
    for j in (150, 400, 777):
        browser.execute_script(f"window.growpathViewer.setTime({float(r.t[j])!r})")
        shown = np.asarray(browser.execute_script(v + "bodyMatrix(2)")).reshape(4, 4).T
        expected = _fk(r.q[j])
        assert np.abs(shown[:3, 3] - expected[:3, 3]).max() < 1e-3
        assert np.abs(shown[:3, :3] - expected[:3, :3]).max() < 5e-3
    # Torques of the time-optimal motion reach their limit somewhere, as the panel shows.
    ratios = []
    for x in np.linspace(0, 1, 41):
        browser.execute_script(f"window.growpathViewer.setFraction({float(x)!r})")
        ratios.append(float(browser.find_element(By.ID, "torque-ratio").text))
    assert 0.98 < max(ratios) <= 1.001

    # Back to the fixed time: the same fraction, the same pose as before.
    browser.execute_script("window.growpathViewer.setFraction(0.3)")
    browser.find_element(By.ID, "timing-fixed").click()
    assert browser.execute_script(v + "state()")["duration"] == pytest.approx(1.0)
    assert np.allclose(browser.execute_script(v + "bodyMatrix(2)"), fixed_pose, atol=1e-6)

    # Playing the time-optimal motion runs without errors; a screenshot shows the scene.
    browser.find_element(By.ID, "timing-optimal").click()
    browser.find_element(By.ID, "play").click()
    # The animation frames come when the (possibly busy) machine gives them: wait until the time
    # has advanced, up to 20 s, instead of a fixed delay.
    from selenium.webdriver.support.ui import WebDriverWait
    WebDriverWait(browser, 20, poll_frequency=0.1).until(lambda b: b.execute_script(v + "state()")["time"] > 0)
    browser.find_element(By.ID, "play").click()
    assert browser.execute_script(v + "state()")["time"] > 0
    browser.execute_script("window.growpathViewer.setFraction(0.45); window.growpathViewer.render();")
    _screenshot_not_blank(browser, tmp_path / "viewer_retimed.png")
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []


def test_viewer_interpolates_between_frames(stored, browser):
    _open(browser, stored["viewer_retimed"])
    v = "return window.growpathViewer."
    for motion in ("fixed", "optimal"):
        browser.execute_script(f"window.growpathViewer.setMotion('{motion}')")
        times = browser.execute_script(f"return window.growpathViewer.data.paths[window.growpathViewer.data.best].motions.{motion}.t")
        for f in (17, 201, 333):
            ends = []
            for t in (times[f], times[f + 1]):
                browser.execute_script(f"window.growpathViewer.setTime({t!r})")
                ends.append((np.asarray(browser.execute_script(v + "bodyPosition(2)")), np.asarray(browser.execute_script(v + "bodyMatrix(1)"))))
            middle = 0.5 * (times[f] + times[f + 1])
            browser.execute_script(f"window.growpathViewer.setTime({middle!r})")
            state = browser.execute_script(v + "state()")
            assert state["frame"] == f and state["alpha"] == pytest.approx(0.5, abs=1e-6)
            position = np.asarray(browser.execute_script(v + "bodyPosition(2)"))
            rotation = np.asarray(browser.execute_script(v + "bodyMatrix(1)"))
            (a, ra), (b, rb) = ends
            assert not np.allclose(a, b)
            # Linear interpolation: halfway along the segment, strictly between the frames.
            assert np.allclose(position, 0.5 * (a + b), atol=1e-6)
            assert np.all(position >= np.minimum(a, b) - 1e-9) and np.all(position <= np.maximum(a, b) + 1e-9)
            assert np.linalg.norm(position - a) > 0 and np.linalg.norm(position - b) > 0
            # Slerp: the orientation between the two frames' (a rotation, not a blend of matrices).
            Rm, Ra, Rb = (x.reshape(4, 4).T[:3, :3] for x in (rotation, ra, rb))
            def angle(A, B):  # small rotation angle from the skew part (arccos of the trace is too coarse)
                D = A.T @ B
                return np.linalg.norm(D - D.T) / (2 * np.sqrt(2))
            assert np.allclose(Rm.T @ Rm, np.eye(3), atol=1e-5)
            full = angle(Ra, Rb)
            assert full > 3e-4
            assert angle(Ra, Rm) == pytest.approx(full / 2, rel=0.02) and angle(Rm, Rb) == pytest.approx(full / 2, rel=0.02)
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []


def test_viewer_html_needs_the_three_build(monkeypatch, stored, tmp_path):
    import growpath.viewer as viewer

    monkeypatch.setattr(viewer, "_three_roots", lambda: [tmp_path / "nowhere"])
    with pytest.raises(FileNotFoundError, match="make install"):
        viewer_html(stored["data"])


def test_viewer_shows_F_d_of_a_jerk_limited_motion(stored, browser, tmp_path):
    from selenium.webdriver.common.by import By

    best = stored["data"]["best"]
    problem = growpath.scene.Scene(stored["data"]).problem
    path = stored["data"]["paths"][best]
    jerk_limited = retime(path, problem, jerk_limit="problem")
    page = write_viewer(stored["data"], tmp_path, retimed={path["label"]: jerk_limited})
    _open(browser, page)
    browser.find_element(By.ID, "timing-optimal").click()
    values = []
    for x in np.linspace(0.05, 0.95, 10):
        browser.execute_script(f"window.growpathViewer.setFraction({float(x)!r})")
        values.append(float(browser.find_element(By.ID, "fd-now").text))
    assert 0 < max(values) <= 9.0 + 1e-3  # nine terms, each at most 1 at the limits
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []


# ---------------------------------------------------------------------------------------------
# Curved obstacles and the constrained mode's report (examples/park1997_curved.toml)


@pytest.fixture(scope="module")
def curved(tmp_path_factory):
    out = tmp_path_factory.mktemp("curved")
    problem = growpath.load_problem(Path(__file__).resolve().parents[1] / "examples" / "park1997_curved.toml")
    written = growpath.write_results(growpath.global_search(problem), out)
    data = growpath.load_results(written["json"])
    return {"data": data, "viewer": write_viewer(data, out)}


def test_viewer_data_of_curved_obstacles_and_checks(curved):
    scene = growpath.scene.Scene(curved["data"])
    data = viewer_data(scene)
    assert [(o["type"], o["smooth"]) for o in data["obstacles"]] == [("cylinder", True), ("sphere", True)]
    assert [len(o["triangles"]) for o in data["obstacles"]] == [len(o.triangles()) for o in scene.obstacles]
    assert all(len(o["triangles"]) > 50 for o in data["obstacles"])
    best = curved["data"]["paths"][curved["data"]["best"]]
    checks = dict(data["paths"][data["best"]]["checks"])
    assert checks["hard constraints met"] == "yes" and checks["clearance certified over [0, T]"] == "yes"
    assert checks["certified clearance (mm)"] == f"{1000 * best['certificate']['min_clearance']:.3f}"
    assert checks["clearance at the samples (mm)"] == f"{1000 * best['constraints']['min_clearance']:.3f}"


def _panel_rows(browser) -> dict:
    return dict(browser.execute_script(
        "return [...document.querySelectorAll('#path-info tr')].map((r) => [r.cells[0].textContent, r.cells[1].textContent]);"))


def test_viewer_draws_curved_obstacles_and_shows_the_checks(curved, browser, tmp_path):
    _open(browser, curved["viewer"])
    v = "return window.growpathViewer."
    assert browser.execute_script(v + "obstacleCount()") == 2
    scene = growpath.scene.Scene(curved["data"])
    for j, o in enumerate(scene.obstacles):
        mesh = browser.execute_script(v + f"obstacleMesh({j})")
        assert mesh == {"name": "obstacle:" + o.name, "triangles": len(o.triangles()), "flatShading": False}
    data = curved["data"]
    for i, p in enumerate(data["paths"]):
        browser.execute_script(f"window.growpathViewer.setPath({i});")
        rows = _panel_rows(browser)
        assert rows["hard constraints met"] == "yes" and rows["clearance certified over [0, T]"] == "yes"
        assert rows["certified clearance (mm)"] == f"{1000 * p['certificate']['min_clearance']:.3f}"
        assert rows["max. scaled violation (joint limits / velocity limits / torque limits / clearance)"] == "0 / 0 / 0 / 0"
    browser.execute_script("window.growpathViewer.setPath(window.growpathViewer.data.best); window.growpathViewer.render();")
    _screenshot_not_blank(browser, tmp_path / "curved.png")
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []


def test_viewer_shows_the_certificate_of_the_penalty_mode(stored, browser):
    """The paper's example has no hard constraints; its certificate (an overlap between samples,
    the penalty mode lets the arm graze the cubes) is shown, the constraint rows are not."""
    _open(browser, stored["viewer"])
    rows = _panel_rows(browser)
    best = stored["data"]["paths"][stored["data"]["best"]]
    assert "hard constraints met" not in rows
    assert rows["clearance certified over [0, T]"] == ("yes" if best["certificate"]["certified"] else "NO")


@pytest.fixture(scope="module")
def automatic(tmp_path_factory):
    """An automatic search (the paper's example without its seeds, 12 candidates: a few seconds),
    its results file with one failure added (none of its candidates fails), its viewer and report."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_automatic_search import seedless

    out = tmp_path_factory.mktemp("automatic")
    result = growpath.automatic_search(growpath.problem.problem_from_dict(seedless()), max_candidates=12)
    data = growpath.load_results(growpath.write_results(result, out)["json"])
    data["automatic"]["failures"].append(["seeds: obstacle 2 (+1, <x>, +0)", "restart", 0.5, "line search failed"])
    from growpath.report import write_all

    written = write_all(data, out, figures=False)
    return {"result": result, "data": data, "viewer": written["viewer"], "report": written["report"]}


def _optima_rows(browser, shown_only=False) -> list[list[str]]:
    selector = "#optima tr.row" + (":not([hidden])" if shown_only else "")
    return browser.execute_script(
        f"return [...document.querySelectorAll('{selector}')].map((r) => [...r.cells].map((c) => c.textContent));")


def _shown_path_labels(browser) -> list[str]:
    return browser.execute_script("return [...document.querySelectorAll('#paths label:not([hidden])')].map((l) => l.id);")


def test_viewer_lists_the_optima_of_an_automatic_search(automatic, browser):
    from selenium.webdriver.common.by import By

    result, data = automatic["result"], automatic["data"]
    assert len(result.paths) >= 4 and len({p.path_class for p in result.paths}) >= 3  # several optima and classes to list
    groups = growpath.results.class_groups(result)
    assert any(len(g) > 1 for g in groups)  # optima folded into their class's best
    bests = {g[0]: len(g) for g in groups}
    _open(browser, automatic["viewer"])
    assert browser.find_element(By.ID, "automatic-section").is_displayed()
    rows = _optima_rows(browser)
    assert len(rows) == len(data["paths"])

    def expected(i):
        p = data["paths"][i]
        label = p["label"] + (" ★" if i == data["best"] else "") + (f" (best of {bests[i]})" if bests.get(i, 1) > 1 else "")
        return [label, str(p["class"] + 1), f"{p['J_d']:.6f}", p["found_by"], p["found_in"] or "-"]

    assert rows == [expected(i) for i in range(len(rows))]
    # Classes first: by default the list and the path choice show each class's best optimum only.
    assert _optima_rows(browser, shown_only=True) == [expected(i) for i in sorted(bests)]
    assert _shown_path_labels(browser) == [f"path-label-{i}" for i in sorted(bests)]
    assert browser.find_element(By.ID, "every-optimum-toggle").is_displayed()
    assert browser.find_element(By.ID, "optimum-count").text == f"{len(rows)} optima, {len(rows) - len(bests)} folded"
    summary = dict(browser.execute_script(
        "return [...document.querySelectorAll('#automatic-summary tr')].map((r) => [r.cells[0].textContent, r.cells[1].textContent]);"))
    a = data["automatic"]
    assert summary["candidates tried (screened)"] == f"12 at l = {a['screen_samples']}"
    assert summary["full solves"] == str(a["full_solves"])
    assert summary["distinct optima / classes"] == f"{len(data['paths'])} / {len({p['class'] for p in data['paths']})}"
    assert summary["stopped by"].startswith("max_candidates (") and "time_budget 120 s" in summary["budgets"]
    failures = browser.execute_script("return [...document.querySelectorAll('#automatic-failures tr.failure')].map((r) => [...r.cells].map((c) => c.textContent));")
    assert failures == [["seeds: obstacle 2 (+1, <x>, +0)", "restart", "0.5000", "line search failed"]]  # escaped, shown as text
    # "every optimum" shows them all; a click on a folded optimum's row shows that path; the
    # panel says its class and how it was found.
    browser.find_element(By.ID, "every-optimum").click()
    assert _optima_rows(browser, shown_only=True) == rows and len(_shown_path_labels(browser)) == len(rows)
    last = max(set(range(len(rows))) - set(bests))
    browser.find_element(By.ID, f"optimum-{last}").click()
    assert browser.execute_script("return window.growpathViewer.state()")["path"] == last
    panel = _panel_rows(browser)
    assert panel["class"] == str(data["paths"][last]["class"] + 1) and panel["found by"] == data["paths"][last]["found_by"]
    assert "seed combination" not in panel
    # Folded again: the view goes to the best optimum of the shown path's class.
    browser.find_element(By.ID, "every-optimum").click()
    best_of_class = next(g[0] for g in groups if last in g)
    assert browser.execute_script("return window.growpathViewer.state()")["path"] == best_of_class
    assert _optima_rows(browser, shown_only=True) == [expected(i) for i in sorted(bests)]
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []


def test_viewer_of_seed_combinations_has_no_automatic_section(stored, browser):
    from selenium.webdriver.common.by import By

    _open(browser, stored["viewer"])
    assert not browser.find_element(By.ID, "automatic-section").is_displayed()
    assert _optima_rows(browser) == [] and "seed combination" in _panel_rows(browser)
    # Every combination is a path of its own: all shown, no "every optimum" to tick.
    assert len(_shown_path_labels(browser)) == 4 and not browser.find_element(By.ID, "every-optimum-toggle").is_displayed()


def test_report_lists_the_optima_of_an_automatic_search(automatic):
    import html as html_module

    text = automatic["report"].read_text()
    data = automatic["data"]
    table = re.search(r'<table class="results" id="optima">(.*?)</table>', text, re.S).group(1)
    rows = [[html_module.unescape(c) for c in re.findall(r"<td[^>]*>(.*?)</td>", r)] for r in re.findall(r"<tr[^>]*>(.*?)</tr>", table)[1:]]
    assert rows == [[p["label"], str(p["class"] + 1), f"{p['J_d']:.6f}", "yes" if p["converged"] else "NO", p["found_by"], p["found_in"] or "-"]
                    for p in data["paths"]]
    summary = re.search(r'<table id="automatic-summary">(.*?)</table>', text, re.S).group(1)
    assert f"<td class=\"l\">candidates tried (screened)</td><td class=\"l\">12 at l = {data['automatic']['screen_samples']}</td>" in summary
    assert "stopped by</td><td class=\"l\">max_candidates (" in summary
    failures = re.search(r'<table id="automatic-failures">(.*?)</table>', text, re.S).group(1)
    assert "seeds: obstacle 2 (+1, &lt;x&gt;, +0)" in failures and "line search failed" in failures
    assert f"Automatic global search ({len(data['paths'])} distinct optima)" in text
    assert "Seed points of each optimum (automatic search)" in text and "Seed-point combinations searched" not in text
