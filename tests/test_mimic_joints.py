"""Mimic joints of chain joints (growpath.urdf dependent bodies): a body whose joint follows a
chain joint, q = multiplier q_master + offset. Forward kinematics and RNEA (with its derivatives)
against Pinocchio, twice: on the URDF read with ``mimic=True`` (Pinocchio's own mimic joints) and
on the full model with the mimic joint as an independent joint (tau_master = tau_master +
multiplier tau_mimic at q_mimic = multiplier q_master + offset); a Panda problem with the tip on
a finger plans, certifies and holds its margin by Coal at 2 kHz; bad mimic joints give one line."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pinocchio as pin
import pytest

from growpath import _core
from growpath.urdf import LockedJointError, UrdfError, load_urdf, package_data_dir

from coal_clearance import min_distance

ERD = package_data_dir("example-robot-data")
PANDA = os.path.join(ERD, "robots/panda_description/urdf/panda.urdf")
SRDF = os.path.join(ERD, "robots/panda_description/srdf/panda.srdf")

#: Three revolute chain joints; a revolute mimic of j3 (multiplier -1.5, offset 0.2) on link a,
#: before its master, with a box; on it (as a Robotiq inner finger on its knuckle) a revolute
#: mimic of j1 (0.7, -0.1) with a fixed pad; a prismatic mimic of j2 on the base; inertias.
SYNTHETIC = """\
<robot name="mimics">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0.1 0.02 0.3" rpy="0.1 0.2 0.3"/><mass value="3"/>
    <inertia ixx="0.05" ixy="0.001" ixz="0.002" iyy="0.04" iyz="0.003" izz="0.03"/></inertial></link>
  <link name="b"><inertial><origin xyz="0.2 0 0.05"/><mass value="2"/>
    <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.02"/></inertial></link>
  <link name="c"><inertial><origin xyz="0.15 0.01 0"/><mass value="1.5"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial></link>
  <link name="knuckle"><inertial><origin xyz="0.05 0.03 0.02" rpy="0.3 0 0.1"/><mass value="0.7"/>
    <inertia ixx="0.004" ixy="0.0005" ixz="0" iyy="0.003" iyz="0" izz="0.005"/></inertial>
    <collision><origin xyz="0.05 0 0"/><geometry><box size="0.1 0.02 0.02"/></geometry></collision></link>
  <link name="tipfinger"><inertial><origin xyz="0.03 0 0.01"/><mass value="0.4"/>
    <inertia ixx="0.001" ixy="0" ixz="0.0001" iyy="0.002" iyz="0" izz="0.0015"/></inertial>
    <collision><origin xyz="0.03 0 0"/><geometry><box size="0.06 0.02 0.02"/></geometry></collision></link>
  <link name="pad"><inertial><origin xyz="0.01 0 0"/><mass value="0.1"/>
    <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial></link>
  <link name="slider"><inertial><origin xyz="0 0.02 0"/><mass value="0.9"/>
    <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="100" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0 0 0.4" rpy="0.2 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="100" velocity="2"/></joint>
  <joint name="j3" type="revolute"><parent link="b"/><child link="c"/><origin xyz="0.4 0 0"/>
    <axis xyz="0.3 1 0.2"/><limit lower="-3" upper="3" effort="100" velocity="2"/></joint>
  <joint name="knuckle_joint" type="revolute"><parent link="a"/><child link="knuckle"/>
    <origin xyz="0.05 0.1 0.2" rpy="0.4 -0.3 0.2"/><axis xyz="1 0.2 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="2"/><mimic joint="j3" multiplier="-1.5" offset="0.2"/></joint>
  <joint name="tip_joint" type="revolute"><parent link="knuckle"/><child link="tipfinger"/>
    <origin xyz="0.1 0 0" rpy="0 0.3 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/><mimic joint="j1" multiplier="0.7" offset="-0.1"/></joint>
  <joint name="pad_joint" type="fixed"><parent link="tipfinger"/><child link="pad"/><origin xyz="0.06 0 0"/></joint>
  <joint name="slider_joint" type="prismatic"><parent link="base"/><child link="slider"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0.6 0.8"/>
    <limit lower="-1" upper="1" effort="10" velocity="2"/><mimic joint="j2" multiplier="0.5"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    file = tmp_path_factory.mktemp("mimic") / "mimics.urdf"
    file.write_text(SYNTHETIC)
    return str(file)


def cases(synthetic):
    return [(PANDA, "panda_link0", "panda_leftfinger", ["panda_rightfinger"]), (synthetic, "base", "c", ["knuckle", "slider", "tipfinger"])]


