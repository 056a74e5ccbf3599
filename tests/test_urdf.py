"""URDF import (growpath.urdf) against Pinocchio on the same file: Panda and UR5 from the PyPI
package example-robot-data, and a synthetic robot with every feature (fixed joints in and off the
chain, inertial rpy, continuous and prismatic joints, unaligned axes, a locked branch, box,
sphere, cylinder and mesh collision elements); the collision polytopes contain their geometry,
spheres and cylinders stay exact;
each bad input gives one clear error."""

import os
import textwrap

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import ConvexHull

from growpath import _core
from growpath.urdf import UrdfError, load_urdf, package_data_dir

TOL = 1e-9
N_STATES = 200

ERD = package_data_dir("example-robot-data")
ROBOTS = {
    "panda": ("robots/panda_description/urdf/panda.urdf", "panda_link0", "panda_hand"),
    "ur5": ("robots/ur_description/urdf/ur5_robot.urdf", "base_link", "tool0"),
}


def erd_robot(name):
    file, base, tip = ROBOTS[name]
    return os.path.join(ERD, file), base, tip


def pinocchio_chain(file, arm):
    """Pinocchio's model of the URDF with every joint that is not on the chain locked where the
    import locks it."""
    full = pin.buildModelFromUrdf(str(file))
    reference = pin.neutral(full)
    for name, q in zip(arm.locked_joints, arm.locked_positions):
        joint = full.joints[full.getJointId(name)]
        assert joint.nq == 1
        reference[joint.idx_q] = q
    lock = [full.getJointId(n) for n in full.names[1:] if n not in arm.joint_names]
    model = pin.buildReducedModel(full, lock, reference) if lock else full
    assert list(model.names[1:]) == list(arm.joint_names)
    return model


def pinocchio_q(model, q):
    """Joint angles as Pinocchio's configuration (cos, sin for continuous joints)."""
    out = []
    for joint, x in zip(model.joints[1:], q):
        out += [np.cos(x), np.sin(x)] if joint.nq == 2 else [x]
    return np.array(out)


def worst_torque_error(arm, model, seed=0):
    robot = arm.build()
    data = model.createData()
    rng = np.random.default_rng(seed)
    lower = np.where(np.isfinite(arm.lower), arm.lower, -np.pi)
    upper = np.where(np.isfinite(arm.upper), arm.upper, np.pi)
    worst = 0.0
    for _ in range(N_STATES):
        q = rng.uniform(lower, upper)
        qd, qdd = rng.normal(scale=2.0, size=arm.dof), rng.normal(scale=5.0, size=arm.dof)
        ref = pin.rnea(model, data, pinocchio_q(model, q), qd, qdd)
        tau = _core.rnea(robot, q.tolist(), qd.tolist(), qdd.tolist())
        worst = max(worst, float(np.max(np.abs(tau - ref)) / np.max(np.abs(ref))))
        pin.forwardKinematics(model, data, pinocchio_q(model, q))
        poses = _core.forward_kinematics(robot, q.tolist())
        for i, pose in enumerate(poses):
            assert np.allclose(pose, data.oMi[i + 1].homogeneous, atol=1e-12)
    return worst


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_torques_agree_with_pinocchio(name):
    file, base, tip = erd_robot(name)
    arm = load_urdf(file, tip=tip, base=base, package_dirs=[ERD])
    worst = worst_torque_error(arm, pinocchio_chain(file, arm))
    print(f"{name}: largest relative torque difference to Pinocchio {worst:.2e}")
    assert worst < TOL


def test_panda_chain_limits_and_folded_links():
    file, base, tip = erd_robot("panda")
    arm = load_urdf(file, tip=tip, base=base, package_dirs=[ERD])
    assert arm.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert arm.joint_types == ("revolute",) * 7
    assert arm.effort.tolist() == [87.0] * 4 + [12.0] * 3
    assert arm.velocity.tolist() == [2.175] * 4 + [2.61] * 3
    assert arm.lower[3] == -3.0718 and arm.upper[3] == -0.0698
    assert arm.group_links[-1][:3] == ("panda_link7", "panda_link8", "panda_hand")
    assert set(arm.locked_joints) == {"panda_finger_joint1", "panda_finger_joint2"}
    # link 7 carries the hand's mesh and the fingers' four boxes each
    kinds = [b.kind for b in arm.bodies_info[-1]]
    assert kinds.count("mesh") == 2 and kinds.count("box") == 8


