"""Attached objects (``[[robot.attached]]``, growpath.problem.attached): the problem file and the
API; the payload in the dynamics against Pinocchio with the body appended by
``Model.appendBodyToJoint``, the cost gradient by finite differences, the torques at a posture
changed by the payload's weight; bad input refused in one line."""

import numpy as np
import pinocchio as pin
import pytest

from growpath import _core
from growpath.cli import main
from growpath.planner import build_planner, robot_model
from growpath.problem import ProblemError, load_problem, problem_from_dict

from panda_problem import panda_problem
from test_urdf import pinocchio_chain, pinocchio_q

TOL = 1e-9

#: A 2 kg box between the Panda's fingers (issue 23's example), a cylinder beside it.
PART = """\
[[robot.attached]]
name = "part"
frame = "panda_hand"
box = { centre = [0.0, 0.0, 0.11], size = [0.05, 0.05, 0.08] }
mass = 2.0
touch_links = ["panda_hand", "panda_leftfinger", "panda_rightfinger"]
"""

#: An object of two shapes, its centre of mass and inertia given (3x3, about the centre of mass).
ROD = """\
[[robot.attached]]
name = "rod"
frame = "panda_link7"
cylinder = { centre = [0.0, 0.05, 0.2], axis = [1.0, 0.0, 0.0], half_length = 0.1, radius = 0.01 }
sphere = [{ centre = [0.1, 0.05, 0.2], radius = 0.02 }]
mass = 0.7
com = [0.02, 0.05, 0.2]
inertia = [[0.003, 0.0001, 0.0], [0.0001, 0.002, 0.0], [0.0, 0.0, 0.0025]]
"""


def write(tmp_path, attached=PART, name="carry.toml"):
    path = tmp_path / name
    path.write_text(panda_problem() + attached)
    return path


def load_problem_text(attached):
    import tomllib

    return tomllib.loads(panda_problem() + attached)


# --------------------------------------------------------------------------------------------
# The problem file and the API


def test_attached_box_reads_with_the_mass_properties_of_its_shape(tmp_path):
    problem = load_problem(write(tmp_path))
    (part,) = problem.attached
    assert (part.name, part.frame, part.mass) == ("part", "panda_hand", 2.0)
    assert part.touch_links == ("panda_hand", "panda_leftfinger", "panda_rightfinger")
    assert np.array_equal(part.com, [0.0, 0.0, 0.11])
    a, b, c = 0.05, 0.05, 0.08
    assert np.allclose(part.inertia, np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * 2.0 / 12.0, rtol=1e-14, atol=0)
    # The file format round-trips, and the API attaches the same object from the same table.
    assert problem_from_dict(problem.to_dict(), source=problem.source) == problem
    import tomllib

    table = tomllib.loads(PART)["robot"]["attached"][0]
    api = problem_from_dict(load_problem_text(""), source=problem.source).with_attached(table)
    assert api.attached == problem.attached
    assert api.with_attached().attached == ()
    # A problem pickles (to worker processes) after its carrying robot was built.
    import pickle

    robot_model(problem)
    assert pickle.loads(pickle.dumps(problem)) == problem


def test_several_shapes_default_to_the_uniform_density_of_their_union(tmp_path):
    text = ROD.replace("com = [0.02, 0.05, 0.2]\n", "").replace(
        "inertia = [[0.003, 0.0001, 0.0], [0.0001, 0.002, 0.0], [0.0, 0.0, 0.0025]]\n", "")
    problem = load_problem(write(tmp_path, text))
    (rod,) = problem.attached
    assert [s.kind for s in rod.shapes] == ["cylinder", "sphere"] and [s.name for s in rod.shapes] == ["rod", "rod/1"]
    # Reference: a Monte-Carlo-free check by exact formulas, combined by the parallel-axis theorem.
    vc, vs = np.pi * 0.01**2 * 0.2, 4.0 / 3.0 * np.pi * 0.02**3
    rho = 0.7 / (vc + vs)
    cc, cs = np.array([0.0, 0.05, 0.2]), np.array([0.1, 0.05, 0.2])
    com = (vc * cc + vs * cs) / (vc + vs)
    assert np.allclose(rod.com, com, rtol=1e-14)
    ic = rho * vc * np.diag([0.01**2 / 2, (3 * 0.01**2 + 0.2**2) / 12, (3 * 0.01**2 + 0.2**2) / 12])
    is_ = rho * vs * 0.4 * 0.02**2 * np.eye(3)
    shift = lambda m, d: m * (d @ d * np.eye(3) - np.outer(d, d))  # noqa: E731
    expected = ic + shift(rho * vc, cc - com) + is_ + shift(rho * vs, cs - com)
    assert np.allclose(rod.inertia, expected, rtol=1e-12, atol=1e-16)
    given = load_problem(write(tmp_path, ROD, "given.toml")).attached[0]
    assert np.array_equal(given.com, [0.02, 0.05, 0.2]) and given.inertia[0, 1] == 0.0001
    six = ROD.replace("[[0.003, 0.0001, 0.0], [0.0001, 0.002, 0.0], [0.0, 0.0, 0.0025]]", "[0.003, 0.002, 0.0025, 0.0001, 0.0, 0.0]")
    assert np.array_equal(load_problem(write(tmp_path, six, "six.toml")).attached[0].inertia, given.inertia)


