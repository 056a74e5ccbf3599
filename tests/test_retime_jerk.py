"""Jerk-limited retiming (growpath.retime with jerk_limit, Rust module jerk_retiming) on the paper's paths."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

import growpath
from growpath import _core
from growpath.cli import main
from growpath.planner import solve_seed
from growpath.problem import problem_from_dict
from growpath.retime import RetimedTrajectory, RetimingError, load_retimed, retime, retime_table

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "park1997.toml"
SAMPLES = 20001


@pytest.fixture(scope="module")
def search():
    return growpath.global_search(growpath.paper_example(), method="fast")


@pytest.fixture(scope="module")
def results_file(search, tmp_path_factory):
    return growpath.write_results(search, tmp_path_factory.mktemp("results"))["json"]


@pytest.fixture(scope="module")
def jerk_limited(search):
    """The global path retimed under tau^c, omega^c and the paper's zeta^c as jerk limits."""
    return retime(search.best, search.problem, jerk_limit="problem", samples=SAMPLES)


def test_every_limit_holds_on_a_dense_resampling(search, jerk_limited):
    problem, r = search.problem, jerk_limited
    assert r.feasible and r.limits["jerk"] == list(problem.limits.jerk)
    robot = _core.Robot.park3r()
    tau = np.array([_core.rnea(robot, list(q), list(qd), list(qdd)) for q, qd, qdd in zip(r.q, r.qd, r.qdd)])
    np.testing.assert_allclose(tau, r.tau, rtol=1e-12, atol=1e-9)
    # The jerk from q(t) alone: third differences of the exact q(s(t)) at uniform instants.
    dt = r.t[1] - r.t[0]
    assert np.allclose(np.diff(r.t), dt, rtol=1e-9)
    differenced = (r.q[3:] - 3 * r.q[2:-1] + 3 * r.q[1:-2] - r.q[:-3]) / dt**3
    ratios = {
        "torque": np.max(np.abs(tau) / problem.limits.torque),
        "velocity": np.max(np.abs(r.qd) / problem.limits.velocity),
        "jerk": np.max(np.abs(r.qddd) / problem.limits.jerk),
        "jerk (finite differences)": np.max(np.abs(differenced) / problem.limits.jerk),
    }
    print(f"global path, {SAMPLES} samples: " + ", ".join(f"{k} {v:.6f}" for k, v in ratios.items()) + " of the limits")
    assert max(ratios.values()) <= 1.001
    assert ratios["torque"] > 0.99 and ratios["jerk"] > 0.99  # both limits are active: the motion is not slack
    # The analytic jerk qddd agrees with the differences (to O(dt) at the knots, where it has kinks).
    mid = retime(search.best, problem, jerk_limit="problem", sample_times=r.t[1:-2] + 0.5 * dt)
    assert np.max(np.abs(differenced - mid.qddd) / problem.limits.jerk) < 5e-3
    # From rest to rest along the path.
    np.testing.assert_allclose(r.q[[0, -1]], [problem.start.position, problem.goal.position], atol=1e-9)
    assert np.max(np.abs(r.qd[[0, -1]])) < 1e-9 and np.max(np.abs(r.qdd[[0, -1]])) < 1e-9
    assert r.t[-1] == pytest.approx(r.total_time, rel=1e-12)


def test_jerk_limits_cost_time_against_toppra(search, jerk_limited):
    problem = search.problem
    without = retime(search.best, problem)
    assert jerk_limited.time_without_jerk == without.total_time  # TOPP-RA itself, unchanged
    np.testing.assert_array_equal(jerk_limited.sd_without_jerk, without.sd)
    gap = jerk_limited.total_time / without.total_time - 1
    print(f"global path: {jerk_limited.total_time:.6f} s with zeta^c as jerk limits, {without.total_time:.6f} s without (+{100 * gap:.2f} %)")
    assert gap > 0.2  # zeta^c = 1000 rad/s^3 binds hard on the paper's example (+28 %)


def test_huge_jerk_limit_approaches_the_toppra_time(search):
    problem = search.problem
    r = retime(search.best, problem, jerk_limit=1e8)
    coarse, fine = retime(search.best, problem).total_time, retime(search.best, problem, grid=16000).total_time
    print(f"jerk limit 1e8: {r.total_time:.6f} s; TOPP-RA {coarse:.6f} s (1000 intervals), {fine:.6f} s (16000)")
    # TOPP-RA's time falls like 1/N to the continuous optimum; the smooth law lands within 0.1 % of its fine grid.
    assert abs(r.total_time - fine) < 1e-3 * fine
    assert r.total_time < coarse * 1.001