def full_state(arm, model, q):
    """Pinocchio's configuration of the full model (mimic joints independent) at the growpath
    posture ``q``, and the map P with ``q_full = P q + offset`` (for velocities: ``P qd``)."""
    names = [model.names[i] for i in range(1, model.njoints)]
    P = np.zeros((model.nv, arm.dof))
    offset = np.zeros(model.nv)
    for i, name in enumerate(arm.joint_names):
        P[model.joints[model.getJointId(name)].idx_v, i] = 1.0
    for d in arm.dependents:
        row = model.joints[model.getJointId(d.joint)].idx_v
        P[row, d.master], offset[row] = d.multiplier, d.offset
    assert set(names) == set(arm.joint_names) | {d.joint for d in arm.dependents}
    return P, offset


def random_postures(arm, count, seed):
    rng = np.random.default_rng(seed)
    lower = np.where(np.isfinite(arm.lower), arm.lower, -3.0)
    upper = np.where(np.isfinite(arm.upper), arm.upper, 3.0)
    return [(rng.uniform(lower, upper), rng.normal(size=arm.dof), rng.normal(size=arm.dof)) for _ in range(count)]


def test_the_panda_finger_is_a_dependent_body():
    arm = load_urdf(PANDA, tip="panda_leftfinger", base="panda_link0", package_dirs=[ERD])
    assert arm.dof == 8 and arm.joint_names[-1] == "panda_finger_joint1"
    (finger,) = arm.dependents
    assert (finger.joint, finger.parent, finger.master, finger.multiplier, finger.offset) == ("panda_finger_joint2", 6, 7, 1.0, 0.0)
    assert finger.links == ("panda_rightfinger",) and len(finger.bodies) == len(arm.bodies[-1]) > 0
    robot = arm.build()
    assert robot.dof == 8 and robot.link_count == 9 and len(robot.link_bodies()) == 9
    # The SRDF disables the fingers' pair and the fingers against links 3, 4, 6 and the hand.
    from growpath.urdf import read_srdf_disabled
    pairs = arm.self_collision_pairs(read_srdf_disabled(SRDF))
    assert [p for p in pairs if 8 in p] == [(0, 8), (1, 8), (4, 8)]
    assert (6, 8) not in arm.self_collision_pairs()  # its parent group: adjacent


def with_pinocchio(file, base, tip):
    """The import of ``file`` (chain ``base`` -> ``tip``), its native robot, Pinocchio's full
    model and its model with ``mimic=True`` (each with its data), and the map ``P q + offset``
    from the chain's joints to the full model's configuration."""
    arm = load_urdf(file, tip=tip, base=base, package_dirs=[ERD])
    full = pin.buildModelFromUrdf(file)
    mimic = pin.buildModelFromUrdf(file, mimic=True)
    P, offset = full_state(arm, full, np.zeros(arm.dof))
    return arm, arm.build(), (full, full.createData()), (mimic, mimic.createData()), P, offset


@pytest.mark.parametrize("case", [0, 1], ids=["panda", "synthetic"])
def test_forward_kinematics_matches_pinocchio(synthetic, case):
    file, base, tip, followers = cases(synthetic)[case]
    arm, robot, (full, data), (mimic, mimic_data), P, offset = with_pinocchio(file, base, tip)
    assert sorted(d.links[0] for d in arm.dependents) == sorted(followers)
    links = [tip] + [d.links[0] for d in arm.dependents]
    worst = 0.0
    for q, _, _ in random_postures(arm, 20, 3):
        frames = _core.forward_kinematics(robot, q.tolist())
        assert len(frames) == arm.dof + len(arm.dependents)
        for model, d, config in ((full, data, P @ q + offset), (mimic, mimic_data, q)):
            pin.framesForwardKinematics(model, d, config)
            for k, link in enumerate(links):
                native = frames[arm.dof - 1] if k == 0 else frames[arm.dof + k - 1]
                reference = d.oMf[model.getFrameId(link)].homogeneous
                worst = max(worst, np.max(np.abs(np.asarray(native) - reference)))
    print(f"largest pose difference: {worst:.2e}")
    assert worst < 1e-12


