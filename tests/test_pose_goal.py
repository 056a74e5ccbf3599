"""Tool-pose goals (growpath.problem.pose_goal, the core's damped least squares IK): the posture found for
``[motion.goal] pose`` puts the frame at the requested pose to the tolerance, with Pinocchio's
forward kinematics of the same URDF as the reference, for chain links, folded links and a
locked finger, with quaternions and rpy; the IK is deterministic and within the joint limits;
unreachable poses get one line and exit 2. The free goal posture (``free = true``, the default):
the path's final posture puts the frame at the pose to the tolerance (Pinocchio), within the
joint limits, and J_d with the free goal is <= J_d with the goal fixed at each distinct IK
solution; the same for a free start; a free pose without [constraints] is solved constrained,
and the postures survive results.json; bad free poses get one line and exit 2."""

import os
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from growpath import _core
from growpath.cli import table
from growpath.planner import SearchResult, solve_seed
from growpath.problem import ProblemError, load_problem, problem_from_dict
from growpath.urdf import _rpy, load_urdf, package_data_dir

from panda_problem import panda_problem

ERD = package_data_dir("example-robot-data")
PANDA = os.path.join(ERD, "robots/panda_description/urdf/panda.urdf")
START = [-1.1, 0.3, 0.0, -1.9, 0.0, 2.2, 0.785]

PROBLEM = panda_problem("locked_joints = {{ panda_finger_joint1 = 0.03 }}", goal="pose = {{ {pose} }}")


def pinocchio_frame(q, frame, opening=0.03):
    """Pinocchio's pose of a frame of the Panda at arm joints q and the fingers at ``opening``."""
    model = pin.buildModelFromUrdf(PANDA)
    data = model.createData()
    full = pin.neutral(model)
    for i in range(7):
        full[model.joints[model.getJointId(f"panda_joint{i + 1}")].idx_q] = q[i]
    for name in ("panda_finger_joint1", "panda_finger_joint2"):
        full[model.joints[model.getJointId(name)].idx_q] = opening
    pin.framesForwardKinematics(model, data, full)
    return data.oMf[model.getFrameId(frame)]


def wxyz(rotation):
    x, y, z, w = pin.Quaternion(rotation).coeffs()
    return [w, x, y, z]


@pytest.mark.parametrize("frame, q_true", [
    ("panda_link8", [1.1, 0.3, 0.0, -1.9, 0.0, 2.2, 0.785]),
    ("panda_hand", [0.9, -0.2, 0.4, -2.2, 0.3, 2.0, -0.3]),
    ("panda_leftfinger", [0.4, 0.5, -0.3, -1.5, -0.2, 1.6, 1.2]),
    ("panda_link5", [0.7, -0.4, 0.6, -1.2, 0.5, 1.0, 0.0]),
])
def test_reached_pose_matches_pinocchio(tmp_path, frame, q_true):
    target = pinocchio_frame(q_true, frame)
    position = ", ".join(repr(float(x)) for x in target.translation)
    quaternion = ", ".join(repr(float(x)) for x in wxyz(target.rotation))
    file = tmp_path / "p.toml"
    file.write_text(PROBLEM.format(pose=f'frame = "{frame}", position = [{position}], quaternion = [{quaternion}]'))
    problem = load_problem(file)
    q = problem.goal.position
    arm = problem.urdf.load()
    assert np.all(q >= arm.lower) and np.all(q <= arm.upper)
    reached = pinocchio_frame(q, frame)
    position_error = np.linalg.norm(reached.translation - target.translation)
    orientation_error = np.linalg.norm(pin.log3(reached.rotation @ target.rotation.T))
    print(f"{frame}: position error {position_error:.1e} m, orientation error {orientation_error:.1e} rad")
    assert position_error <= 1e-6 and orientation_error <= 1e-6
    assert problem.to_dict()["motion"]["goal"]["position"] == q.tolist()


