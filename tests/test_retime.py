"""Time-optimal retiming (growpath.retime, Rust module retiming) against the toppra package."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import growpath
from growpath import _core
from growpath.cli import main
from growpath.retime import RetimingError, retime, retime_results

toppra = pytest.importorskip("toppra")
import toppra.algorithm  # noqa: E402
import toppra.constraint  # noqa: E402

GRID = 1000
EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "park1997.toml"


@pytest.fixture(scope="module")
def search():
    return growpath.global_search(growpath.paper_example(), method="fast")


@pytest.fixture(scope="module")
def results_file(search, tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    return growpath.write_results(search, out)["json"]


class SplinePath(toppra.interpolator.AbstractGeometricPath):
    """Our quintic B-spline q(s), s in [0, k], evaluated by the core, as a toppra path in the
    parameter r = scale * s. toppra's seidel wrapper bounds |u| and x by 1e4 (toppra.constants
    MAXU, MAXX); near the rest-to-rest ends sddot reaches ~5e6 and sdot^2 ~2e5 in s, so the path
    is handed over as r = s / 1000 (x scales by 1e-6, u by 1e-3; the time is unchanged)."""

    def __init__(self, robot, coefficients, time, scale=1e-3):
        self.robot, self.coefficients, self.time, self.scale = robot, np.asarray(coefficients).tolist(), time, scale
        self.k = len(self.coefficients[0]) - 5

    def __call__(self, rr, order=0):
        scalar = np.ndim(rr) == 0
        s = (np.atleast_1d(rr).astype(float) / self.scale).tolist()
        d = _core.path_dynamics(self.robot, self.coefficients, self.time, s)
        out = d[("q", "q_s", "q_ss")[order]] / self.scale**order
        return out[0] if scalar else out

    @property
    def dof(self):
        return len(self.coefficients)

    @property
    def path_interval(self):
        return np.array([0.0, self.scale * self.k])


def toppra_time(problem, path_result, grid=GRID, scheme="Interpolation"):
    robot = _core.Robot.park3r()
    path = SplinePath(robot, path_result.coefficients, problem.time)
    tau, omega = problem.limits.torque, problem.limits.velocity
    constraints = [
        toppra.constraint.JointVelocityConstraint(np.column_stack([-omega, omega])),
        toppra.constraint.JointTorqueConstraint(
            lambda q, qd, qdd: _core.rnea(robot, list(q), list(qd), list(qdd)), np.column_stack([-tau, tau]), np.zeros(problem.dof),
            discretization_scheme=getattr(toppra.constraint.DiscretizationType, scheme)),
    ]
    algorithm = toppra.algorithm.TOPPRA(constraints, path, gridpoints=np.linspace(0.0, path.scale * path.k, grid + 1), solver_wrapper="seidel",
                                        parametrizer="ParametrizeConstAccel")
    trajectory = algorithm.compute_trajectory(0, 0)
    assert trajectory is not None, "toppra failed"
    return trajectory.duration


def test_minimum_time_agrees_with_toppra_on_the_global_path(search):
    problem, best = search.problem, search.best
    assert best.label == "global"
    ours = retime(best, problem, grid=GRID)
    ours_two_checks = retime(best, problem, grid=GRID, checks_per_interval=2)
    theirs = toppra_time(problem, best)
    print(f"global path: ours {ours.total_time:.6f} s (9 checks), {ours_two_checks.total_time:.6f} s (2 checks), toppra {theirs:.6f} s")
    assert ours.feasible
    assert abs(ours.total_time - theirs) <= 0.005 * theirs
    # Same discretisation as toppra's interpolation scheme: the same LPs, solved exactly.
    assert abs(ours_two_checks.total_time - theirs) <= 1e-4 * theirs


def test_every_limit_holds_on_a_dense_resampling(search):
    problem, best = search.problem, search.best
    r = retime(best, problem, grid=GRID, samples=20001)
    robot = _core.Robot.park3r()
    tau = np.array([_core.rnea(robot, list(q), list(qd), list(qdd)) for q, qd, qdd in zip(r.q, r.qd, r.qdd)])
    np.testing.assert_allclose(tau, r.tau, rtol=1e-12, atol=1e-9)
    torque_ratio = np.max(np.abs(tau) / problem.limits.torque)
    velocity_ratio = np.max(np.abs(r.qd) / problem.limits.velocity)
    print(f"dense resampling (20001 samples): max |tau|/tau^c = {torque_ratio:.6f}, max |qd|/omega^c = {velocity_ratio:.6f}")
    assert torque_ratio <= 1.001 and velocity_ratio <= 1.001
    assert max(torque_ratio, velocity_ratio) > 0.99  # a limit is active: the motion is not slack
    # The motion follows the path from rest to rest.
    np.testing.assert_allclose(r.q[0], problem.start.position, atol=1e-12)
    np.testing.assert_allclose(r.q[-1], problem.goal.position, atol=1e-9)
    assert np.max(np.abs(r.qd[[0, -1]])) < 1e-9 and r.t[-1] == pytest.approx(r.total_time)
    # Time is the sum over the grid of 2 ds / (sdot_i + sdot_i+1).
    ds = np.diff(r.s)
    assert np.sum(2 * ds / (r.sd[:-1] + r.sd[1:])) == pytest.approx(r.total_time, rel=1e-12)


def test_torque_limit_below_gravity_names_the_joint_and_place(search):
    with pytest.raises(RetimingError) as info:
        retime(search.best, search.problem, torque_limit=[1000, 100, 200])
    error = info.value
    assert error.joint == 2 and "joint 2" in str(error) and "gravity" in str(error)
    assert 0 <= error.s <= search.problem.knot_intervals and error.t == pytest.approx(error.s * search.problem.time / search.problem.knot_intervals)
    soft = retime(search.best, search.problem, torque_limit=[1000, 100, 200], raise_on_infeasible=False)
    assert not soft.feasible and soft.total_time == float("inf")
    with pytest.raises(ValueError, match="torque_limit"):
        retime(search.best, search.problem, torque_limit=[1, 2])


def test_retime_command_writes_files_and_table(results_file, tmp_path, capsys):
    out = tmp_path / "retimed"
    assert main(["retime", str(results_file), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "minimum time" in printed and "global" in printed and "fastest" in printed
    data = json.loads((out / "retimed.json").read_text())
    assert [p["label"] for p in data["paths"]] == ["global", "local (1)", "local (2)", "local (3)"]
    for stem in ("global", "local_1"):
        assert (out / f"retimed_{stem}.csv").exists()
        for kind in ("speed", "torque"):
            assert (out / f"retime_{stem}_{kind}.png").stat().st_size > 0 and (out / f"retime_{stem}_{kind}.svg").exists()
    again = retime_results(results_file)
    assert [r.total_time for r in again] == pytest.approx([p["total_time"] for p in data["paths"]], rel=1e-12)


def test_retime_command_infeasible_is_one_line_and_status_2(results_file, tmp_path, capsys):
    status = main(["retime", str(results_file), "--torque-limit", "1000,100,200", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert status == 2 and len(err.strip().splitlines()) == 1
    assert "joint 2" in err and "s =" in err and "t =" in err and "global" in err
    assert not (tmp_path / "x").exists()
    assert main(["retime", str(tmp_path / "missing.json")]) == 2
    assert main(["retime", str(results_file), "--velocity-limit", "a,b"]) == 2


def test_solve_with_retime(tmp_path, capsys):
    assert main(["solve", str(EXAMPLE), "--method", "fast", "--retime", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "minimum time" in printed
    assert (tmp_path / "retimed" / "retimed.json").exists()