@pytest.mark.parametrize("case", [0, 1], ids=["panda", "synthetic"])
def test_torques_and_their_derivatives_match_pinocchio(synthetic, case):
    file, base, tip, _ = cases(synthetic)[case]
    arm, robot, (full, data), (mimic, mimic_data), P, offset = with_pinocchio(file, base, tip)
    worst = {"tau": 0.0, "tau mimic=True": 0.0, "dq": 0.0, "dqd": 0.0, "M": 0.0}
    for q, qd, qdd in random_postures(arm, 20, 5):
        tau = np.asarray(_core.rnea(robot, q.tolist(), qd.tolist(), qdd.tolist()))
        reference = P.T @ pin.rnea(full, data, P @ q + offset, P @ qd, P @ qdd)
        own = pin.rnea(mimic, mimic_data, q, qd, qdd)
        scale = np.max(np.abs(reference))
        worst["tau"] = max(worst["tau"], np.max(np.abs(tau - reference)) / scale)
        worst["tau mimic=True"] = max(worst["tau mimic=True"], np.max(np.abs(tau - own)) / scale)
        _, dq, dqd, mass = _core.rnea_derivatives(robot, q.tolist(), qd.tolist(), qdd.tolist())
        pin.computeRNEADerivatives(full, data, P @ q + offset, P @ qd, P @ qdd)
        mass_full = np.triu(data.M) + np.triu(data.M, 1).T
        for key, native, ref in (("dq", dq, P.T @ data.dtau_dq @ P), ("dqd", dqd, P.T @ data.dtau_dv @ P), ("M", mass, P.T @ mass_full @ P)):
            worst[key] = max(worst[key], np.max(np.abs(np.asarray(native) - ref)) / max(np.max(np.abs(ref)), 1.0))
    print({k: f"{v:.1e}" for k, v in worst.items()})
    assert max(worst.values()) < 1e-10, worst


def test_the_dependent_body_loads_the_master_and_the_arm():
    """Against the same chain without the mimic (the finger locked with the hand at q = 0 is
    the closed gripper): the right finger's weight loads the shoulder, and moving the master
    moves it (its generalized force times 1 adds to the master's)."""
    arm = load_urdf(PANDA, tip="panda_leftfinger", base="panda_link0", package_dirs=[ERD])
    robot = arm.build()
    q = np.array([0.0, 0.5, 0.0, -1.5, 0.0, 1.8, 0.7, 0.02])
    zeros = [0.0] * 8
    accelerate = np.zeros(8)
    accelerate[7] = 1.0
    tau = np.asarray(_core.rnea(robot, q.tolist(), zeros, accelerate.tolist()))
    static = np.asarray(_core.rnea(robot, q.tolist(), zeros, zeros))
    # M_77: the master moves both fingers (equal masses) at unit speed along their axes
    # (+y and -y of the hand), so its inertial force is 2 m per unit acceleration
    finger_mass = float(arm.masses[-1])
    assert finger_mass == arm.dependents[0].mass
    assert tau[7] - static[7] == pytest.approx(2 * finger_mass, rel=1e-9)


def test_a_finger_tip_problem_plans_certifies_and_holds_the_margin():
    """examples/panda_gripper_opening.toml: the Panda with the tip on the left finger (8 joints,
    the right finger a dependent body) opens its gripper from 0.01 m to 0.04 m on its way over a
    table past a shelf: the constrained solve converges, the certificate proves the margin, and
    Coal's distances at 2 kHz (the right finger's bodies among them) stay above it less 0.1 mm."""
    import growpath
    from growpath.problem import load_problem

    file = os.path.join(os.path.dirname(__file__), "..", "examples", "panda_gripper_opening.toml")
    problem = load_problem(file)
    assert problem.dof == 8
    result = growpath.global_search(problem)
    path = result.paths[0]
    cert = path.certificate
    print(f"J_d {path.J_d:.5f}, converged {path.converged}, certified {1e3 * cert['min_clearance']:.3f} mm")
    assert path.converged and path.feasible and cert["certified"], (path.message, cert)
    assert cert["min_clearance"] >= 0.01 - 1e-4 - 1e-12
    distance, t, pair = min_distance(problem, path, rate=2000.0)
    print(f"Coal minimum {1e3 * distance:.4f} mm at t = {t} ({pair})")
    assert distance >= 0.01 - 1e-4 and cert["min_clearance"] <= distance + 1e-9
    # The right finger (native link 8) is among the checked pairs, and it is the one that opens:
    # its distance to the left finger grows by 2 x 0.03 m.
    robot = growpath.planner.robot_model(problem)
    q0, q1 = np.asarray(problem.start.position), np.asarray(problem.goal.position)
    gap = [np.linalg.norm(np.asarray(f[8])[:3, 3] - np.asarray(f[7])[:3, 3])
           for f in (_core.forward_kinematics(robot, q0.tolist()), _core.forward_kinematics(robot, q1.tolist()))]
    assert gap[1] - gap[0] == pytest.approx(0.06, abs=1e-12)


def bad(tmp_path, body, tip="c", locked=None):
    file = tmp_path / "bad.urdf"
    file.write_text(SYNTHETIC.replace("</robot>", textwrap.dedent(body) + "</robot>"))
    with pytest.raises(UrdfError) as caught:
        load_urdf(file, tip=tip, locked_joints=locked)
    message = str(caught.value)
    assert "\n" not in message and message.startswith(str(file))
    return caught.value