@pytest.mark.parametrize("edit,field,fragment", [
    (('frame = "panda_hand"', 'frame = "panda_gripper"'), "robot.attached[0].frame", "no link of the robot"),
    (('frame = "panda_hand"', 'frame = "panda_link0"'), "robot.attached[0].frame", "fixed to the base"),
    (("mass = 2.0", "mass = -2.0"), "robot.attached[0].mass", "non-negative"),
    (("mass = 2.0", "mass = 2.0\ninertia = [0.01, 0.01, -0.01, 0.0, 0.0, 0.0]"), "robot.attached[0].inertia", "positive definite"),
    (("mass = 2.0", "mass = 2.0\ninertia = [[0.01, 0.0, 0.0], [0.0, 0.01, 0.02], [0.0, 0.0, 0.01]]"), "robot.attached[0].inertia", "symmetric"),
    (('"panda_rightfinger"]', '"panda_thumb"]'), "robot.attached[0].touch_links[2]", "no link of the robot"),
    (("mass = 2.0\n", ""), "robot.attached[0].mass", "required key 'mass'"),
    (("box = {", "cone = {"), "robot.attached[0].cone", "unknown key"),
    (("size = [0.05, 0.05, 0.08]", "size = [0.05, 0.0, 0.08]"), "robot.attached[0].box.size[1]", "positive"),
])
def test_bad_attached_objects_are_refused_in_one_line_with_exit_status_2(tmp_path, capsys, edit, field, fragment):
    path = write(tmp_path, PART.replace(*edit))
    with pytest.raises(ProblemError) as err:
        load_problem(path)
    assert err.value.field == field and fragment in str(err.value), str(err.value)
    assert main(["solve", str(path), "--out", str(tmp_path / "out")]) == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and str(path) in captured.err and field in captured.err


def test_a_built_in_robot_cannot_hold_an_object(tmp_path):
    from growpath.problem import paper_example

    data = paper_example().to_dict()
    data["robot"]["attached"] = [{"name": "x", "frame": "link3", "sphere": {"centre": [0.5, 0, 0], "radius": 0.05}, "mass": 1.0}]
    with pytest.raises(ProblemError, match="unknown key 'attached'"):
        problem_from_dict(data)


# --------------------------------------------------------------------------------------------
# Dynamics


def pinocchio_with(problem):
    """Pinocchio's chain of the problem's URDF, each attached object appended to the joint that
    moves its frame link by ``Model.appendBodyToJoint`` (the frame's placement from Pinocchio)."""
    arm = problem.urdf.load()
    model = pinocchio_chain(problem.urdf.file, arm)
    for obj in problem.attached:
        frame = model.frames[model.getFrameId(obj.frame)]
        body = pin.Inertia(obj.mass, np.asarray(obj.com), np.asarray(obj.inertia))
        model.appendBodyToJoint(frame.parentJoint, body, frame.placement)
    return model


def test_payload_torques_and_derivatives_agree_with_pinocchio(tmp_path):
    problem = load_problem(write(tmp_path, PART + ROD))
    robot, model = robot_model(problem), pinocchio_with(problem)
    data = model.createData()
    rng = np.random.default_rng(7)
    arm = problem.urdf.load()
    worst = worst_derivative = 0.0
    for _ in range(50):
        q = rng.uniform(arm.lower, arm.upper)
        qd, qdd = rng.normal(scale=2.0, size=7), rng.normal(scale=5.0, size=7)
        ref = pin.rnea(model, data, pinocchio_q(model, q), qd, qdd)
        tau = _core.rnea(robot, q.tolist(), qd.tolist(), qdd.tolist())
        worst = max(worst, float(np.max(np.abs(tau - ref)) / np.max(np.abs(ref))))
        _, dq, dqd, dqdd = _core.rnea_derivatives(robot, q.tolist(), qd.tolist(), qdd.tolist())
        ref_dq, ref_dqd, ref_dqdd = pin.computeRNEADerivatives(model, data, q, qd, qdd)
        for ours, theirs in ((dq, ref_dq), (dqd, ref_dqd), (dqdd, ref_dqdd)):
            worst_derivative = max(worst_derivative, float(np.max(np.abs(ours - theirs)) / np.max(np.abs(theirs))))
    print(f"payload: largest relative torque difference {worst:.1e}, derivatives {worst_derivative:.1e}")
    assert worst < TOL and worst_derivative < TOL
    # The payload is really there: the empty hand's torques differ.
    empty = robot_model(problem.with_attached())
    assert not np.allclose(_core.rnea(empty, q.tolist(), qd.tolist(), qdd.tolist()), tau, rtol=1e-3)