def test_rpy_and_tolerances(tmp_path):
    q_true = [0.5, 0.1, -0.2, -1.8, 0.1, 1.9, 0.5]
    target = pinocchio_frame(q_true, "panda_hand")
    roll, pitch, yaw = (float(a) for a in pin.rpy.matrixToRpy(target.rotation))
    assert np.allclose(_rpy(roll, pitch, yaw), target.rotation)
    file = tmp_path / "p.toml"
    pose = (f'frame = "panda_hand", position = [{", ".join(repr(float(x)) for x in target.translation)}], '
            f"rpy = [{roll!r}, {pitch!r}, {yaw!r}], position_tolerance = 1e-3, orientation_tolerance = 1e-3")
    file.write_text(PROBLEM.format(pose=pose))
    reached = pinocchio_frame(load_problem(file).goal.position, "panda_hand")
    assert np.linalg.norm(reached.translation - target.translation) <= 1e-3
    assert np.linalg.norm(pin.log3(reached.rotation @ target.rotation.T)) <= 1e-3


def test_ik_is_deterministic_and_reports_every_start():
    arm = load_urdf(PANDA, tip="panda_link8", base="panda_link0", package_dirs=[ERD])
    target = pinocchio_frame([0.9, -0.2, 0.4, -2.2, 0.3, 2.0, -0.3], "panda_link8", opening=0.0).homogeneous
    a = _core.inverse_kinematics(arm.build(), 6, np.eye(4).tolist(), target.tolist(), START)
    b = _core.inverse_kinematics(arm.build(), 6, np.eye(4).tolist(), target.tolist(), START)
    assert len(a) == 9 and [s["start"] for s in a] == list(range(9))
    assert [s["q"] for s in a] == [s["q"] for s in b]
    assert sum(s["converged"] for s in a) >= 3
    for s in a:
        assert np.all(np.asarray(s["q"]) >= arm.lower) and np.all(np.asarray(s["q"]) <= arm.upper)


@pytest.mark.parametrize("pose, field, fragment", [
    ('frame = "panda_hand", position = [2.0, 0.0, 0.5], quaternion = [1.0, 0.0, 0.0, 0.0]', "motion.goal.pose",
     "no joint vector within the joint limits reaches this pose"),
    ('frame = "panda_link0", position = [0.0, 0.0, 0.0], quaternion = [1.0, 0.0, 0.0, 0.0]', "motion.goal.pose.frame",
     "not a link that moves with the chain"),
    ('frame = "panda_hand", position = [0.3, 0.0, 0.5]', "motion.goal.pose", "needs exactly one of quaternion"),
    ('frame = "panda_hand", position = [0.3, 0.0, 0.5], quaternion = [0.0, 0.0, 0.0, 0.0]', "motion.goal.pose.quaternion",
     "must not be zero"),
])
def test_bad_pose_goals(tmp_path, pose, field, fragment):
    file = tmp_path / "p.toml"
    file.write_text(PROBLEM.format(pose=pose))
    with pytest.raises(ProblemError) as caught:
        load_problem(file)
    assert caught.value.field == field and fragment in str(caught.value), str(caught.value)
    if "reaches" in fragment:
        run = subprocess.run([sys.executable, "-m", "growpath.cli", "solve", str(file)], capture_output=True, text=True)
        assert run.returncode == 2 and run.stderr.count("\n") == 1 and fragment in run.stderr, run.stderr


# --------------------------------------------------------------------------------------------
# The free goal posture: J_d chooses the posture on the pose's manifold (objective/pose_goal.rs)

#: The hand's pose at a posture beside the base, the same constraints for the free and fixed solves.
FREE_TARGET = pinocchio_frame([1.1, 0.3, 0.0, -1.9, 0.0, 2.2, 0.785], "panda_hand")
CONSTRAINTS = "\n[constraints]\njoint_limits = true\nvelocity_limits = true\ntorque_limits = true\nclearance = 0.0\n"