@pytest.mark.parametrize("max_vertices", [64, None], ids=["64", "default"])
@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_mesh_polytopes_contain_the_meshes(name, max_vertices):
    """Each moving link's own mesh (link frame = group frame, no collision origin in these
    files) lies inside its polytope (or the union of its pieces' polytopes, where it was cut),
    each with at most max_vertices vertices and a seed strictly inside. With the default budget (256) every hull of these robots is used exactly
    (inflation 0); with 64 they are circumscribed, by less than 1 cm."""
    import trimesh

    from growpath.urdf import DEFAULT_MAX_VERTICES

    file, base, tip = erd_robot(name)
    budget = DEFAULT_MAX_VERTICES if max_vertices is None else max_vertices
    arm = load_urdf(file, tip=tip, base=base, package_dirs=[ERD], max_vertices=budget)
    native = arm.build().link_bodies()
    if max_vertices is None:
        assert DEFAULT_MAX_VERTICES == 256 and arm.max_inflation == 0.0
        assert all(i.method in ("exact", "convex hull") for link in arm.bodies_info for i in link)
    else:
        assert 0.0 < arm.max_inflation < 0.01
    checked, cut = 0, set()
    for g, (bodies, infos) in enumerate(zip(arm.bodies, arm.bodies_info)):
        assert len(native[g]) == len(bodies)
        # One collision element's polytopes (several where the mesh was cut into pieces).
        elements: dict[str, list] = {}
        for body, info, spec in zip(bodies, infos, native[g]):
            assert body["type"] == spec["type"] == "polytope"
            vertices, seed = body["vertices"], body["seed"]
            assert np.allclose(spec["vertices"], vertices, rtol=0, atol=0) and np.array_equal(spec["seed"], seed)
            assert len(vertices) <= budget and info.vertices == len(vertices)
            hull = ConvexHull(vertices)
            assert np.all(hull.equations[:, :3] @ seed + hull.equations[:, 3] < 0)
            # the stated inflation is the Hausdorff distance: some vertex is that far from the hull
            assert 0.0 <= info.inflation <= 0.01
            if info.kind == "mesh" and info.link == arm.group_links[g][0]:
                elements.setdefault(info.element.split(" piece ")[0], []).append((hull, info))
        for element, polytopes in elements.items():
            mesh_file = element.split("'")[1]
            folder = os.path.join(os.path.dirname(os.path.dirname(file)), "meshes")
            found = [os.path.join(r, mesh_file) for r, _, fs in os.walk(folder) if mesh_file in fs and "collision" in r]
            mesh = trimesh.load(found[0], force="mesh")
            slacks = [np.asarray(mesh.vertices) @ hull.equations[:, :3].T + hull.equations[:, 3] for hull, _ in polytopes]
            # every mesh vertex inside one of the element's polytopes
            assert np.all(np.min([s.max(axis=1) for s in slacks], axis=0) <= 1e-12), element
            if len(polytopes) == 1 and polytopes[0][1].method == "convex hull":
                assert polytopes[0][1].inflation == 0.0 and slacks[0].max() >= -1e-12  # the hull itself: mesh vertices on it
            if len(polytopes) > 1:
                cut.add(mesh_file)
                assert len(polytopes) == 3 and all(" piece " in i.element for _, i in polytopes)
            checked += 1
    assert checked == arm.dof
    # The meshes cut into pieces: the UR5's upper arm and forearm, whose hulls are 1.46 and 1.55
    # times their volume; none of the Panda's.
    assert cut == ({"upperarm.stl", "forearm.stl"} if name == "ur5" else set())


# --------------------------------------------------------------------------------------------
# A synthetic robot with every feature


def write_mesh(path):
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    mesh.vertices *= [1.0, 0.6, 1.4]
    mesh.export(path)
    return mesh


