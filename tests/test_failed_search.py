"""A search in which no path converges (issue 21, items 3-4): it keeps its least-violating
candidate, names every violation by URDF link and obstacle with its instant and depth (checked
against Coal's signed distance), `growpath solve` exits 1 and still writes results.json, the
viewer and the report, which mark that candidate as failed."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import coal
import numpy as np
import pytest
from scipy.interpolate import BSpline

import growpath
import growpath.results  # (growpath imports its modules on first use: this test reads one directly)
from growpath import _core
from growpath.planner import robot_model
from growpath.problem import load_problem

from coal_clearance import _transform, coal_shape
from failing_problems import NO_BUDGET, POST, paper_without_budget
from panda_problem import panda_problem

PAPER = Path(growpath.__file__).parent / "problems" / "park1997.toml"
CLI = [sys.executable, "-m", "growpath.cli"]


def write(tmp_path: Path, name: str, text: str) -> Path:
    file = tmp_path / name
    file.write_text(text)
    return file


@pytest.fixture(scope="module")
def panda_run(tmp_path_factory):
    """`growpath solve` of the Panda beside a post it cannot avoid (automatic search)."""
    folder = tmp_path_factory.mktemp("panda-failed")
    file = write(folder, "panda_post.toml", panda_problem() + POST + NO_BUDGET)
    run = subprocess.run(CLI + ["solve", str(file), "--out", str(folder / "out"), "--no-figures"], capture_output=True, text=True,
                         timeout=600)
    return {"file": file, "run": run, "out": folder / "out", "data": json.loads((folder / "out" / "results.json").read_text())}


def coal_signed_distance(problem, path: dict, link_name: str, obstacle_name: str, t: float) -> float:
    """Coal's signed distance (m, negative: minus the penetration depth) between the collision
    bodies of URDF link ``link_name`` and the obstacle at instant ``t`` of a stored path, the
    path evaluated by scipy's B-spline from its coefficients."""
    arm = problem.urdf.load()
    robot = robot_model(problem)
    c = np.asarray(path["coefficients"], dtype=float)
    k = c.shape[1] - 5
    q = BSpline(np.arange(-5.0, k + 6.0), c.T, 5)(t * k / problem.time)
    frames = [np.asarray(f) for f in _core.forward_kinematics(robot, [float(x) for x in q])]
    obstacle = next(o for o in problem.obstacles if o.name == obstacle_name)
    shape_b, place_b, _, _ = coal_shape(obstacle.body_spec())
    pose_b = np.asarray(obstacle.pose) @ place_b
    request = coal.DistanceRequest()
    best = np.inf
    for link, (bodies, infos) in enumerate(zip(robot.link_bodies(), arm.link_bodies_info)):
        for spec, info in zip(bodies, infos):
            if info.link == link_name:
                shape_a, place_a, _, _ = coal_shape(spec)
                result = coal.DistanceResult()
                coal.distance(shape_a, _transform(frames[link] @ place_a), shape_b, _transform(pose_b), request, result)
                best = min(best, float(result.min_distance))
    return best


def test_solve_exits_1_and_keeps_the_best_candidate(panda_run):
    run, data = panda_run["run"], panda_run["data"]
    assert run.returncode == 1, run.stderr
    assert "Traceback" not in run.stderr
    assert data["best"] is None and data["least_violating"] == 0
    assert "no path found: best candidate 'failed candidate'" in run.stdout
    candidate = data["paths"][0]
    assert not candidate["converged"] and candidate["found_by"] == "centre seeds, initial path"
    assert data["automatic"]["distinct_optima"] == 0 and data["automatic"]["classes"] == 0  # the candidate is no optimum
    assert len(candidate["coefficients"]) == 7 and len(candidate["trajectory"]["q"]) == 49  # a whole path to look at
    for name in ("viewer.html", "report.html"):
        assert (panda_run["out"] / name).is_file()
    assert not (panda_run["out"] / "best_trajectory.csv").exists()  # no path found


def test_violations_are_named_by_urdf_link_and_obstacle_with_coal_depths(panda_run):
    data = panda_run["data"]
    problem = load_problem(panda_run["file"])
    urdf_links = {b.link for link in problem.urdf.load().link_bodies_info for b in link}
    violations = data["paths"][0]["violations"]
    assert len(violations) >= 2
    for v in violations:
        assert v["kind"] == "obstacle" and v["other"] == "post" and v["link"] in urdf_links, v
        assert 0.0 <= v["instant"] <= problem.time and v["depth_mm"] > 0.0
        # Polytope pairs: the depth is exact (depth_max_mm equal), and is Coal's penetration depth.
        assert v["depth_max_mm"] == pytest.approx(v["depth_mm"], abs=1e-9)
        reference = -1e3 * coal_signed_distance(problem, data["paths"][0], v["link"], v["other"], v["instant"])
        assert v["depth_mm"] == pytest.approx(reference, abs=0.05), (v, reference)
    assert {v["link"] for v in violations} >= {"panda_link5", "panda_link6"}