def test_bad_mimic_joints_give_one_line(tmp_path):
    leaf = '<link name="x"/>'
    # a mimic of a mimic joint of a chain joint
    error = bad(tmp_path, leaf + """<joint name="mm" type="revolute"><parent link="a"/><child link="x"/>
        <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="knuckle_joint"/></joint>""")
    assert "<joint name='mm'" in str(error) and "a mimic of a mimic joint is not supported" in str(error)
    # a mimic whose limits leave its master no value
    error = bad(tmp_path, leaf + """<joint name="narrow" type="revolute"><parent link="a"/><child link="x"/>
        <axis xyz="1 0 0"/><limit lower="5" upper="6" effort="1" velocity="1"/><mimic joint="j1"/></joint>""")
    assert "leave its master 'j1' no value" in str(error)
    # a floating mimic
    error = bad(tmp_path, leaf + """<joint name="float" type="floating"><parent link="a"/><child link="x"/>
        <mimic joint="j1"/></joint>""")
    assert "a floating mimic joint of the chain joint 'j1' is not supported" in str(error)
    # a value for a dependent body's mimic joint
    error = bad(tmp_path, "", locked={"knuckle_joint": 0.1})
    assert isinstance(error, LockedJointError) and error.joint == "knuckle_joint"
    assert "is a mimic joint of the chain joint 'j3'" in str(error)
    # a mimic joint on the chain
    error = bad(tmp_path, "", tip="knuckle")
    assert "mimic joints on the chain are not supported" in str(error)


def test_a_dependent_body_on_a_dependent_body(synthetic):
    """The fingertip hangs from the knuckle (itself a dependent body): its parent is the
    knuckle's native link, the fixed pad is folded into it, and the SRDF-free self-collision
    pairs leave out the adjacent knuckle."""
    arm = load_urdf(synthetic, tip="c")
    names = [d.joint for d in arm.dependents]
    knuckle, tip = names.index("knuckle_joint"), names.index("tip_joint")
    assert arm.dependents[tip].parent == arm.dof + knuckle and arm.dependents[tip].links == ("tipfinger", "pad")
    # the only collision bodies are the knuckle's and the fingertip's, which are adjacent
    assert [len(b) for b in arm.build().link_bodies()] == [0, 0, 0] + [1 if n in ("knuckle_joint", "tip_joint") else 0 for n in names]
    assert arm.self_collision_pairs() == []


def test_the_masters_limits_keep_the_mimic_within_its_own(synthetic):
    """Position and velocity limits of the masters narrowed to the mimic joints' own."""
    arm = load_urdf(synthetic, tip="c")
    # knuckle = -1.5 j3 + 0.2 in [-2, 2] -> j3 in [-1.2, 1.4667]; slider = 0.5 j2 in [-1, 1] -> j2 in
    # [-2, 2]; tip = 0.7 j1 - 0.1 in [-3, 3] leaves j1's [-3, 3]
    assert (arm.lower[0], arm.upper[0]) == (-3.0, 3.0)
    assert arm.lower[2] == pytest.approx(-1.2) and arm.upper[2] == pytest.approx(2.2 / 1.5)
    assert (arm.lower[1], arm.upper[1]) == (-2.0, 2.0)
    # velocities: knuckle 2 rad/s at 1.5 times j3's speed -> j3 at most 4/3; slider (0.5 j2) and
    # tip (0.7 j1) leave their masters' 2 rad/s
    assert arm.velocity[0] == 2.0 and arm.velocity[1] == 2.0 and arm.velocity[2] == pytest.approx(2.0 / 1.5)


def test_a_bad_mimic_in_a_problem_file_exits_2(tmp_path):
    urdf = tmp_path / "m.urdf"
    urdf.write_text(SYNTHETIC.replace("</robot>", """<link name="x"/><joint name="mm" type="revolute">
        <parent link="a"/><child link="x"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
        <mimic joint="knuckle_joint"/></joint></robot>"""))
    file = tmp_path / "p.toml"
    file.write_text(textwrap.dedent("""\
        [robot]
        urdf = "m.urdf"
        tip = "c"
        [motion]
        time = 1.0
        [motion.start]
        position = [0.0, 0.0, 0.0]
        [motion.goal]
        position = [0.5, 0.5, 0.5]
        [path]
        knot_intervals = 4
        samples = 16
        [limits]
        jerk = [1000.0, 1000.0, 1000.0]
        """))
    run = subprocess.run([sys.executable, "-m", "growpath.cli", "solve", str(file), "--out", str(tmp_path / "out")],
                         capture_output=True, text=True)
    assert run.returncode == 2 and run.stderr.count("\n") == 1, run.stderr
    assert "a mimic of a mimic joint is not supported" in run.stderr and "Traceback" not in run.stderr
    assert not (tmp_path / "out").exists()