def pose_problem_text(end="goal", free=True, position=None, constraints=CONSTRAINTS, target=FREE_TARGET):
    """The Panda problem with ``end``'s boundary the hand's pose (``position``: its initial posture)."""
    pose = (f'frame = "panda_hand", position = [{", ".join(repr(float(x)) for x in target.translation)}], '
            f'quaternion = [{", ".join(repr(float(x)) for x in wxyz(target.rotation))}], free = {str(free).lower()}')
    line = f"pose = {{{{ {pose} }}}}" + ("" if position is None else f"\nposition = {[float(x) for x in position]}")
    text = panda_problem("locked_joints = {{ panda_finger_joint1 = 0.03 }}", goal=line if end == "goal" else None)
    if end == "start":  # the start given as the pose (the goal the joint vector of panda_problem)
        text = panda_problem("locked_joints = {{ panda_finger_joint1 = 0.03 }}").replace(
            "[motion.start]\nposition = [-1.1, 0.3, 0.0, -1.9, 0.0, 2.2, 0.785]", f"[motion.start]\n{line}")
    return text.replace("{{", "{").replace("}}", "}") + constraints


def pose_errors(q, target=FREE_TARGET):
    reached = pinocchio_frame(q, "panda_hand")
    return np.linalg.norm(reached.translation - target.translation), np.linalg.norm(pin.log3(reached.rotation @ target.rotation.T))


#: The cells of the free-goal tests: open space, and a block the straight line from the start
#: to the IK posture passes through (the hand's position halfway, joint 1 at 0).
CELLS = {
    "open": "",
    "block": '\n[[obstacles]]\nname = "block"\nbox = { centre = [0.62, 0.0, 0.34], size = [0.12, 0.12, 0.12] }\n',
}


@pytest.fixture(scope="module", params=sorted(CELLS))
def free_goal(request, tmp_path_factory):
    file = tmp_path_factory.mktemp("free") / "p.toml"
    file.write_text(pose_problem_text() + CELLS[request.param])
    problem = load_problem(file)
    return problem, solve_seed(problem), CELLS[request.param]


def test_free_goal_reaches_the_pose_to_the_tolerance(free_goal):
    problem, result, _ = free_goal
    assert problem.goal.pose.free and result.converged, result.message
    q_end = result.trajectory.q[-1]
    assert np.allclose(q_end, result.postures["goal"], rtol=0, atol=1e-12)
    assert np.allclose(result.trajectory.q[0], problem.start.position, atol=1e-12)
    assert np.max(np.abs(result.trajectory.qd[-1])) < 1e-9  # at rest
    position, orientation = pose_errors(q_end)
    print(f"free goal: pose error {position:.1e} m, {orientation:.1e} rad (Pinocchio); J_d {result.J_d:.6f}")
    assert position <= problem.goal.pose.position_tolerance and orientation <= problem.goal.pose.orientation_tolerance
    assert result.postures["pose_errors"]["goal"][0] == pytest.approx(position, abs=1e-9)
    arm = problem.urdf.load()
    assert np.all(q_end >= arm.lower) and np.all(q_end <= arm.upper)
    assert np.max(np.abs(q_end - problem.goal.position)) > 1e-2  # the posture moved off the IK solution