def test_viewer_and_report_mark_the_candidate_as_failed(panda_run):
    count = len(panda_run["data"]["paths"][0]["violations"])
    label = f"no path found: best candidate &#x27;failed candidate&#x27;, {count} violations"
    report = (panda_run["out"] / "report.html").read_text()
    assert f'<p class="failed" id="failed">{label}</p>' in report and "panda_link5 / obstacle &#x27;post&#x27;" in report
    viewer = (panda_run["out"] / "viewer.html").read_text()
    page = json.loads(re.search(r'<script type="application/json" id="growpath-data">(.*?)</script>', viewer, re.S).group(1))
    assert page["failed"] == f"no path found: best candidate 'failed candidate', {count} violations"
    assert page["least_violating"] == 0 and page["best"] is None
    assert len(page["paths"][0]["violations"]) == count and page["paths"][0]["violations"][0].startswith("panda_link")
    # The page shows the label in the failed colour and selects the candidate.
    assert '<div id="failed" role="alert" hidden></div>' in viewer and "#failed { background: #c62828;" in viewer
    assert "$('failed').textContent = data.failed; $('failed').hidden = false;" in viewer
    assert "path: data.best ?? data.least_violating ?? 0" in viewer


def test_a_failed_search_of_seed_combinations_keeps_its_least_violating_path(tmp_path):
    from growpath.violations import violation_measure

    file = write(tmp_path, "paper.toml", paper_without_budget(automatic=False))
    result = growpath.global_search(load_problem(file))
    assert result.best is None and len(result.paths) == 4
    measures = [violation_measure(p) for p in result.paths]
    assert result.least_violating == int(np.argmin([m[0] for m in measures]))
    for p in result.paths:
        assert p.violations and all(v["link"] in ("link1", "link2", "link3") for v in p.violations)
        assert {v["other"] for v in p.violations} <= {"obstacle 1", "obstacle 2"}
    out = tmp_path / "out"
    run = subprocess.run(CLI + ["solve", str(file), "--out", str(out), "--no-figures"], capture_output=True, text=True, timeout=600)
    assert run.returncode == 1 and "Traceback" not in run.stderr, run.stderr
    data = json.loads((out / "results.json").read_text())
    assert data["least_violating"] == result.least_violating and data["best"] is None


def test_a_search_that_converges_has_no_failed_candidate():
    result = growpath.global_search(load_problem(PAPER))
    assert result.best is not None and result.least_violating is None
    data = growpath.results.search_to_dict(result)
    assert data["least_violating"] is None


def test_help_names_the_exit_statuses():
    run = subprocess.run(CLI + ["solve", "--help"], capture_output=True, text=True, timeout=60)
    text = " ".join(run.stdout.split())
    assert "exit status: 0 a path found" in text and "1 no path found" in text and "2 bad input" in text


def test_limits_a_failed_candidate_exceeds_are_named_by_joint(tmp_path):
    """Velocity limits of 2 rad/s that no path of T = 1 s between the paper's postures can hold
    (joint 1 moves 2.8 rad): the constrained search fails; its candidate's limit violations match
    scipy's B-spline derivative of the stored coefficients at their instants."""
    text = paper_without_budget(automatic=True).split("[optimizer]")[0].replace("velocity = [12.0, 12.0, 12.0]", "velocity = [2.0, 2.0, 2.0]")
    problem = load_problem(write(tmp_path, "slow.toml", text + "[constraints]\nclearance = 0.01\n"))
    result = growpath.global_search(problem)
    assert result.best is None and result.least_violating is not None
    path = result.paths[result.least_violating]
    limits = [v for v in path.violations if v["kind"] == "velocity limit"]
    assert {v["joint"] for v in limits} >= {"joint 1"}
    k = path.coefficients.shape[1] - 5
    speed = BSpline(np.arange(-5.0, k + 6.0), path.coefficients.T, 5).derivative()
    for v in limits:
        j = int(v["joint"].split()[1]) - 1
        qd = speed(v["instant"] * k / problem.time)[j] * k / problem.time
        assert v["value"] == pytest.approx(qd, rel=1e-9) and abs(qd) > 2.0 and v["limit"] == pytest.approx(2.0 if qd > 0 else -2.0)
        assert v["excess"] == pytest.approx(abs(qd) - 2.0, rel=1e-9)
    # The candidate is the failed full solve of least scaled violation (as their messages give it, to 4 digits).
    worst = max(path.constraints["max_violation"].values())
    # (The SQP's message has "largest violation 1.740e0, 42 QP iterations", the augmented Lagrangian's "... 4.0e-2 (clearance)".)
    others = [float(re.search(r"largest violation ([-+0-9.e]+)", f[3]).group(1)) for f in result.automatic["failures"] if f[1] == "refinement"]
    assert len(others) >= 2 and all(worst <= other * (1 + 1e-3) for other in others), (worst, others)
