"""viewer.html in headless Chromium (Debian's chromium + chromium-driver, `make test-deps`): it
loads from disk with no network, shows every collision body, plays the stored poses, and draws."""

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
from growpath.viewer import three_files, viewer_html, write_viewer

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    result = growpath.global_search(growpath.paper_example(), method="fast")
    written = growpath.write_results(result, out)
    data = growpath.load_results(written["json"])
    return {"dir": out, "data": data, "viewer": write_viewer(data, out)}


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
    samples = len(p["t"])
    assert np.asarray(p["poses"]).shape == (samples, 3, 16)
    assert np.asarray(p["sigma"]).shape == (samples, 3, 2)
    # Column-major pose of link 3 at the first sample equals the forward kinematics.
    T = growpath._core.forward_kinematics(growpath._core.Robot.park3r(), p["q"][0])[2]
    assert np.allclose(np.asarray(p["poses"][0][2]).reshape(4, 4).T, T, atol=1e-5)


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

    # Moving the slider changes the arm's pose.
    before = browser.execute_script(v + "bodyMatrix(2)")
    slider = browser.find_element(By.ID, "slider")
    browser.execute_script("const s = arguments[0]; s.value = 60; s.dispatchEvent(new Event('input'));", slider)
    after = browser.execute_script(v + "bodyMatrix(2)")
    assert browser.execute_script(v + "state()")["sample"] == 60
    assert not np.allclose(before, after)
    data = stored["data"]
    T = growpath._core.forward_kinematics(growpath._core.Robot.park3r(), data["paths"][data["best"]]["trajectory"]["q"][60])[2]
    assert np.allclose(np.asarray(after).reshape(4, 4).T, T, atol=1e-5)

    # Switching the path, the grown bodies and play/pause work without errors.
    browser.find_element(By.ID, "path-3").click()
    assert browser.execute_script(v + "state()")["path"] == 3
    browser.find_element(By.ID, "show-grown").click()
    browser.find_element(By.ID, "play").click()
    assert browser.execute_script(v + "state()")["playing"] is True
    browser.find_element(By.ID, "play").click()
    assert browser.execute_script(v + "state()")["playing"] is False
    clearance = float(browser.find_element(By.ID, "clearance").text)
    assert -1e-3 < clearance < 2.0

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


def test_viewer_html_needs_the_three_build(monkeypatch, stored, tmp_path):
    import growpath.viewer as viewer

    monkeypatch.setattr(viewer, "_three_roots", lambda: [tmp_path / "nowhere"])
    with pytest.raises(FileNotFoundError, match="make install"):
        viewer_html(stored["data"])