def test_free_goal_is_no_worse_than_the_goal_fixed_at_each_ik_solution(free_goal, tmp_path):
    problem, free, cell = free_goal
    solutions = problem.goal.pose.ik_solutions
    if cell:  # the block is in the way: the hand's origin halfway along the straight line lies inside it
        halfway = pinocchio_frame((np.asarray(problem.start.position) + solutions[0]) / 2, "panda_hand").translation
        assert np.all(np.abs(halfway - [0.62, 0.0, 0.34]) < 0.06), halfway
    assert len(solutions) >= 3 and np.array_equal(solutions[0], problem.goal.position)
    for i, q in enumerate(solutions):
        file = tmp_path / f"fixed{i}.toml"
        file.write_text(pose_problem_text(free=False, position=q) + cell)
        fixed_problem = load_problem(file)
        assert np.array_equal(fixed_problem.goal.position, q) and not fixed_problem.goal.pose.free
        fixed = solve_seed(fixed_problem)
        assert fixed.converged and fixed.postures is None, fixed.message
        assert np.allclose(fixed.trajectory.q[-1], q, rtol=0, atol=1e-12)
        print(f"IK solution {i}: J_d fixed {fixed.J_d:.6f} >= free {free.J_d:.6f}")
        assert free.J_d <= fixed.J_d


def test_free_start_pose(tmp_path):
    target = pinocchio_frame([-1.1, 0.3, 0.0, -1.9, 0.0, 2.2, 0.785], "panda_hand")
    file = tmp_path / "p.toml"
    file.write_text(pose_problem_text("start", target=target))
    problem = load_problem(file)
    result = solve_seed(problem)
    assert result.converged, result.message
    assert result.postures["pose_errors"]["goal"] is None and np.allclose(result.trajectory.q[0], result.postures["start"], rtol=0, atol=1e-12)
    position, orientation = pose_errors(result.trajectory.q[0], target)
    assert position <= 1e-6 and orientation <= 1e-6
    assert np.allclose(result.trajectory.q[-1], problem.goal.position, atol=1e-12)


def test_a_free_pose_without_constraints_is_solved_constrained_and_round_trips(tmp_path):
    from growpath.problem import Constraints
    from growpath.results import load_results, search_from_dict, write_results

    file = tmp_path / "p.toml"
    file.write_text(pose_problem_text(constraints=""))
    problem = load_problem(file)
    assert problem.constraints == Constraints.for_free_postures()
    again = problem_from_dict(problem.to_dict())
    assert np.array_equal(again.goal.position, problem.goal.position) and again.goal.pose.free
    path = solve_seed(problem)
    result = SearchResult(problem, "fast", (path,), 0, 0.0)
    assert result.best is not None and result.best.postures["within_tolerance"]
    written = write_results(result, tmp_path / "out")
    stored = search_from_dict(load_results(written["json"]))
    assert stored.best.postures == result.best.postures
    assert "free goal posture" in table(result)


@pytest.mark.parametrize("pose, position, field, fragment", [
    ("free = \"yes\"", None, "motion.goal.pose.free", "must be a boolean"),
    ("", [0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0], "motion.goal.pose", "the given position does not put 'panda_hand' at this pose"),
])
def test_bad_free_poses(tmp_path, pose, position, field, fragment):
    text = pose_problem_text(position=position)
    if pose:
        text = text.replace("free = true", pose)
    file = tmp_path / "p.toml"
    file.write_text(text)
    with pytest.raises(ProblemError) as caught:
        load_problem(file)
    assert caught.value.field == field and fragment in str(caught.value), str(caught.value)
    run = subprocess.run([sys.executable, "-m", "growpath.cli", "solve", str(file)], capture_output=True, text=True)
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and fragment in run.stderr, run.stderr


def test_free_goal_keeps_the_joint_limits_without_sampled_joint_limits(tmp_path):
    """[constraints] joint_limits = false: the free posture still carries the limits itself."""
    file = tmp_path / "p.toml"
    file.write_text(pose_problem_text(constraints=CONSTRAINTS.replace("joint_limits = true", "joint_limits = false")))
    problem = load_problem(file)
    result = solve_seed(problem)
    assert not problem.constraints.joint_limits and result.converged, result.message
    arm = problem.urdf.load()
    q_end = np.asarray(result.postures["goal"])
    assert np.all(q_end >= arm.lower) and np.all(q_end <= arm.upper)
    assert max(pose_errors(q_end)) <= 1e-6
