"""MoveIt planning scenes (growpath.problem.moveit): a bookshelf in MotionBenchMaker's list form and
a table with cans in the ROS message's mapping form become the obstacles they describe (boxes,
cylinders [height, radius], spheres, a cone as a circumscribing pyramid, a mesh), the scene
written by ``growpath export --scene`` reads back to the same obstacles, and bad scenes get one
line and exit 2."""

import json
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from growpath.problem import ProblemError, load_problem
from growpath.urdf import _rpy

from panda_problem import panda_problem

PANDA = panda_problem()

BOOKSHELF = textwrap.dedent("""\
    name: bookshelf
    robot_model_name: panda
    world:
      collision_objects:
        - header: {frame_id: panda_link0}
          id: shelf
          primitives:
            - {type: box, dimensions: [0.3, 0.8, 0.02]}
            - {type: box, dimensions: [0.3, 0.8, 0.02]}
            - {type: box, dimensions: [0.3, 0.02, 0.6]}
          primitive_poses:
            - {position: [0.7, 0.0, 0.3], orientation: [0, 0, 0, 1]}
            - {position: [0.7, 0.0, 0.6], orientation: [0, 0, 0, 1]}
            - {position: [0.7, 0.41, 0.3], orientation: [0, 0, 0.3826834323650898, 0.9238795325112867]}
        - header: {frame_id: panda_link0}
          id: book
          pose: {position: [0.7, -0.2, 0.31], orientation: [0, 0, 0, 1]}
          primitives:
            - {type: box, dimensions: [0.2, 0.03, 0.25]}
          primitive_poses:
            - {position: [0.0, 0.0, 0.125], orientation: [0, 0, 0.7071067811865476, 0.7071067811865476]}
    """)

TABLE_WITH_CANS = textwrap.dedent("""\
    name: table with cans
    world:
      collision_objects:
        - header:
            frame_id: panda_link0
          id: table
          pose:
            position: {x: 0.5, y: 0.0, z: -0.05}
            orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
          primitives:
            - type: 1
              dimensions: [0.8, 1.2, 0.1]
          primitive_poses:
            - position: {x: 0.0, y: 0.0, z: 0.0}
              orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
        - header: {frame_id: panda_link0}
          id: can
          primitives:
            - {type: 3, dimensions: [0.12, 0.033]}
            - {type: 3, dimensions: [0.12, 0.033]}
            - {type: 4, dimensions: [0.1, 0.04]}
            - {type: 2, dimensions: [0.05]}
          primitive_poses:
            - {position: [0.5, 0.3, 0.06], orientation: [0, 0, 0, 1]}
            - {position: [0.5, -0.3, 0.1], orientation: [0.7071067811865476, 0, 0, 0.7071067811865476]}
            - {position: [0.3, -0.4, 0.05], orientation: [0, 0, 0, 1]}
            - {position: [0.3, 0.4, 0.5], orientation: [0, 0, 0, 1]}
        - header: {frame_id: panda_link0}
          id: wedge
          meshes:
            - vertices: [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]]
              triangles: [{vertex_indices: [0, 2, 1]}, {vertex_indices: [0, 1, 3]}, {vertex_indices: [0, 3, 2]}, {vertex_indices: [1, 2, 3]}]
          mesh_poses:
            - {position: [0.2, 0.6, 0.0], orientation: [0, 0, 0, 1]}
    """)


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GROWPATH_CACHE_DIR", str(tmp_path / "cache"))


def scene_problem(folder, scene_text, scene_key="", name="cell.scene.yaml"):
    (folder / name).write_text(scene_text)
    path = folder / "problem.toml"
    path.write_text(PANDA + f'[scene]\nmoveit = "{name}"\n{scene_key}')
    return path


def rotation_xyzw(x, y, z, w):
    from growpath.problem.mesh import quaternion_matrix

    return quaternion_matrix(w, x, y, z)