def test_holding_torques_change_by_the_payloads_weight_times_its_lever(tmp_path):
    """At rest, tau_with - tau_without = J_p^T (m g) at the payload's centre of mass p: for joint
    i, ((p - o_i) x m g) . z_i, with the joint origins and axes from Pinocchio."""
    carried = load_problem(write(tmp_path))
    empty = carried.with_attached()
    model = pinocchio_chain(carried.urdf.file, carried.urdf.load())
    data = model.createData()
    q = np.asarray(carried.start.position)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    hand = data.oMf[model.getFrameId("panda_hand")]
    p = hand.rotation @ carried.attached[0].com + hand.translation
    weight = 2.0 * np.array([0.0, 0.0, -9.81])
    expected = []
    for i in range(1, 8):
        o, z = data.oMi[i].translation, data.oMi[i].rotation[:, 2]  # the Panda's joints turn about their z
        expected.append(float(np.cross(p - o, weight) @ z))
    # The hand's link (native link 7) weighs the payload more, the other links the same.
    masses = [m for m, _, _ in robot_model(carried).link_inertias()]
    empty_masses = [m for m, _, _ in robot_model(empty).link_inertias()]
    assert masses[6] == pytest.approx(empty_masses[6] + 2.0, rel=1e-15) and masses[:6] == empty_masses[:6]
    zero = [0.0] * 7
    change = _core.rnea(robot_model(carried), q.tolist(), zero, zero) - _core.rnea(robot_model(empty), q.tolist(), zero, zero)
    # tau = G(q) holds the weight: it is minus the torque the weight exerts about each axis.
    assert np.allclose(change, -np.asarray(expected), rtol=1e-9, atol=1e-9)
    assert abs(change[1]) > 1.0  # a real lever: the shoulder holds several N m more
    # The planner's torques at t = 0 (start at rest) and J_d of the same path see it.
    with_payload, without = build_planner(carried), build_planner(empty)
    x = with_payload.initial_guess()
    tau_with = with_payload.sample(x)["tau"][0]
    tau_without = without.sample(x)["tau"][0]
    assert np.allclose(tau_with - tau_without, change, rtol=1e-9, atol=1e-9)
    assert with_payload.evaluate(x, 0.0)["J_d"] > without.evaluate(x, 0.0)["J_d"]


def test_cost_gradient_with_a_payload_matches_finite_differences(tmp_path):
    planner = build_planner(load_problem(write(tmp_path, PART + ROD)))
    x = np.asarray(planner.initial_guess()) + 0.05 * np.sin(np.arange(planner.free_len))
    _, exact = planner.gradient(x, 0.0)
    _, fd = planner.gradient(x, 0.0, finite_difference_step=1e-7)
    np.testing.assert_allclose(exact, fd, rtol=1e-5, atol=1e-6 * np.abs(exact).max())


def test_the_retiming_and_the_torque_certificate_carry_the_payload(tmp_path):
    """The same path, retimed under the torque limits, takes longer with a heavy payload; and the
    torque part of the limit certificate over [0, T] sees the payload's torques."""
    from growpath.planner import solve_seed
    from growpath.retime import retime

    heavy = PART.replace("mass = 2.0", "mass = 3.0").replace('touch_links', 'com = [0.0, 0.0, 0.3]\ntouch_links')
    limits = "[constraints]\njoint_limits = true\nvelocity_limits = true\ntorque_limits = true\n"
    carried = load_problem(write(tmp_path, heavy + limits))
    empty = carried.with_attached()
    path = solve_seed(empty)
    slow, fast = retime(path, carried), retime(path, empty)
    print(f"retimed: {slow.total_time:.4f} s with the payload, {fast.total_time:.4f} s without")
    assert slow.total_time > fast.total_time * 1.01
    free = np.asarray(path.free)
    worst = {}
    for name, problem in (("carried", carried), ("empty", empty)):
        parts = build_planner(problem).certify_limits(free)["parts"]
        worst[name] = next(p for p in parts if p["part"].startswith("torque"))["worst"]
    assert worst["carried"] < worst["empty"]  # less margin left to the torque limits
