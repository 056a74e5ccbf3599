"""Mesh obstacles (growpath.problem.mesh): a convex mesh is its hull, a non-convex one (an
L-shaped bracket) is split by CoACD into pieces that cover it to the reported deviation, the
decomposition is cached by content hash, the paper's arm plans around the bracket with Coal's
BVH distance to the original mesh at 2 kHz >= the certified clearance - the deviation, and bad
meshes get one line and exit 2."""

import os
import subprocess
import sys
import textwrap

import coal
import numpy as np
import pytest
import trimesh

from growpath.problem import ProblemError, load_problem
from test_growth import coal_convex

PARK3R = textwrap.dedent("""\
    [robot]
    builtin = "park3r"
    [motion]
    time = 1.0
    [motion.start]
    position = [-1.3962634015954636, -0.7853981633974483, -0.7853981633974483]
    [motion.goal]
    position = [1.3962634015954636, 0.7853981633974483, 0.7853981633974483]
    [path]
    knot_intervals = 20
    samples = 100
    [limits]
    torque = [1000.0, 1000.0, 200.0]
    velocity = [12.0, 12.0, 12.0]
    jerk = [1000.0, 1000.0, 1000.0]
    """)


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("GROWPATH_CACHE_DIR", str(folder))
    return folder


def l_bracket(length=0.3, height=0.3, thickness=0.06, width=0.3):
    """An L-shaped bracket: the L (x, z) = (0, 0), (a, 0), (a, h), (a - t, h), (a - t, t), (0, t)
    extruded along y over [-w/2, w/2]; its caps are fans from the reflex corner (a - t, t)."""
    a, h, t = length, height, thickness
    outline = np.array([(0, 0), (a, 0), (a, h), (a - t, h), (a - t, t), (0, t)], dtype=float)
    n = len(outline)
    vertices = np.vstack([np.column_stack([outline[:, 0], np.full(n, y), outline[:, 1]]) for y in (-width / 2, width / 2)])
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, n + j), (i, n + j, n + i)]
    for b, c in ((5, 0), (0, 1), (1, 2), (2, 3)):  # fans around vertex 4 over the outline 5, 0, 1, 2, 3
        faces += [(4, c, b), (n + 4, n + b, n + c)]
    mesh = trimesh.Trimesh(vertices, np.array(faces), process=True)
    mesh.fix_normals()
    assert mesh.is_volume and not mesh.is_convex
    return mesh


def write_problem(folder, obstacles, extra=""):
    path = folder / "problem.toml"
    path.write_text(PARK3R + obstacles + extra)
    return path


BRACKET = """
[[obstacles]]
name = "bracket"
mesh = { file = "bracket.stl", pose = { position = [0.32, -0.55, -0.05], rpy = [0.0, 0.0, 0.3] } }
"""


