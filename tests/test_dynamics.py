"""Inverse dynamics, its derivatives and forward kinematics of growpath against Pinocchio.

The built-in park3r and a random 7-joint chain (built with ``Robot.serial_chain``) are compared
on random states with ``pin.Model``s built from the same parameters, with unaligned
revolute/prismatic joints.
"""

import numpy as np
import pinocchio as pin
import pytest

from growpath import _core

TOL = 1e-9
N_STATES = 100


def box_inertia(mass, size):
    a2, b2, c2 = np.square(size)
    return np.diag([b2 + c2, a2 + c2, a2 + b2]) * mass / 12.0


def translation(x, y, z):
    h = np.eye(4)
    h[:3, 3] = (x, y, z)
    return h


def park3r_spec():
    """The arm of PAPER.md section 5 / Table 1 (homogeneous boxes)."""
    sizes = [(0.1, 0.1, 0.5), (0.5, 0.1, 0.1), (0.5, 0.1, 0.1)]
    masses = [50.0, 30.0, 20.0]
    return dict(
        types=["revolute"] * 3,
        placements=[translation(0, 0, 0), translation(0, 0, 0.5), translation(0.5, 0, 0)],
        axes=[np.array([0.0, 0.0, 1.0]), np.array([0.0, -1.0, 0.0]), np.array([0.0, -1.0, 0.0])],
        masses=masses,
        coms=[np.array([0, 0, 0.25]), np.array([0.25, 0, 0]), np.array([0.25, 0, 0])],
        inertias=[box_inertia(m, s) for m, s in zip(masses, sizes)],
        gravity=np.array([0.0, 0.0, -9.81]),
    )


def random_rotation(rng):
    quaternion = rng.normal(size=4)
    return pin.Quaternion(*(quaternion / np.linalg.norm(quaternion))).toRotationMatrix()


def random_unit(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def random_chain_spec(seed=3):
    """A 7-joint chain, mixed revolute/prismatic, random placements, axes and inertias."""
    rng = np.random.default_rng(seed)
    types = ["revolute", "prismatic", "revolute", "revolute", "prismatic", "revolute", "revolute"]
    placements, inertias = [], []
    for _ in types:
        h = np.eye(4)
        h[:3, :3] = random_rotation(rng)
        h[:3, 3] = rng.uniform(-0.4, 0.4, 3)
        placements.append(h)
        a, b, c = rng.uniform(0.01, 0.5, 3)
        r = random_rotation(rng)
        inertias.append(r @ np.diag([b + c, a + c, a + b]) @ r.T)
    return dict(
        types=types,
        placements=placements,
        axes=[random_unit(rng) for _ in types],
        masses=list(rng.uniform(0.5, 5.0, len(types))),
        coms=[rng.uniform(-0.3, 0.3, 3) for _ in types],
        inertias=inertias,
        gravity=np.array([0.3, -0.5, -9.81]),
    )


def growpath_robot(spec, name):
    n = len(spec["types"])
    return _core.Robot.serial_chain(
        name,
        [f"joint{i + 1}" for i in range(n)],
        spec["types"],
        [p.tolist() for p in spec["placements"]],
        [a.tolist() for a in spec["axes"]],
        [-np.inf] * n,
        [np.inf] * n,
        [float(m) for m in spec["masses"]],
        [c.tolist() for c in spec["coms"]],
        [i.tolist() for i in spec["inertias"]],
        [[] for _ in range(n)],
        spec["gravity"].tolist(),
    )


def pinocchio_model(spec):
    model = pin.Model()
    parent = 0
    for i, (kind, placement, axis) in enumerate(zip(spec["types"], spec["placements"], spec["axes"])):
        joint = pin.JointModelRevoluteUnaligned(axis) if kind == "revolute" else pin.JointModelPrismaticUnaligned(axis)
        se3 = pin.SE3(placement[:3, :3].copy(), placement[:3, 3].copy())
        parent = model.addJoint(parent, joint, se3, f"joint{i + 1}")
        inertia = pin.Inertia(float(spec["masses"][i]), np.asarray(spec["coms"][i], float), np.asarray(spec["inertias"][i], float))
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    model.gravity.linear = spec["gravity"]
    return model


SPECS = {"park3r": park3r_spec(), "random7": random_chain_spec()}


@pytest.fixture(params=list(SPECS), scope="module")
def models(request):
    spec = SPECS[request.param]
    # park3r: the built-in model itself, against Pinocchio built from PAPER.md's Table 1.
    robot = _core.Robot.park3r() if request.param == "park3r" else growpath_robot(spec, request.param)
    return robot, pinocchio_model(spec)


def random_states(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(N_STATES):
        yield rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, n), rng.uniform(-5, 5, n)


def relative_error(ours, reference):
    return np.linalg.norm(ours - reference) / max(1.0, np.linalg.norm(reference))


def test_rnea_matches_pinocchio(models):
    robot, model = models
    data = model.createData()
    worst = 0.0
    for q, qd, qdd in random_states(model.nv):
        worst = max(worst, relative_error(_core.rnea(robot, q, qd, qdd), pin.rnea(model, data, q, qd, qdd)))
    assert worst < TOL


def test_rnea_derivatives_match_pinocchio(models):
    robot, model = models
    data = model.createData()
    worst = np.zeros(4)
    for q, qd, qdd in random_states(model.nv, seed=1):
        tau, dtau_dq, dtau_dqd, mass = _core.rnea_derivatives(robot, q, qd, qdd)
        ref_dq, ref_dqd, ref_m = (np.array(x) for x in pin.computeRNEADerivatives(model, data, q, qd, qdd))
        ref_m = np.triu(ref_m) + np.triu(ref_m, 1).T  # Pinocchio fills the upper triangle of M
        ref_tau = pin.rnea(model, data, q, qd, qdd)
        errors = [relative_error(a, b) for a, b in [(tau, ref_tau), (dtau_dq, ref_dq), (dtau_dqd, ref_dqd), (mass, ref_m)]]
        worst = np.maximum(worst, errors)
    assert np.all(worst < TOL), f"max relative errors (tau, dq, dqd, M): {worst}"


def test_link_poses_match_pinocchio(models):
    robot, model = models
    data = model.createData()
    worst = 0.0
    for q, _, _ in random_states(model.nv, seed=2):
        pin.forwardKinematics(model, data, q)
        poses = _core.forward_kinematics(robot, q)
        assert len(poses) == model.nv
        for i, pose in enumerate(poses):
            worst = max(worst, np.abs(pose - data.oMi[i + 1].homogeneous).max())
    assert worst < 1e-12


def test_wrong_lengths_raise_value_error(models):
    robot, _ = models
    with pytest.raises(ValueError):
        _core.rnea(robot, [0.0], [0.0], [0.0])
