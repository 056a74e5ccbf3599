"""Tool-pose goals (growpath.problem.pose_goal, the core's damped least squares IK): the posture found for
``[motion.goal] pose`` puts the frame at the requested pose to the tolerance, with Pinocchio's
forward kinematics of the same URDF as the reference, for chain links, folded links and a
locked finger, with quaternions and rpy; the IK is deterministic and within the joint limits;
unreachable poses get one line and exit 2."""

import os
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from growpath import _core
from growpath.problem import ProblemError, load_problem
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