SYNTHETIC = """\
<?xml version="1.0"?>
<robot name="synthetic">
  <link name="world"/>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="base"/>
    <origin xyz="0.1 0 0.05" rpy="0 0 0.3"/>
  </joint>
  <link name="base">
    <collision><geometry><box size="0.3 0.3 0.1"/></geometry></collision>
  </link>
  <joint name="j1" type="continuous">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit effort="50" velocity="3"/>
  </joint>
  <link name="l1">
    <inertial><origin xyz="0.01 0.02 0.2" rpy="0.3 -0.2 0.7"/><mass value="3.0"/>
      <inertia ixx="0.05" ixy="0.001" ixz="-0.002" iyy="0.04" iyz="0.003" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.05" length="0.4"/></geometry></collision>
  </link>
  <joint name="j1_fixed" type="fixed">
    <parent link="l1"/><child link="l1b"/>
    <origin xyz="0 0.05 0.4" rpy="0.2 0.1 -0.4"/>
  </joint>
  <link name="l1b">
    <inertial><origin xyz="0.05 0 0" rpy="1.0 0.5 0.2"/><mass value="1.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial>
    <collision><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <joint name="j2" type="revolute">
    <parent link="l1b"/><child link="l2"/>
    <origin xyz="0 0 0.05" rpy="0.5 0 0"/><axis xyz="0.3 -1 0.2"/>
    <limit lower="-2" upper="2" effort="40" velocity="2.5"/>
  </joint>
  <link name="l2">
    <inertial><origin xyz="0.2 0 0" rpy="0 0.4 0"/><mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.06"/></inertial>
    <collision><origin xyz="0.2 0 0" rpy="0 0.2 0.1"/><geometry><mesh filename="meshes/blob.stl" scale="2 1 1"/></geometry></collision>
    <collision><origin xyz="0.4 0 0"/><geometry><box size="0.05 0.08 0.1"/></geometry></collision>
  </link>
  <joint name="side" type="revolute">
    <parent link="l2"/><child link="side_link"/>
    <origin xyz="0.1 0.1 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0.5" upper="1.0" effort="5" velocity="1"/>
  </joint>
  <link name="side_link">
    <inertial><origin xyz="0 0.05 0"/><mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="j3" type="prismatic">
    <parent link="l2"/><child link="l3"/>
    <origin xyz="0.45 0 0" rpy="0 1.5707963267948966 0"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.3" effort="100" velocity="0.5"/>
  </joint>
  <link name="l3">
    <inertial><origin xyz="0 0 0.1"/><mass value="1.0"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.001"/></inertial>
    <collision><origin xyz="0 0 0.1" rpy="0.3 0 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry></collision>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="l3"/><child link="tool"/><origin xyz="0 0 0.2"/>
  </joint>
  <link name="tool"/>
</robot>
"""


@pytest.fixture
def synthetic(tmp_path):
    (tmp_path / "meshes").mkdir()
    mesh = write_mesh(tmp_path / "meshes" / "blob.stl")
    file = tmp_path / "synthetic.urdf"
    file.write_text(SYNTHETIC)
    return file, mesh


def test_synthetic_robot_agrees_with_pinocchio(synthetic):
    file, _ = synthetic
    arm = load_urdf(file, tip="tool", base="world")
    assert arm.joint_names == ("j1", "j2", "j3")
    assert arm.joint_types == ("revolute", "revolute", "prismatic")
    assert arm.lower[0] == -np.inf and arm.upper[0] == np.inf  # continuous
    assert arm.lower.tolist()[1:] == [-2.0, 0.0] and arm.upper.tolist()[1:] == [2.0, 0.3]
    assert arm.effort.tolist() == [50.0, 40.0, 100.0] and arm.velocity.tolist() == [3.0, 2.5, 0.5]
    assert arm.locked_joints == ("side",)
    assert arm.group_links == (("l1", "l1b"), ("l2", "side_link"), ("l3", "tool"))
    worst = worst_torque_error(arm, pinocchio_chain(file, arm))
    assert worst < TOL
    assert len(arm.base_bodies) == 1  # the base's box is fixed to the world, not in the chain


