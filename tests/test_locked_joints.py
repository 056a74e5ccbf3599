"""Locked joints (growpath.urdf ``locked_joints``): joints off the chain held at a value, mimic
joints following their master, checked against Pinocchio's forward kinematics and dynamics of
the same URDF at the same joint values; bad values give one clear error."""

import os
import textwrap

import numpy as np
import pinocchio as pin
import pytest

from growpath.urdf import LockedJointError, UrdfError, load_urdf, package_data_dir

from panda_problem import panda_problem

ERD = package_data_dir("example-robot-data")
PANDA = os.path.join(ERD, "robots/panda_description/urdf/panda.urdf")
FINGERS = ("panda_leftfinger", "panda_rightfinger")


def panda(tip="panda_link8", **locked):
    return load_urdf(PANDA, tip=tip, base="panda_link0", package_dirs=[ERD], locked_joints=locked)


def frames_of(arm):
    return {link: (group, pose) for link, group, pose in arm.link_frames}


@pytest.mark.parametrize("opening", [0.0, 0.013, 0.04])
def test_finger_links_match_pinocchio(opening):
    """The fingers' poses in the last moving link's frame equal Pinocchio's with both finger
    joints set to the opening (finger 2 as the mimic of finger 1: multiplier 1, offset 0)."""
    arm = panda(panda_finger_joint1=opening)
    locked = dict(zip(arm.locked_joints, arm.locked_positions))
    assert locked == {"panda_finger_joint1": opening, "panda_finger_joint2": opening}
    model = pin.buildModelFromUrdf(PANDA)  # mimic joints as independent joints
    data = model.createData()
    q = pin.neutral(model)
    for name in ("panda_finger_joint1", "panda_finger_joint2"):
        q[model.joints[model.getJointId(name)].idx_q] = opening
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    link7 = data.oMf[model.getFrameId("panda_link7")]
    frames = frames_of(arm)
    for link in FINGERS:
        group, pose = frames[link]
        assert group == arm.dof - 1
        reference = (link7.inverse() * data.oMf[model.getFrameId(link)]).homogeneous
        assert np.allclose(pose, reference, atol=1e-12), link
    # the fingers are 2 x opening apart along the hand's y axis
    gap = np.linalg.norm(frames[FINGERS[0]][1][:3, 3] - frames[FINGERS[1]][1][:3, 3])
    assert abs(gap - 2 * opening) < 1e-12