@pytest.mark.parametrize("jerk, needle", [
    (0.0, "joint 1"), ([1000, -1, 1000], "joint 2"), ([1000, 1000, float("nan")], "joint 3"), ([1000, 1000], "jerk_limit"),
    ("bogus", "jerk_limit"), (float("inf"), "at least one"),
])
def test_invalid_jerk_limits_are_one_line_errors(search, jerk, needle):
    with pytest.raises(ValueError, match=needle) as info:
        retime(search.best, search.problem, jerk_limit=jerk)
    assert "\n" not in str(info.value)


def test_retime_command_with_jerk_limits(search, results_file, tmp_path, capsys):
    out = tmp_path / "jerk"
    assert main(["retime", str(results_file), "--jerk-limit", "problem", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "no jerk limit (s)" in printed and "jerk cost" in printed
    data = json.loads((out / "retimed.json").read_text())
    assert [p["label"] for p in data["paths"]] == ["global", "local (1)", "local (2)", "local (3)"]
    for p in data["paths"]:
        assert p["limits"]["jerk"] == [1000.0] * 3 and p["total_time"] > p["time_without_jerk"]
        assert len(p["trajectory"]["qddd"]) == len(p["trajectory"]["t"])
    for kind in ("speed", "torque", "velocity", "jerk"):
        assert (out / f"retime_global_{kind}.png").stat().st_size > 0 and (out / f"retime_global_{kind}.svg").exists()
    assert "qddd1" in (out / "retimed_global.csv").read_text().splitlines()[0]
    assert (out / "viewer.html").exists() and "joint jerks" in (out / "report.html").read_text()
    again = load_retimed(out / "retimed.json")
    assert again[0].qddd is not None and again[0].time_without_jerk == data["paths"][0]["time_without_jerk"]
    assert RetimedTrajectory.from_dict(data["paths"][0]).to_dict() == data["paths"][0]


def test_without_jerk_limits_the_files_keep_their_form(search):
    d = retime(search.best, search.problem).to_dict()
    assert set(d["limits"]) == {"torque", "velocity", "acceleration"}
    assert "qddd" not in d["trajectory"] and "time_without_jerk" not in d and "sd_without_jerk" not in d["grid"]
    assert "no jerk limit" not in retime_table([retime(search.best, search.problem)])


@pytest.mark.parametrize("argv", [
    ["--jerk-limit", "0,1000,1000"], ["--jerk-limit", "1000,1000"], ["--jerk-limit", "nan,1000,1000"], ["--jerk-limit", "x"],
])
def test_retime_command_bad_jerk_limits_exit_2_and_write_nothing(results_file, tmp_path, capsys, argv):
    out = tmp_path / "x"
    assert main(["retime", str(results_file), *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "jerk" in err
    assert not out.exists()


@pytest.mark.parametrize("argv", [["--jerk-limit", "problem"], ["--retime", "--jerk-limit", "1,2"], ["--retime", "--jerk-limit", "a,b,c"]])
def test_solve_bad_jerk_options_exit_2_before_solving(tmp_path, capsys, argv):
    assert main(["solve", str(EXAMPLE), *argv, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--jerk-limit" in err
    assert not (tmp_path / "x").exists()


def test_viewer_shows_F_d_of_the_retimed_motion(search, results_file, jerk_limited):
    from growpath.results import load_results
    from growpath.scene import Scene, dynamic_integrand
    from growpath.viewer import viewer_data, viewer_html

    data = load_results(results_file)
    best = data["best"]
    retimed = {search.best.label: jerk_limited}
    optimal = viewer_data(Scene(data), retimed)["paths"][best]["motions"]["optimal"]
    lim = search.problem.limits
    expected = dynamic_integrand(jerk_limited.tau, jerk_limited.qd, jerk_limited.qddd, lim)
    np.testing.assert_allclose(optimal["Fd"], expected, rtol=1e-6)
    # Every term is at most dof at the limits: F_d <= 3 (tau, omega, zeta) * 3 joints.
    assert 0 < max(optimal["Fd"]) <= 9.01
    toppra = viewer_data(Scene(data), {search.best.label: retime(search.best, search.problem)})["paths"][best]["motions"]["optimal"]
    assert toppra["Fd"] is None
    assert "fd-now" in viewer_html(Scene(data), retimed=retimed)


def test_rest_to_rest_time_is_unchanged(jerk_limited):
    # The global path's jerk-limited time by the rest-to-rest scheme (sdot free at both ends,
    # uniform slow-down) before given end speeds were supported, on the same path (main after the
    # frames of forward kinematics moved the path by 2e-8; it was 0.5440444827509042 before).
    assert jerk_limited.total_time == pytest.approx(0.5440444951800235, rel=1e-12)
    assert max(jerk_limited.limit_ratios.values()) <= 1 + 1e-12  # the uniform slow-down: within the limits at 64 points per interval


# ---------------------------------------------------------------------------------------------
# Given end speeds on a path that moves at its ends

START_VELOCITY, GOAL_VELOCITY = [1.5, 0.5, 0.0], [0.0, 0.5, -0.5]


@pytest.fixture(scope="module")
def rolling():
    """The paper's example started and ended with joint velocities (problem-file API), few knots
    and samples so that it solves fast; its global path."""
    d = tomllib.loads(EXAMPLE.read_text())
    d["motion"]["start"]["velocity"] = START_VELOCITY
    d["motion"]["goal"]["velocity"] = GOAL_VELOCITY
    d["path"]["knot_intervals"], d["path"]["samples"] = 8, 40
    problem = problem_from_dict(d)
    return problem, solve_seed(problem, [0, 0], method="fast")


def test_given_end_speeds_with_jerk_limits_meet_every_limit_on_a_dense_resampling(rolling):
    problem, path = rolling
    beta = path.coefficients.shape[1] - 5  # k / T with T = 1 s: the original speed
    assert problem.time == 1.0
    start_speed, end_speed = beta, 0.75 * beta
    r = retime(path, problem, jerk_limit="problem", start_speed=start_speed, end_speed=end_speed, samples=SAMPLES)
    print(r.message)
    # The end speeds exactly, hence the joint velocities q_s sdot there (q_s = velocity / beta).
    assert r.sd[0] == pytest.approx(start_speed, rel=1e-14) and r.sd[-1] == pytest.approx(end_speed, rel=1e-14)
    np.testing.assert_allclose(r.qd[0], START_VELOCITY, atol=1e-9)
    np.testing.assert_allclose(r.qd[-1], np.array(GOAL_VELOCITY) * 0.75, atol=1e-9)
    np.testing.assert_allclose(r.q[[0, -1]], [problem.start.position, problem.goal.position], atol=1e-9)
    # Every limit on 20001 uniform samples: torques recomputed by rnea, jerk by third differences.
    robot = _core.Robot.park3r()
    tau = np.array([_core.rnea(robot, list(q), list(qd), list(qdd)) for q, qd, qdd in zip(r.q, r.qd, r.qdd)])
    dt = r.t[1] - r.t[0]
    assert np.allclose(np.diff(r.t), dt, rtol=1e-9)
    differenced = (r.q[3:] - 3 * r.q[2:-1] + 3 * r.q[1:-2] - r.q[:-3]) / dt**3
    lim = problem.limits
    ratios = {
        "torque": np.max(np.abs(tau) / lim.torque),
        "velocity": np.max(np.abs(r.qd) / lim.velocity),
        "jerk": np.max(np.abs(r.qddd) / lim.jerk),
        "jerk (finite differences)": np.max(np.abs(differenced) / lim.jerk),
    }
    print(f"given end speeds, {SAMPLES} samples: " + ", ".join(f"{k} {v:.6f}" for k, v in ratios.items()) + f" of the limits; {r.limit_ratios}")
    assert max(ratios.values()) <= 1.001
    assert ratios["torque"] > 0.99 and ratios["jerk"] > 0.99  # both active
    assert max(r.limit_ratios.values()) <= 1 + 1e-4
    # No faster than TOPP-RA with the same end speeds (its grid, and a fine one).
    without = retime(path, problem, start_speed=start_speed, end_speed=end_speed)
    fine = retime(path, problem, start_speed=start_speed, end_speed=end_speed, grid=16000)
    assert r.time_without_jerk == without.total_time
    assert r.total_time >= without.total_time and r.total_time >= fine.total_time
    # The JSON form keeps the ratios.
    assert RetimedTrajectory.from_dict(r.to_dict()).limit_ratios == r.limit_ratios


def test_end_speeds_incompatible_with_the_limits_are_one_line_errors_naming_the_end(rolling):
    problem, path = rolling
    beta = path.coefficients.shape[1] - 5
    # Above the velocity limit at the end: |q_s| sdot = 0.5 / 8 * 1000 > 12 rad/s.
    with pytest.raises(RetimingError, match="end speed 1000") as info:
        retime(path, problem, jerk_limit="problem", start_speed=beta, end_speed=1000.0)
    assert "\n" not in str(info.value)
    # At the start q_ss = 0 (zero start acceleration), so the joint jerks there are
    # q_sss sdot^3 + q_s sdddot: one sdddot for joints 1 and 2 (moving), too fast a start
    # leaves both above zeta^c whatever the time law.
    with pytest.raises(RetimingError, match="start speed 16") as info:
        retime(path, problem, jerk_limit="problem", start_speed=2 * beta, end_speed=beta)
    print(info.value)
    assert "\n" not in str(info.value) and "joint 1 (joint1) and joint 2 (joint2) together" in str(info.value) and info.value.s == 0.0
    # Without jerk limits the same start speed is fine (TOPP-RA).
    assert retime(path, problem, start_speed=2 * beta, end_speed=beta).feasible