def test_synthetic_polytopes_contain_their_primitives(synthetic):
    file, mesh = synthetic
    arm = load_urdf(file, tip="tool", base="world", max_vertices=40)
    placements = {}  # collision element frames in the group frames, from the file above

    def h(xyz=(0, 0, 0), rpy=(0, 0, 0)):
        x = np.eye(4)
        x[:3, :3] = pin.rpy.rpyToMatrix(np.array(rpy, dtype=float))
        x[:3, 3] = xyz
        return x

    l1b = h((0, 0.05, 0.4), (0.2, 0.1, -0.4))
    placements[0] = [("cylinder", h((0, 0, 0.2)), (0.05, 0.4)), ("sphere", l1b, 0.06)]
    placements[1] = [("mesh", h((0.2, 0, 0), (0, 0.2, 0.1)), None), ("box", h((0.4, 0, 0)), (0.05, 0.08, 0.1))]
    placements[2] = [("cylinder", h((0, 0, 0.1), (0.3, 0, 0)), (0.02, 0.2))]
    for g, expected in placements.items():
        infos = arm.bodies_info[g]
        assert [i.kind for i in infos] == [e[0] for e in expected]
        for body, info, (kind, x, dims) in zip(arm.bodies[g], infos, expected):
            if kind == "sphere":
                # an exact sphere: centre and radius of the file, seed at the centre, inflation 0
                assert body["type"] == "sphere" and info.method == "exact sphere"
                assert np.allclose(body["centre"], x[:3, 3], rtol=0, atol=1e-15) and body["radius"] == dims
                assert np.array_equal(body["seed"], body["centre"]) and info.inflation == 0.0 and info.vertices == 0
                continue
            if kind == "cylinder":
                # an exact cylinder along the element's z axis, seed at the centre, inflation 0
                r, length = dims
                assert body["type"] == "cylinder" and info.method == "exact cylinder"
                assert np.allclose(body["centre"], x[:3, 3], rtol=0, atol=1e-15)
                assert np.allclose(body["axis"], x[:3, 2], rtol=0, atol=1e-15)
                assert body["half_length"] == length / 2 and body["radius"] == r
                assert np.array_equal(body["seed"], body["centre"]) and info.inflation == 0.0 and info.vertices == 0
                continue
            assert body["type"] == "polytope"
            vertices, seed = body["vertices"], body["seed"]
            assert len(vertices) <= 40
            if kind == "box":
                p = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * np.array(dims) / 2
                assert info.inflation == 0.0 and info.method == "exact"
                exact_inflation = 0.0
            else:
                p = np.asarray(mesh.vertices) * [2.0, 1.0, 1.0]
                exact_inflation = None
            world = p @ x[:3, :3].T + x[:3, 3]
            hull = ConvexHull(vertices)
            slack = world @ hull.equations[:, :3].T + hull.equations[:, 3]
            assert slack.max() <= 1e-12, (kind, slack.max())  # contained
            if exact_inflation is not None:
                assert info.inflation == pytest.approx(exact_inflation, abs=1e-12)
            assert 0.0 <= info.inflation < 0.025
            # the seed is strictly inside
            assert np.all(hull.equations[:, :3] @ seed + hull.equations[:, 3] < 0)
    assert arm.max_inflation == max(i.inflation for g in arm.bodies_info for i in g)
    summary = arm.collision_summary()
    assert summary["max_inflation"] == arm.max_inflation and len(summary["bodies"]) == 5


def test_fixed_joint_on_the_chain_is_folded_into_the_next_placement(synthetic):
    file, _ = synthetic
    arm = load_urdf(file, tip="tool", base="base")  # base below the world mount
    x = arm.placements[1]  # j2 in l1's frame: l1 -> l1b (fixed) -> j2
    fixed = np.eye(4)
    fixed[:3, :3] = pin.rpy.rpyToMatrix(np.array([0.2, 0.1, -0.4]))
    fixed[:3, 3] = (0, 0.05, 0.4)
    j2 = np.eye(4)
    j2[:3, :3] = pin.rpy.rpyToMatrix(np.array([0.5, 0.0, 0.0]))
    j2[:3, 3] = (0, 0, 0.05)
    assert np.allclose(x, fixed @ j2, atol=1e-15)


# --------------------------------------------------------------------------------------------
# Bad input: one clear error each


def expect_error(file, fragment, element=None, **kwargs):
    kwargs.setdefault("tip", "tool")
    with pytest.raises(UrdfError) as info:
        load_urdf(file, **kwargs)
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith(str(file)), text
    assert fragment in text, text
    if element is not None:
        assert element in info.value.element, text
    return text


def test_entity_declarations_are_refused_before_parsing(tmp_path):
    laughs = """<?xml version="1.0"?>
<!DOCTYPE robot [ <!ENTITY a "aaaaaaaaaa"> <!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;"> ]>
<robot name="&b;"><link name="tool"/></robot>
"""
    file = tmp_path / "laughs.urdf"
    file.write_text(laughs)
    expect_error(file, "document type or entity declaration", "line 2")
    external = tmp_path / "external.urdf"
    external.write_text('<?xml version="1.0"?>\n<!DOCTYPE robot SYSTEM "file:///etc/passwd">\n<robot name="x"/>')
    expect_error(external, "refused", "line 2")
    utf16 = tmp_path / "utf16.urdf"
    utf16.write_bytes(laughs.replace('version="1.0"', 'version="1.0" encoding="UTF-16"').encode("utf-16"))
    expect_error(utf16, "entity declaration")


