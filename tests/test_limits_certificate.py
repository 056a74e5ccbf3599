"""The joint position, velocity and torque limits over the whole of [0, T] (issue 21, item 2):
a converged constrained Panda path whose joint 1 presses its velocity limit held it at the samples
only and went past it between them; the solve now holds every limit between the samples (limit
windows from ``growpath::search::limits``), checked at 2 kHz against the exact B-spline and
Pinocchio's torques, and the certificate in results names each limit part with its worst margin."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from growpath.export import resample
from growpath.planner import solve_seed
from growpath.problem import load_problem
from growpath import results
from growpath.urdf import load_urdf

from panda_problem import panda_problem
from test_mimic_joints import ERD, PANDA

#: Joint 1's velocity limit (rad/s), below the 2.06 rad/s the straight path needs: it binds
#: over most of the motion.
VELOCITY_1 = 1.3
PART_KEYS = {"part", "held", "worst", "unit", "instant", "where", "refinements"}


def pressed_problem(tmp_path, samples: int):
    text = panda_problem().replace("samples = 48", f"samples = {samples}").replace(
        "[limits]\n", f"[limits]\nvelocity = [{VELOCITY_1}, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]\n")
    path = tmp_path / "pressed.toml"
    path.write_text(text + "[constraints]\nclearance = 0.0\n[optimizer]\nmethod = \"fast\"\n")
    return load_problem(path)


def limits_at_2_khz(problem, result):
    """How far past its limits (positions: the URDF's; velocities and torques: the problem's, the
    URDF's where not given) the path goes at 2 kHz, per part (<= 0: held), torques by Pinocchio."""
    arm = load_urdf(PANDA, tip="panda_link8", base="panda_link0", package_dirs=[ERD])
    model = pin.buildModelFromUrdf(PANDA)
    data = model.createData()
    # The chain's joints into Pinocchio's full model; the fingers (off the chain) held at 0.
    rows = [model.joints[model.getJointId(name)].idx_q for name in arm.joint_names]
    P = np.zeros((model.nv, arm.dof))
    P[rows, np.arange(arm.dof)] = 1.0
    offset = np.zeros(model.nq)
    lower, upper = model.lowerPositionLimit[rows], model.upperPositionLimit[rows]
    traj = result.trajectory
    at_samples = np.array([P.T @ pin.rnea(model, data, P @ q + offset, P @ qd, P @ qdd) for q, qd, qdd in zip(traj.q, traj.qd, traj.qdd)])
    assert np.max(np.abs(at_samples - traj.tau)) < 1e-9 * np.max(np.abs(traj.tau)), "Pinocchio's torques are the solve's at the samples"
    d = resample(result.coefficients, problem.time, 2000.0)
    tau = np.array([P.T @ pin.rnea(model, data, P @ q + offset, P @ qd, P @ qdd) for q, qd, qdd in zip(d["q"], d["qd"], d["qdd"])])
    return {
        "position limits": float(np.max(np.maximum(d["q"] - upper, lower - d["q"]))),
        "velocity limits": float(np.max(np.abs(d["qd"]) - np.asarray(problem.limits.velocity))),
        "torque limits": float(np.max(np.abs(tau) - np.asarray(problem.limits.torque))),
    }, d


@pytest.mark.parametrize("samples", [16, 48])
def test_limits_hold_between_the_samples_at_2_khz(tmp_path, samples):
    problem = pressed_problem(tmp_path, samples)
    result = solve_seed(problem)
    assert result.converged, result.message
    past, d = limits_at_2_khz(problem, result)
    assert all(v <= 0.0 for v in past.values()), f"past the limits at 2 kHz: {past}"
    # The limit binds: joint 1 within 1e-4 of it at 2 kHz.
    assert np.max(np.abs(d["qd"][:, 0])) > VELOCITY_1 * (1 - 1e-4)
    parts = [p for p in result.certificate["parts"] if p["unit"] != "m"]  # the clearance's parts first
    assert [p["part"] for p in result.certificate["parts"]][-3:] == ["position limits", "velocity limits", "torque limits"]
    assert [p["part"] for p in parts] == ["position limits", "velocity limits", "torque limits"]
    assert all(set(p) == PART_KEYS and p["held"] for p in parts), parts
    assert [p["unit"] for p in parts] == ["rad", "rad/s", "N m"]
    velocity = parts[1]
    # Its worst margin is a lower bound of the 2 kHz margin, on joint 1, near where that is least.
    assert velocity["where"] == "panda_joint1" and 0.0 <= velocity["worst"] <= -past["velocity limits"] + 1e-12, (velocity, past)
    margin_1 = VELOCITY_1 - np.abs(d["qd"][:, 0])
    assert VELOCITY_1 - abs(np.interp(velocity["instant"], d["t"], d["qd"][:, 0])) < 1e-5, (velocity, margin_1.min())
    for p, name in zip(parts, past):
        assert p["worst"] <= -past[name] + 1e-9 or p["part"] == "torque limits", (p, past)


def test_the_certificate_parts_are_in_the_table_and_the_notes(tmp_path):
    problem = pressed_problem(tmp_path, 16)
    result = solve_seed(problem)
    cells = dict(results.check_cells(result.constraints, result.certificate))
    assert cells["velocity limits held over [0, T]"] == "yes"
    assert "rad/s at t = " in cells["worst velocity limits margin"] and "(panda_joint1)" in cells["worst velocity limits margin"]
    notes = [n for n in results.part_lines(result.certificate) if "limits" in n]
    assert len(notes) == 3 and notes[1].startswith("velocity limits over [0, T]: held, worst margin ") and "(panda_joint1)" in notes[1], notes


@pytest.mark.parametrize("file", ["benchmarks/cells/panda_wall.toml", "examples/panda_pose_goal.toml"])
def test_the_solves_own_certificates_are_those_certify_gives(file):
    """A local solve returns the certificates of its hold loop's last round (at the report's
    precision), which the report takes instead of certifying again: they are exactly what
    ``certify`` and ``certify_limits`` give for the path it returns (at the postures it reached,
    for a pose goal), and what solve_seed reports."""
    from growpath.planner import _planner_at_postures, build_planner, check_problem

    problem = check_problem(load_problem(Path(__file__).resolve().parents[1] / file), threads=1, combinations=1)
    combination = problem.combinations[0]
    planner = build_planner(problem, combination)
    solution = planner.solve()
    assert solution["converged"] and "certificate" in solution and "limits" in solution, solution["message"]
    at = _planner_at_postures(problem, combination, planner, solution, problem.samples)
    free = np.asarray(solution["free"])
    assert dict(at.certify(free)) == dict(solution["certificate"])
    assert dict(at.certify_limits(free)) == dict(solution["limits"])
    path = solve_seed(problem)
    assert path.certificate["min_clearance"] == solution["certificate"]["min_clearance"]
    assert path.certificate["certified"] and path.certificate["parts"][-1] == solution["limits"]["parts"][-1]