def test_convex_mesh_is_its_hull(tmp_path):
    box = trimesh.creation.box([0.2, 0.1, 0.3])
    box.export(tmp_path / "box.obj")
    problem = load_problem(write_problem(tmp_path, """
[[obstacles]]
name = "crate"
mesh = { file = "box.obj", scale = [2.0, 1.0, 1.0], pose = { position = [0.5, 0.5, 0.1], quaternion = [0.0, 0.0, 0.0, 1.0] } }
"""))
    (crate,) = problem.obstacles
    assert crate.kind == "polytope" and crate.approximation["method"] == "convex hull"
    assert crate.approximation["deviation"] == 0.0 and crate.approximation["pieces"] == 1
    corners = np.array([[sx * 0.2, sy * 0.05, sz * 0.15] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    expected = corners * [1, -1, -1] + [0.5, 0.5, 0.1]  # rotated by pi about x
    assert sorted(map(tuple, np.round(crate.base_vertices, 12))) == sorted(map(tuple, np.round(expected, 12)))


def test_bracket_pieces_cover_the_mesh_and_are_cached(tmp_path, cache):
    mesh = l_bracket()
    mesh.export(tmp_path / "bracket.stl")
    problem = load_problem(write_problem(tmp_path, BRACKET))
    pieces = problem.obstacles
    assert len(pieces) >= 2 and [p.name for p in pieces][:2] == ["bracket", "bracket/1"]
    info = pieces[0].approximation
    assert info["pieces"] == len(pieces) and info["method"] == "CoACD threshold 0.05"
    print(f"bracket: {len(pieces)} pieces, deviation {info['deviation']:.2e} m, outside {info['outside']:.2e} m")
    assert 0.0 <= info["deviation"] < 0.005 and 0.0 <= info["outside"] < 0.01
    # Coal, independently: every point of the mesh surface is within the deviation (and the
    # samples' spacing) of some piece.
    pose = np.eye(4)
    c, s = np.cos(0.3), np.sin(0.3)
    pose[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    pose[:3, 3] = [0.32, -0.55, -0.05]
    placed = mesh.copy()
    placed.apply_transform(pose)
    points = np.vstack([placed.vertices, trimesh.sample.sample_surface(placed, 2000, seed=1)[0]])
    hulls = [coal_convex(p.base_vertices) for p in pieces]
    worst = 0.0
    for x in points:
        probe = coal.Sphere(1e-9)
        best = np.inf
        for hull in hulls:
            res = coal.DistanceResult()
            coal.distance(hull, coal.Transform3s(), probe, coal.Transform3s(np.eye(3), x), coal.DistanceRequest(), res)
            best = min(best, max(res.min_distance, 0.0))
        worst = max(worst, best)
    assert worst <= info["deviation"] + 2e-3, (worst, info["deviation"])
    from growpath.cli import _approximation_lines  # what `growpath solve` prints

    (line,) = _approximation_lines(problem)
    assert f"as {len(pieces)} convex piece(s) (CoACD threshold 0.05), deviation {1000 * info['deviation']:.3f} mm" in line
    files = list(cache.glob("mesh-*.npz"))
    assert len(files) == 1
    again = load_problem(write_problem(tmp_path, BRACKET))
    assert again == problem and list(cache.glob("mesh-*.npz")) == files


def _bvh(mesh):
    model = coal.BVHModelOBBRSS()
    model.beginModel(len(mesh.faces), len(mesh.vertices))
    model.addVertices(np.asarray(mesh.vertices, dtype=float))
    model.addTriangles(np.asarray(mesh.faces, dtype=np.int64))
    model.endModel()
    return model


def link_distances_to_mesh(samples, bvh, mesh_tf):
    """The smallest Coal distance of a park3r link box to the mesh at each joint vector."""
    from test_constraints import coal_tf, park3r_fk

    out = []
    for q in samples:
        nearest = np.inf
        for link, size, centre in park3r_fk(q):
            box_pose = link @ np.block([[np.eye(3), np.array(centre)[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]])
            res = coal.DistanceResult()
            coal.distance(coal.Box(np.array(size)), coal_tf(box_pose), bvh, mesh_tf, coal.DistanceRequest(), res)
            nearest = min(nearest, res.min_distance)
        out.append(nearest)
    return np.array(out)


def test_paper_arm_plans_around_the_bracket(tmp_path):
    """The paper's arm with a 1 cm clearance margin around the bracket (as CoACD pieces): on the
    2 kHz resampling, the distance of the link boxes to the original mesh (Coal BVH) is at least
    the certified clearance minus the reported deviation, and at the l + 1 samples (where the
    margin is a constraint) at least the margin minus the deviation."""
    from growpath.export import resample
    from growpath.planner import solve_seed
    from test_constraints import coal_tf

    mesh = l_bracket()
    mesh.export(tmp_path / "bracket.stl")
    problem = load_problem(write_problem(tmp_path, BRACKET, "[constraints]\nclearance = 0.01\n"))
    path = solve_seed(problem, tuple(0 for _ in problem.obstacles))
    assert path.converged and path.feasible, path.message
    assert path.certificate["certified"], path.certificate
    certified = path.certificate["min_clearance"]
    deviation = problem.obstacles[0].approximation["deviation"]
    pose = np.eye(4)
    c, s = np.cos(0.3), np.sin(0.3)
    pose[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    pose[:3, 3] = [0.32, -0.55, -0.05]
    bvh, mesh_tf = _bvh(mesh), coal_tf(pose)
    dense = link_distances_to_mesh(resample(np.asarray(path.coefficients), problem.time, 2000.0)["q"], bvh, mesh_tf)
    at_samples = link_distances_to_mesh(path.trajectory.q, bvh, mesh_tf)
    print(f"bracket: J_d {path.J_d:.4f}, certified {certified * 1e3:.2f} mm, Coal to the mesh {dense.min() * 1e3:.2f} mm "
          f"(at the samples {at_samples.min() * 1e3:.2f} mm), deviation {deviation * 1e3:.3f} mm")
    assert dense.min() >= certified - deviation
    assert at_samples.min() >= 0.01 - deviation - 2e-8
    # the margin binds somewhere: the bracket is in the way
    assert at_samples.min() < 0.02


@pytest.mark.parametrize("case", ["empty", "open", "non-manifold", "outside", "symlink", "missing", "threshold"])
def test_bad_meshes_one_line_exit_2(tmp_path, case):
    folder = tmp_path / "cell"
    folder.mkdir()
    box = trimesh.creation.box([0.1, 0.1, 0.1])
    file, fragment, field = "fixture.stl", None, "obstacles[0].mesh.file"
    extra = ""
    if case == "empty":
        (folder / "fixture.obj").write_text("# nothing\n")
        file, fragment = "fixture.obj", "empty"
    elif case == "open":
        trimesh.Trimesh(box.vertices, box.faces[:-1]).export(folder / file)
        fragment = "not a closed manifold"
    elif case == "non-manifold":
        faces = np.vstack([box.faces, [[0, 1, 2]]])
        trimesh.Trimesh(box.vertices, faces, process=False).export(folder / file)
        fragment = "not a closed manifold"
    elif case == "outside":
        box.export(tmp_path / "fixture.stl")
        file, fragment = "../fixture.stl", "leaves the problem file's folder"
    elif case == "symlink":
        box.export(tmp_path / "real.stl")
        os.symlink(tmp_path / "real.stl", folder / file)
        fragment = "leaves the problem file's folder"
    elif case == "missing":
        fragment = "not found"
    elif case == "threshold":
        box.export(folder / file)
        extra, fragment, field = ", threshold = 2.0", "must be in (0, 1]", "obstacles[0].mesh.threshold"
    problem = write_problem(folder, f'\n[[obstacles]]\nmesh = {{ file = "{file}"{extra} }}\n')
    with pytest.raises(ProblemError) as caught:
        load_problem(problem)
    message = str(caught.value)
    assert caught.value.field == field and fragment in message and "\n" not in message, message
    if case == "non-manifold":  # and the command line: one line on stderr, exit status 2
        run = subprocess.run([sys.executable, "-m", "growpath.cli", "solve", str(problem)], capture_output=True, text=True)
        assert run.returncode == 2 and run.stderr.count("\n") == 1 and fragment in run.stderr, run.stderr