def test_malformed_urdf(tmp_path, synthetic):
    file = tmp_path / "bad.urdf"
    file.write_text('<?xml version="1.0"?>\n<robot name="x">\n  <link name="tool">\n</robot>\n')
    expect_error(file, "malformed XML", "line")
    file.write_text('<robot name="x"><link name="a"/><joint name="j" type="revolute"><parent link="a"/>'
                    '<child link="tool"/></joint></robot>')
    expect_error(file, "child link 'tool' is not defined", "<joint name='j'>")
    file.write_text('<robot name="x"><link name="a"/><link name="tool"/><joint name="j" type="revolute">'
                    '<parent link="a"/></joint></robot>')
    expect_error(file, "cannot parse", "<joint name='j'>")
    file.write_text('<robot name="x"><link name="a"><collision><geometry><box size="1 x 1"/></geometry>'
                    '</collision></link></robot>')
    expect_error(file, "cannot parse", "<link name='a'>")
    file.write_text('<urdf/>')
    expect_error(file, "root element must be <robot>")
    expect_error(tmp_path / "nothing.urdf", "file not found", "<file>")


def test_unknown_tip_and_base(synthetic):
    file, _ = synthetic
    expect_error(file, "unknown tip link 'hand'", "<robot>", tip="hand")
    expect_error(file, "unknown base link 'floor'", "<robot>", base="floor")
    expect_error(file, "is not below base link", "<robot>", tip="l1", base="l2")


@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_unsupported_joint_types_on_the_chain(synthetic, kind):
    file, _ = synthetic
    file.write_text(SYNTHETIC.replace('name="j2" type="revolute"', f'name="j2" type="{kind}"'))
    expect_error(file, f"joint type '{kind}'", "<joint name='j2'>")
    file.write_text(SYNTHETIC.replace('name="j2" type="revolute"', 'name="j2" type="spherical"'))
    expect_error(file, "unknown joint type 'spherical'", "<joint name='j2'>")


def test_mesh_paths(tmp_path, synthetic):
    file, _ = synthetic
    outside = tmp_path.parent / f"{tmp_path.name}_outside.stl"
    write_mesh(outside)
    for name in (f"../{outside.name}", str(outside), f"file://{outside}"):
        file.write_text(SYNTHETIC.replace("meshes/blob.stl", name))
        expect_error(file, "leaves the robot's folder", "<link name='l2'>")
    os.symlink(outside, tmp_path / "meshes" / "link.stl")
    file.write_text(SYNTHETIC.replace("meshes/blob.stl", "meshes/link.stl"))
    expect_error(file, "leaves the robot's folder")
    file.write_text(SYNTHETIC.replace("meshes/blob.stl", "meshes/none.stl"))
    expect_error(file, "mesh file 'meshes/none.stl' not found", "<link name='l2'>")
    # package:// resolves against the package dirs, and may not climb out of the package
    package = tmp_path / "pkgs" / "mypkg"
    (package / "meshes").mkdir(parents=True)
    write_mesh(package / "meshes" / "blob.stl")
    file.write_text(SYNTHETIC.replace("meshes/blob.stl", "package://mypkg/meshes/blob.stl"))
    assert load_urdf(file, tip="tool", package_dirs=[tmp_path / "pkgs"]).dof == 3
    assert load_urdf(file, tip="tool", package_dirs=[package]).dof == 3
    expect_error(file, "package 'mypkg'", package_dirs=[tmp_path / "elsewhere"])
    file.write_text(SYNTHETIC.replace("meshes/blob.stl", "package://mypkg/../../synthetic.urdf"))
    expect_error(file, "leaves the robot's folder", package_dirs=[tmp_path / "pkgs"])
    file.write_text(SYNTHETIC.replace("meshes/blob.stl", "http://example.invalid/blob.stl"))
    expect_error(file, "unsupported URI scheme")


def test_xml_mesh_with_entities_is_refused(synthetic):
    file, _ = synthetic
    dae = file.parent / "meshes" / "evil.dae"
    dae.write_text('<?xml version="1.0"?>\n<!DOCTYPE c [<!ENTITY x SYSTEM "file:///etc/passwd">]>\n<COLLADA>&x;</COLLADA>')
    file.write_text(SYNTHETIC.replace("meshes/blob.stl", "meshes/evil.dae"))
    expect_error(file, "entity declaration", "<link name='l2'>")