def test_bookshelf(tmp_path):
    problem = load_problem(scene_problem(tmp_path, BOOKSHELF))
    by_name = {o.name: o for o in problem.obstacles}
    assert list(by_name) == ["shelf", "shelf/1", "shelf/2", "book"]
    board, side = by_name["shelf"], by_name["shelf/2"]
    assert board.kind == "box" and board.size.tolist() == [0.3, 0.8, 0.02] and board.centre.tolist() == [0.7, 0.0, 0.3]
    yaw = rotation_xyzw(0, 0, 0.3826834323650898, 0.9238795325112867)
    assert np.allclose(side.pose[:3, :3], yaw, atol=1e-12) and np.allclose(side.rpy, [0, 0, math.pi / 4], atol=1e-12)
    # the book: the primitive's pose in the object's pose, turned by 90 degrees about z
    book = by_name["book"]
    assert np.allclose(book.centre, [0.7, -0.2, 0.435], atol=1e-15)
    assert np.allclose(book.pose[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)


def test_table_with_cans(tmp_path):
    problem = load_problem(scene_problem(tmp_path, TABLE_WITH_CANS))
    by_name = {o.name: o for o in problem.obstacles}
    assert list(by_name) == ["table", "can", "can/1", "can/2", "can/3", "wedge"]
    table = by_name["table"]
    assert table.kind == "box" and np.allclose(table.centre, [0.5, 0.0, -0.05], atol=1e-15)
    upright, lying = by_name["can"], by_name["can/1"]
    assert upright.kind == "cylinder" and upright.parameters["half_length"] == 0.06 and upright.parameters["radius"] == 0.033
    assert np.allclose(upright.parameters["axis"], [0, 0, 1]) and np.allclose(lying.parameters["axis"], [0, -1, 0], atol=1e-12)
    cone = by_name["can/2"]
    assert cone.kind == "polytope" and cone.approximation["method"] == "circumscribed 32-gon pyramid"
    # the pyramid contains the cone (its base circle and tip: the cone is their hull)
    from scipy.spatial import ConvexHull

    angles = np.linspace(0, 2 * np.pi, 720)
    circle = np.column_stack([0.04 * np.cos(angles), 0.04 * np.sin(angles), np.zeros_like(angles)]) + [0.3, -0.4, 0.0]
    faces = ConvexHull(cone.base_vertices).equations
    cone_points = np.vstack([circle, [[0.3, -0.4, 0.1]]])
    assert np.all(cone_points @ faces[:, :3].T + faces[:, 3] <= 1e-12)
    hull_vertices = cone.base_vertices
    assert np.isclose(hull_vertices[:, 2].min(), 0.0) and np.isclose(hull_vertices[:, 2].max(), 0.1)
    outer = np.linalg.norm(hull_vertices[:-1, :2] - [0.3, -0.4], axis=1)
    assert np.allclose(outer, 0.04 / math.cos(math.pi / 32))
    assert np.isclose(cone.approximation["outside"], 0.04 / math.cos(math.pi / 32) - 0.04)
    assert by_name["can/3"].kind == "sphere" and by_name["can/3"].parameters["radius"] == 0.05
    wedge = by_name["wedge"]
    assert wedge.kind == "polytope" and wedge.approximation["method"] == "convex hull"
    assert sorted(map(tuple, np.round(wedge.base_vertices, 12))) == [
        (0.2, 0.6, 0.0), (0.2, 0.6, 0.1), (0.2, 0.7, 0.0), (0.3, 0.6, 0.0)]


def _same_obstacles(a, b):
    assert [o.name for o in a] == [o.name for o in b]
    for x, y in zip(a, b):
        assert x.kind == y.kind, x.name
        if x.kind == "box":
            assert np.allclose(x.size, y.size, atol=1e-12) and np.allclose(x.pose, y.pose, atol=1e-12), x.name
        elif x.kind == "polytope":
            assert sorted(map(tuple, np.round(x.base_vertices, 9))) == sorted(map(tuple, np.round(y.base_vertices, 9))), x.name
        else:
            for key, value in x.parameters.items():
                assert np.allclose(value, y.parameters[key], atol=1e-12), (x.name, key)


def test_round_trip_through_export(tmp_path):
    """scene -> problem -> results.json -> growpath export --scene -> scene -> the same obstacles."""
    problem = load_problem(scene_problem(tmp_path, TABLE_WITH_CANS))
    results = tmp_path / "results.json"
    results.write_text(json.dumps({"robot": {"name": "panda", "base": "panda_link0"}, "problem": problem.to_dict(), "paths": []}))
    out = tmp_path / "again"
    out.mkdir()
    run = subprocess.run([sys.executable, "-m", "growpath.cli", "export", str(results), "--scene", str(out / "cell.scene.yaml")],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    import yaml

    document = yaml.safe_load((out / "cell.scene.yaml").read_text())
    objects = document["world"]["collision_objects"]
    # the cone left as a mesh, so the sphere after it is an object of its own (read back first,
    # a primitive would take the cone's name can/2)
    assert [o["id"] for o in objects] == ["table", "can", "can/3", "wedge"]
    assert [len(o.get("primitives", [])) for o in objects] == [1, 2, 1, 0] and len(objects[1]["meshes"]) == 1
    assert objects[1]["primitives"][0] == {"type": "cylinder", "dimensions": [0.12, 0.033]}
    assert {o["header"]["frame_id"] for o in objects} == {"panda_link0"} and document["robot_model_name"] == "panda"
    (out / "problem.toml").write_text(PANDA + '[scene]\nmoveit = "cell.scene.yaml"\n')
    again = load_problem(out / "problem.toml")
    _same_obstacles(problem.obstacles, again.obstacles)
    # a scene path that cannot be written: one line, exit 2, and no trajectory files either
    run = subprocess.run([sys.executable, "-m", "growpath.cli", "export", str(results), "--scene", str(tmp_path / "no" / "x.yaml"),
                          "--rate", "100", "--out", str(tmp_path / "trajectory")], capture_output=True, text=True)
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and "--scene" in run.stderr, run.stderr
    assert not (tmp_path / "trajectory").exists()


def test_export_of_capsules_and_boxes(tmp_path):
    """A capsule leaves as a cylinder and two spheres (its exact union); rotated boxes keep their pose."""
    from growpath.problem.moveit import scene_yaml

    import yaml

    text = scene_yaml([
        {"name": "pipe", "capsule": {"a": [0.0, 0.0, 0.0], "b": [0.0, 0.3, 0.4], "radius": 0.05}},
        {"name": "crate", "box": {"centre": [0.5, 0.1, 0.2], "size": [0.1, 0.2, 0.3], "rpy": [0.3, -0.2, 1.1]}},
    ], "panda_link0")
    pipe, crate = yaml.safe_load(text)["world"]["collision_objects"]
    assert [p["type"] for p in pipe["primitives"]] == ["cylinder", "sphere", "sphere"]
    assert np.allclose(pipe["primitives"][0]["dimensions"], [0.5, 0.05])
    axis = rotation_xyzw(*pipe["primitive_poses"][0]["orientation"])[:, 2]
    assert np.allclose(axis, [0, 0.6, 0.8]) and np.allclose(pipe["primitive_poses"][0]["position"], [0, 0.15, 0.2])
    assert np.allclose(rotation_xyzw(*crate["primitive_poses"][0]["orientation"]), _rpy(0.3, -0.2, 1.1), atol=1e-12)


BAD = [
    ("world: {collision_objects: [{id: a, header: {frame_id: panda_hand}, primitives: [{type: box, dimensions: [1, 1, 1]}], "
     "primitive_poses: [{position: [2, 0, 0], orientation: [0, 0, 0, 1]}]}]}", "unknown frame 'panda_hand'"),
    ("world: {collision_objects: [{id: a, primitives: [{type: box, dimensions: [1, 1]}], primitive_poses: [{}]}]}",
     "primitives[0].dimensions: must have 3 numbers"),
    ("world: {collision_objects: [{id: a, primitives: [{type: 7, dimensions: [1]}], primitive_poses: [{}]}]}",
     "must be box, sphere, cylinder or cone"),
    ("world: {collision_objects: [{id: a, primitives: [{type: sphere, dimensions: [0.1]}], primitive_poses: []}]}",
     "must have one pose per entry of primitives"),
    ("world: {collision_objects: [{id: a, primitives: [{type: sphere, dimensions: [-0.1]}], primitive_poses: [{}]}]}",
     "must be positive"),
    ("world: {collision_objects: [{id: a, planes: [{coef: [0, 0, 1, 0]}], plane_poses: [{}]}]}", "planes"),
    ("world: {collision_objects: [{id: a, primitives: [{type: sphere, dimensions: [0.1]}], "
     "primitive_poses: [{position: [2, 0, 0], orientation: [0, 0, 0, 0]}]}]}", "quaternion must not be zero"),
    ("world: {collision_objects: [{id: a, meshes: [{vertices: [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "
     "triangles: [[0, 1, 2]]}], mesh_poses: [{}]}]}", "empty"),
    ("world: {collision_objects: [{id: a, primitives: [{type: sphere, dimensions: [0.1]}], primitive_poses: [{}]}, "
     "{id: a, primitives: [{type: sphere, dimensions: [0.1]}], primitive_poses: [{}]}]}", "duplicate object name 'a'"),
    ("world: {collision_objects: [{id: a, primitives: [{type: sphere, dimensions: [0.1]}], primitive_poses: [{}], "
     "operation: 1}]}", "only ADD"),
    ("world: {collision_objects: [{id: a, primitives: [", "invalid YAML"),
]


@pytest.mark.parametrize("scene, fragment", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_bad_scenes(tmp_path, scene, fragment):
    with pytest.raises(ProblemError) as caught:
        load_problem(scene_problem(tmp_path, scene))
    message = str(caught.value)
    assert caught.value.field == "scene.moveit" and fragment in message and "\n" not in message, message


def test_bad_scene_on_the_command_line_and_outside_the_folder(tmp_path):
    cell = tmp_path / "cell"
    cell.mkdir()
    (tmp_path / "outside.yaml").write_text(BOOKSHELF)
    problem = scene_problem(cell, BOOKSHELF)
    problem.write_text(PANDA + '[scene]\nmoveit = "../outside.yaml"\n')
    run = subprocess.run([sys.executable, "-m", "growpath.cli", "solve", str(problem)], capture_output=True, text=True)
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and "leaves the problem file's folder" in run.stderr, run.stderr
    problem.write_text(PANDA + '[scene]\nmoveit = "cell.scene.yaml"\nbase_frame = "world"\n')
    scene = BOOKSHELF.replace("frame_id: panda_link0", "frame_id: /world", 1).replace("frame_id: panda_link0", "frame_id: world")
    (cell / "cell.scene.yaml").write_text(scene)
    assert [o.name for o in load_problem(problem).obstacles] == ["shelf", "shelf/1", "shelf/2", "book"]


def test_box_orientations_round_trip_through_rpy():
    """A box's orientation (quaternion) becomes rpy whose R = Rz Ry Rx is the same rotation,
    also at the gimbal lock (pitch +-90 degrees)."""
    from growpath.problem.moveit import _matrix_rpy, _quaternion_xyzw

    rng = np.random.default_rng(3)
    rotations = [rotation_xyzw(*q) for q in rng.normal(size=(50, 4))]
    rotations += [_rpy(0.4, math.pi / 2, -0.3), _rpy(-1.0, -math.pi / 2, 0.7)]
    for r in rotations:
        assert np.allclose(_rpy(*_matrix_rpy(r)), r, atol=1e-12)
        assert np.allclose(rotation_xyzw(*_quaternion_xyzw(r)), r, atol=1e-12)


def test_builtin_robot_scene_export_names_the_world_frame(tmp_path):
    """A built-in robot's obstacles leave in frame_id "world" (not empty), which reads back."""
    import importlib.resources

    from growpath.problem import paper_example

    problem = paper_example()
    results = tmp_path / "results.json"
    results.write_text(json.dumps({"robot": {"name": problem.robot}, "problem": problem.to_dict(), "paths": []}))
    run = subprocess.run([sys.executable, "-m", "growpath.cli", "export", str(results), "--scene", str(tmp_path / "cell.scene.yaml")],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    import yaml

    objects = yaml.safe_load((tmp_path / "cell.scene.yaml").read_text())["world"]["collision_objects"]
    assert len(objects) == 2 and {o["header"]["frame_id"] for o in objects} == {"world"}
    # the paper's problem up to its obstacles, then the scene (the automatic search: no seeds)
    text = (importlib.resources.files("growpath") / "problems" / "park1997.toml").read_text()
    (tmp_path / "problem.toml").write_text(text[:text.index("[[obstacles]]")] + '[scene]\nmoveit = "cell.scene.yaml"\n')
    again = load_problem(tmp_path / "problem.toml")
    _same_obstacles(problem.obstacles, again.obstacles)


def l_prism(a=0.3, h=0.3, t=0.06, w=0.3):
    """An L-shaped prism (closed, non-convex) as shape_msgs/Mesh vertices and triangles."""
    outline = [(0, 0), (a, 0), (a, h), (a - t, h), (a - t, t), (0, t)]
    vertices = [[x, y, z] for z in (0.0, w) for x, y in outline]
    cap = [(0, 1, 4), (1, 2, 3), (1, 3, 4), (0, 4, 5)]  # the L in two rectangles, counter-clockwise
    triangles = [[i, k, j] for i, j, k in cap] + [[i + 6, j + 6, k + 6] for i, j, k in cap]
    for i in range(6):
        j = (i + 1) % 6
        triangles += [[i, j, j + 6], [i, j + 6, i + 6]]
    return vertices, triangles


def test_scene_mesh_threshold(tmp_path, threshold=0.2):
    """The scene's non-convex mesh is split by CoACD with [scene] mesh_threshold (not the default)."""
    vertices, triangles = l_prism()
    scene = {"world": {"collision_objects": [{"header": {"frame_id": "panda_link0"}, "id": "bracket",
                                              "meshes": [{"vertices": vertices, "triangles": triangles}],
                                              "mesh_poses": [{"position": [0.4, -0.5, 0.0], "orientation": [0, 0, 0, 1]}]}]}}
    problem = load_problem(scene_problem(tmp_path, json.dumps(scene), f"mesh_threshold = {threshold}\n"))
    pieces = [o for o in problem.obstacles if o.name.startswith("bracket")]
    assert len(pieces) >= 2 and pieces[0].approximation["method"] == "CoACD threshold 0.2"
    cached = list((tmp_path / "cache").glob("mesh-*.npz"))
    assert len(cached) == 1  # one decomposition, keyed by the threshold too (growpath.problem.mesh)
    print(f"threshold {threshold}: {len(pieces)} pieces, deviation {max(p.approximation['deviation'] for p in pieces):.2e} m")


@pytest.mark.parametrize("value, fragment", [("0.0", "must be a positive number"), ("1.5", "must be in (0, 1]"), ('"fine"', "must be a number")])
def test_bad_scene_mesh_threshold(tmp_path, value, fragment):
    path = scene_problem(tmp_path, BOOKSHELF, f"mesh_threshold = {value}\n")
    with pytest.raises(ProblemError) as caught:
        load_problem(path)
    assert caught.value.field == "scene.mesh_threshold" and fragment in str(caught.value), str(caught.value)
    if value != "1.5":
        return
    run = subprocess.run([sys.executable, "-m", "growpath.cli", "solve", str(path)], capture_output=True, text=True)
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and "scene.mesh_threshold" in run.stderr, run.stderr


# --------------------------------------------------------------------------------------------
# Scene frames: the SRDF's virtual joint's parent frame and the URDF's root link


def panda_copy(folder, stand=None):
    """example-robot-data's Panda URDF in ``folder`` and the [robot] keys to read it; with
    ``stand`` (xyz) a root link 'stand' above panda_link0, joined by a fixed joint at ``stand``."""
    from growpath.urdf import package_data_dir

    erd = package_data_dir("example-robot-data")
    text = open(f"{erd}/robots/panda_description/urdf/panda.urdf").read()
    if stand is not None:
        text = text.replace("</robot>", f"""<link name="stand"/><joint name="stand_joint" type="fixed">
            <parent link="stand"/><child link="panda_link0"/><origin xyz="{' '.join(map(str, stand))}" rpy="0 0 0"/>
            </joint></robot>""")
    (folder / "panda.urdf").write_text(text)
    return PANDA.replace('urdf_package = "example-robot-data"\nurdf = "robots/panda_description/urdf/panda.urdf"',
                         f'urdf = "panda.urdf"\npackage_dirs = ["{erd}"]')


def srdf_with(folder, virtual_joint=""):
    """example-robot-data's panda.srdf (which has no virtual joint) with ``virtual_joint`` added."""
    from growpath.urdf import package_data_dir

    erd = package_data_dir("example-robot-data")
    text = open(f"{erd}/robots/panda_description/srdf/panda.srdf").read()
    (folder / "panda.srdf").write_text(text.replace("</robot>", f"{virtual_joint}\n</robot>"))
    return 'srdf = "panda.srdf"\n'


MOVEIT_VIRTUAL_JOINT = '<virtual_joint name="virtual_joint" type="fixed" parent_frame="world" child_link="{child}"/>'


def test_example_robot_data_panda_srdf_has_no_virtual_joint():
    from growpath.problem.moveit import read_srdf_virtual_joints
    from growpath.urdf import package_data_dir

    erd = package_data_dir("example-robot-data")
    assert read_srdf_virtual_joints(f"{erd}/robots/panda_description/srdf/panda.srdf") == []


def with_robot(problem_text, robot_keys):
    return problem_text.replace("[motion]", f"{robot_keys}[motion]", 1)


def test_scene_in_the_virtual_joints_parent_frame(tmp_path):
    """MoveIt's Panda configuration: a virtual joint world -> panda_link0 (fixed, no transform):
    a scene in 'world' reads as it is, the same obstacles as in panda_link0, no base_frame."""
    text = with_robot(panda_copy(tmp_path), srdf_with(tmp_path, MOVEIT_VIRTUAL_JOINT.format(child="panda_link0")))
    problem = scene_problem(tmp_path, BOOKSHELF.replace("frame_id: panda_link0", "frame_id: world"))
    problem.write_text(text + '[scene]\nmoveit = "cell.scene.yaml"\n')
    in_world = load_problem(problem).obstacles
    (tmp_path / "cell.scene.yaml").write_text(BOOKSHELF)
    _same_obstacles(load_problem(problem).obstacles, in_world)
    assert [o.name for o in in_world] == ["shelf", "shelf/1", "shelf/2", "book"]


def test_scene_in_the_root_link_and_the_virtual_joint_above_the_base(tmp_path):
    """A root link 'stand' 0.5 m below panda_link0 (the base): a scene in 'stand' and one in the
    parent frame 'world' of a virtual joint to 'stand' both place the shelf 0.5 m lower in the
    base frame; without the virtual joint 'world' is refused."""
    text = panda_copy(tmp_path, stand=(0.1, -0.2, 0.5))
    lifted = BOOKSHELF.replace("[0.7, 0.0, 0.3]", "[0.8, -0.2, 0.8]").replace("[0.7, 0.0, 0.6]", "[0.8, -0.2, 1.1]")
    lifted = lifted.replace("[0.7, 0.41, 0.3]", "[0.8, 0.21, 0.8]").replace("[0.7, -0.2, 0.31]", "[0.8, -0.4, 0.81]")
    problem = scene_problem(tmp_path, BOOKSHELF)
    expected = load_problem(problem).obstacles  # BOOKSHELF in panda_link0, the base frame
    for frame, srdf in (("stand", ""), ("world", srdf_with(tmp_path, MOVEIT_VIRTUAL_JOINT.format(child="stand")))):
        (tmp_path / "cell.scene.yaml").write_text(lifted.replace("frame_id: panda_link0", f"frame_id: {frame}"))
        problem.write_text(with_robot(text, srdf) + '[scene]\nmoveit = "cell.scene.yaml"\n')
        _same_obstacles(load_problem(problem).obstacles, expected)
    problem.write_text(with_robot(text, srdf_with(tmp_path)) + '[scene]\nmoveit = "cell.scene.yaml"\n')
    with pytest.raises(ProblemError, match="unknown frame 'world'"):
        load_problem(problem)


def test_other_scene_frames_are_refused_naming_the_frame_and_those_accepted(tmp_path):
    text = with_robot(panda_copy(tmp_path), srdf_with(tmp_path, MOVEIT_VIRTUAL_JOINT.format(child="panda_link0")))
    problem = scene_problem(tmp_path, BOOKSHELF.replace("frame_id: panda_link0", "frame_id: table_top"))
    problem.write_text(text + '[scene]\nmoveit = "cell.scene.yaml"\n')
    with pytest.raises(ProblemError) as caught:
        load_problem(problem)
    message = str(caught.value)
    assert caught.value.value == "table_top" and message.endswith("(got 'table_top')"), message
    assert "unknown frame 'table_top' (frames accepted: 'panda_link0', 'world'," in message, message
    run = subprocess.run([sys.executable, "-m", "growpath.cli", "solve", str(problem)], capture_output=True, text=True)
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and "(got 'table_top')" in run.stderr, run.stderr
    assert "Traceback" not in run.stderr


def test_ur5_scene_in_its_urdf_root_world(tmp_path):
    """example-robot-data's UR5 URDF has the root link 'world' above base_link (a fixed joint
    at the identity) and an SRDF without a virtual joint: a scene in 'world' reads as it is."""
    import os

    cell = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "benchmarks", "cells", "ur5_wall.toml")
    text = open(cell).read()
    head = text[:text.index("[[obstacles]]")]
    wall = BOOKSHELF.replace("frame_id: panda_link0", "frame_id: world")
    (tmp_path / "cell.scene.yaml").write_text(wall)
    (tmp_path / "problem.toml").write_text(head + '[scene]\nmoveit = "cell.scene.yaml"\n')
    in_world = load_problem(tmp_path / "problem.toml").obstacles
    (tmp_path / "cell.scene.yaml").write_text(BOOKSHELF.replace("frame_id: panda_link0", "frame_id: base_link"))
    _same_obstacles(load_problem(tmp_path / "problem.toml").obstacles, in_world)


def test_a_floating_virtual_joint_does_not_place_the_robot(tmp_path):
    """A floating virtual joint's placement is the robot's state, which the SRDF does not give:
    its parent frame is refused like any other."""
    floating = MOVEIT_VIRTUAL_JOINT.format(child="panda_link0").replace('type="fixed"', 'type="floating"')
    text = with_robot(panda_copy(tmp_path), srdf_with(tmp_path, floating))
    problem = scene_problem(tmp_path, BOOKSHELF.replace("frame_id: panda_link0", "frame_id: world"))
    problem.write_text(text + '[scene]\nmoveit = "cell.scene.yaml"\n')
    with pytest.raises(ProblemError, match=r"unknown frame 'world' \(frames accepted: 'panda_link0', or empty"):
        load_problem(problem)