def test_open_fingers_move_their_collision_boxes_and_mass():
    closed, open_ = panda(), panda(panda_finger_joint1=0.04)
    assert dict(zip(closed.locked_joints, closed.locked_positions)) == {
        "panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}  # the default: 0 (within [0, 0.04])
    moved = [np.linalg.norm(a["vertices"] - b["vertices"], axis=1)  # every vertex moves by 0.04 m
             for a, b, info in zip(closed.bodies[-1], open_.bodies[-1], open_.bodies_info[-1])
             if info.link in FINGERS]
    assert len(moved) == 8 and np.allclose(np.concatenate(moved), 0.04, atol=1e-12)
    # the fingers move apart symmetrically: same mass and centre of mass, a larger inertia
    assert closed.masses[-1] == open_.masses[-1] and np.allclose(closed.coms[-1], open_.coms[-1], atol=1e-12)
    assert np.trace(open_.inertias[-1]) > np.trace(closed.inertias[-1])


def test_open_panda_torques_agree_with_pinocchio():
    """The merged mass properties with the gripper open: RNEA equals Pinocchio's on the model
    reduced with the fingers locked at 0.04."""
    from growpath import _core

    arm = panda(panda_finger_joint1=0.04)
    full = pin.buildModelFromUrdf(PANDA)
    reference = pin.neutral(full)
    for name, q in zip(arm.locked_joints, arm.locked_positions):
        reference[full.joints[full.getJointId(name)].idx_q] = q
    lock = [full.getJointId(n) for n in full.names[1:] if n not in arm.joint_names]
    model = pin.buildReducedModel(full, lock, reference)
    data = model.createData()
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = rng.uniform(arm.lower, arm.upper)
        qd, qdd = rng.normal(size=7), rng.normal(size=7)
        tau = _core.rnea(arm.build(), q.tolist(), qd.tolist(), qdd.tolist())
        ref = pin.rnea(model, data, q, qd, qdd)
        assert np.max(np.abs(tau - ref)) <= 1e-9 * np.max(np.abs(ref))


@pytest.mark.parametrize("locked, joint, message", [
    ({"panda_finger_joint1": 0.05}, "panda_finger_joint1", "outside the joint's limits [0.0, 0.04]"),
    ({"panda_finger_joint1": -0.01}, "panda_finger_joint1", "outside the joint's limits"),
    ({"panda_finger_joint2": 0.02}, "panda_finger_joint2",
     "is a mimic joint of 'panda_finger_joint1': its value 0.02 is not the 0.0 that 'panda_finger_joint1' implies"),
    ({"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.02}, "panda_finger_joint2", "its value 0.02 is not the 0.03"),
    ({"panda_joint3": 0.1}, "panda_joint3", "is a joint of the planned chain"),
    ({"panda_hand_joint": 0.1}, "panda_hand_joint", "is a fixed joint"),
    ({"gripper": 0.1}, "gripper", "no such joint in the URDF"),
])
def test_bad_locked_joints(locked, joint, message):
    with pytest.raises(LockedJointError) as caught:
        panda(**locked)
    assert caught.value.joint == joint and message in str(caught.value)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("locked", [{"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.03},
                                    {"panda_finger_joint2": 0.0}, {"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04}])
def test_locked_mimic_at_its_masters_value(locked):
    """A value given for a locked mimic joint that equals its master's image is accepted: the
    same model as without it."""
    arm = panda(**locked)
    master = {k: v for k, v in locked.items() if k == "panda_finger_joint1"}
    alone = panda(**master)
    assert dict(zip(arm.locked_joints, arm.locked_positions)) == dict(zip(alone.locked_joints, alone.locked_positions))
    assert all(np.array_equal(a["vertices"], b["vertices"]) for a, b in zip(arm.bodies[-1], alone.bodies[-1]))


def test_mimic_offset_multiplier_and_chain_master(tmp_path):
    """A mimic joint off the chain at multiplier q + offset; one following a chain joint is a
    dependent body (tests/test_mimic_joints.py) that moves with it."""
    def robot(master):
        return textwrap.dedent(f"""\
            <robot name="m">
              <link name="base"/><link name="a"/><link name="b"/><link name="c"/>
              <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
                <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
              <joint name="slide" type="prismatic"><parent link="a"/><child link="b"/>
                <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
              <joint name="follow" type="prismatic"><parent link="a"/><child link="c"/>
                <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
                <mimic joint="{master}" multiplier="-2" offset="0.1"/></joint>
            </robot>""")
    file = tmp_path / "m.urdf"
    file.write_text(robot("slide"))
    arm = load_urdf(file, tip="a", locked_joints={"slide": 0.3})
    frames = frames_of(arm)
    assert np.allclose(frames["b"][1][:3, 3], [0.3, 0.0, 0.0]) and np.allclose(frames["c"][1][:3, 3], [0.0, -0.5, 0.0])
    with pytest.raises(LockedJointError, match=r"puts its mimic joint 'follow' at -1.09"):
        load_urdf(file, tip="a", locked_joints={"slide": 0.6})
    # -2 * 0.3 + 0.1 = -0.5 (to 1e-12 relative) is accepted for the mimic; -0.5 + 1e-9 is not
    again = load_urdf(file, tip="a", locked_joints={"slide": 0.3, "follow": -0.5 * (1 + 1e-13)})
    assert np.allclose(frames_of(again)["c"][1][:3, 3], [0.0, -0.5, 0.0])
    with pytest.raises(LockedJointError, match=r"its value -0.499999999 is not the -0.5.* that 'slide' implies"):
        load_urdf(file, tip="a", locked_joints={"slide": 0.3, "follow": -0.5 + 1e-9})
    file.write_text(robot("j1"))
    arm = load_urdf(file, tip="a")
    (follow,) = arm.dependents
    assert (follow.joint, follow.parent, follow.master, follow.multiplier, follow.offset) == ("follow", 0, 0, -2.0, 0.1)
    assert "follow" not in arm.locked_joints and frames_of(arm)["c"][0] == arm.dof  # its own group
    # its position limits [-1, 1] narrow j1's to (q + 0.1) / -2 in [-1, 1]: [-0.45, 0.55]
    assert arm.lower[0] == pytest.approx(-0.45) and arm.upper[0] == pytest.approx(0.55)
    with pytest.raises(UrdfError, match="a mimic of a mimic joint is not supported"):
        file.write_text(robot("j1").replace("</robot>", """<link name="d"/><joint name="again" type="prismatic">
            <parent link="a"/><child link="d"/><axis xyz="0 0 1"/><mimic joint="follow"/></joint></robot>"""))
        load_urdf(file, tip="a")


PROBLEM = panda_problem("locked_joints = {{ {locked} }}")


def test_problem_file_key_round_trip_and_errors(tmp_path):
    import subprocess
    import sys

    from growpath.problem import ProblemError, load_problem, problem_from_dict

    file = tmp_path / "p.toml"
    file.write_text(PROBLEM.format(locked="panda_finger_joint1 = 0.04"))
    problem = load_problem(file)
    assert problem.urdf.locked_joints == (("panda_finger_joint1", 0.04),)
    assert dict(zip(problem.urdf.load().locked_joints, problem.urdf.load().locked_positions))["panda_finger_joint2"] == 0.04
    assert problem.to_dict()["robot"]["locked_joints"] == {"panda_finger_joint1": 0.04}
    assert problem_from_dict(problem.to_dict(), source=problem.source) == problem
    for locked, field, fragment in [
        ("panda_finger_joint1 = 0.05", "robot.locked_joints.panda_finger_joint1", "outside the joint's limits [0.0, 0.04]"),
        ("panda_finger_joint1 = true", "robot.locked_joints.panda_finger_joint1", "must be a number"),
        ("panda_finger_joint2 = 0.01", "robot.locked_joints.panda_finger_joint2", "is a mimic joint of 'panda_finger_joint1'"),
    ]:
        file.write_text(PROBLEM.format(locked=locked))
        with pytest.raises(ProblemError) as caught:
            load_problem(file)
        assert caught.value.field == field and fragment in str(caught.value), str(caught.value)
    file.write_text(PROBLEM.format(locked="panda_finger_joint1 = 0.05"))
    run = subprocess.run([sys.executable, "-m", "growpath.cli", "solve", str(file)], capture_output=True, text=True)
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and "outside the joint's limits" in run.stderr, run.stderr
    assert "Traceback" not in run.stderr
