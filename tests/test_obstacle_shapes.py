"""Curved obstacles in problem files: spheres, capsules and cylinders parsed (frames, seeds,
round trip), every validation error, the exact bodies handed to the planner, and a solve of the
paper's arm among a cylinder and a sphere through the CLI (zero penetration at the samples, a
certified clearance, the results file read back)."""

import copy
import json
import math
import pathlib
import subprocess
import sys

import numpy as np
import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from growpath import _core
from growpath.planner import build_planner, native_obstacle
from test_problem import DELETE, edit, expect_error
from growpath.problem import load_problem, problem_from_dict
from growpath.results import load_results, search_from_dict
from growpath.scene import Scene

REPO = pathlib.Path(__file__).resolve().parent.parent
PACKAGED = REPO / "python" / "growpath" / "problems" / "park1997.toml"
CURVED = REPO / "examples" / "park1997_curved.toml"

SPHERE = {"centre": [0.4, 0.3, 0.9], "radius": 0.12}
CAPSULE = {"a": [0.3, -0.4, 0.1], "b": [0.5, -0.4, 0.3], "radius": 0.05}
CYLINDER = {"centre": [0.45, -0.4, 0.1], "axis": [0.0, 1.0, 1.0], "half_length": 0.2, "radius": 0.08}


@pytest.fixture
def base():
    """The paper's example with one obstacle of each curved kind (no search list, no references)."""
    with open(PACKAGED, "rb") as fh:
        data = tomllib.load(fh)
    data["obstacles"] = [
        {"name": "ball", "sphere": copy.deepcopy(SPHERE), "seeds": [[0.0, 0.0, 0.0], [0.05, -0.05, 0.05]]},
        {"name": "pill", "capsule": copy.deepcopy(CAPSULE)},
        {"name": "post", "cylinder": copy.deepcopy(CYLINDER), "seeds": [[0.0, 0.1, 0.1], [0.05, 0.0, 0.0]]},
    ]
    del data["search"], data["reference"]
    return data


# ------------------------------------------------------------------------------------------
# Parsing


def test_curved_obstacles_frames_and_specs(base):
    ball, pill, post = problem_from_dict(base).obstacles
    assert [o.kind for o in (ball, pill, post)] == ["sphere", "capsule", "cylinder"]
    # The frame: base axes, origin at the centre (sphere, cylinder) or the capsule's midpoint.
    for o in (ball, pill, post):
        assert np.array_equal(o.pose[:3, :3], np.eye(3)) and o.vertices.shape == (0, 3)
        assert o.size is None and o.rpy is None
    assert np.array_equal(ball.centre, SPHERE["centre"]) and np.array_equal(post.centre, CYLINDER["centre"])
    assert np.allclose(pill.centre, [0.4, -0.4, 0.2], rtol=0, atol=1e-15)
    assert pill.seeds.tolist() == [[0.0, 0.0, 0.0]]  # default: the origin, strictly inside
    assert ball.body_spec() == {"type": "sphere", "centre": [0.0, 0.0, 0.0], "radius": 0.12, "seed": [0.0, 0.0, 0.0]}
    spec = pill.body_spec([0.01, 0.0, 0.0])
    assert spec["type"] == "capsule" and spec["radius"] == 0.05 and spec["seed"] == [0.01, 0.0, 0.0]
    assert np.allclose(spec["a"], [-0.1, 0.0, -0.1], atol=1e-15) and np.allclose(spec["b"], [0.1, 0.0, 0.1], atol=1e-15)
    spec = post.body_spec(post.seeds[1])
    assert spec == {"type": "cylinder", "centre": [0.0, 0.0, 0.0], "axis": [0.0, 1.0, 1.0], "half_length": 0.2,
                    "radius": 0.08, "seed": [0.05, 0.0, 0.0]}
    # The native body is the exact one: its half diameter is the cylinder's, not a polytope's.
    assert _core.convex_body_info(spec)["half_diameter"] == pytest.approx(math.hypot(0.2, 0.08), rel=1e-15)


def test_obstacle_frame_places_the_exact_body(base):
    """sigma* of an obstacle through its spec and pose equals sigma* of the same body written in
    the base frame: the obstacle frame is applied once, and right."""
    probe = {"type": "polytope", "vertices": [[x, y, z] for x in (0.0, 0.1) for y in (0.0, 0.1) for z in (0.0, 0.1)]}
    probe_pose = np.eye(4)
    probe_pose[:3, 3] = [0.3, -0.1, 0.5]
    for o in problem_from_dict(base).obstacles:
        for seed in o.seeds:
            world = o.body_spec(seed)
            for key in ("centre", "a", "b"):
                if key in world:
                    world[key] = (np.asarray(world[key]) + o.centre).tolist()
            world["seed"] = (np.asarray(seed) + o.centre).tolist()
            here = _core.growth_function(probe, probe_pose.tolist(), o.body_spec(seed), o.pose.tolist())
            there = _core.growth_function(probe, probe_pose.tolist(), world, np.eye(4).tolist())
            assert here == pytest.approx(there, rel=1e-12) and here > 1.0


def test_round_trip_through_to_dict_and_json(base):
    p = problem_from_dict(base)
    again = problem_from_dict(json.loads(json.dumps(p.to_dict())))
    assert again == p
    assert again.to_dict()["obstacles"][2]["cylinder"] == CYLINDER
    assert again.to_dict()["obstacles"][1]["capsule"] == CAPSULE


def test_planner_gets_the_exact_bodies(base):
    p = problem_from_dict(base)
    name, spec, pose, seed = native_obstacle(p.obstacles[2], p.obstacles[2].seeds[1])
    assert name == "post" and spec["type"] == "cylinder" and seed == [0.05, 0.0, 0.0]
    planner = build_planner(p, (1, 0, 1))
    assert planner.free_len == 3 * (20 - 1)
    # A body dict's seed is replaced by the planner's: a seed outside is refused there too.
    with pytest.raises(ValueError, match="post"):
        _core.Planner(_core.Robot.park3r(), [(name, spec, pose, [0.0, 0.5, 0.0])], *_state_args(p))


def _state_args(p):
    state = lambda s: (s.position.tolist(), s.velocity.tolist(), s.acceleration.tolist())  # noqa: E731
    return (state(p.start), state(p.goal), p.limits.torque.tolist(), p.limits.velocity.tolist(), p.limits.jerk.tolist(),
            p.time, p.knot_intervals, p.samples)


def test_paper_example_still_passes_polytopes():
    """Boxes still reach the planner as polytopes (the paper's example is unchanged)."""
    p = problem_from_dict(tomllib.loads(PACKAGED.read_text()))
    spec = native_obstacle(p.obstacles[0], p.obstacles[0].seeds[0])[1]
    assert spec["type"] == "polytope" and spec["vertices"] == p.obstacles[0].vertices.tolist()


# ------------------------------------------------------------------------------------------
# Validation errors

NAN, INF = float("nan"), float("inf")
B, C, Y = ("obstacles", 0, "sphere"), ("obstacles", 1, "capsule"), ("obstacles", 2, "cylinder")

CASES = {
    # unknown and missing keys
    "unknown sphere key": ([(B + ("diameter",), 0.2)], "obstacles[0].sphere.diameter", "unknown key 'diameter' in [obstacles[0].sphere] (allowed: centre, radius)"),
    "unknown capsule key": ([(C + ("length",), 0.2)], "obstacles[1].capsule.length", "(allowed: a, b, radius)"),
    "unknown cylinder key": ([(Y + ("length",), 0.4)], "obstacles[2].cylinder.length", "(allowed: centre, axis, half_length, radius)"),
    "misspelt center": ([(Y + ("center",), [0.0] * 3)], "obstacles[2].cylinder.center", "unknown key 'center'"),
    "missing sphere radius": ([(B + ("radius",), DELETE)], "obstacles[0].sphere.radius", "required key 'radius' is missing"),
    "missing capsule b": ([(C + ("b",), DELETE)], "obstacles[1].capsule.b", "is missing"),
    "missing cylinder axis": ([(Y + ("axis",), DELETE)], "obstacles[2].cylinder.axis", "is missing"),
    "missing half_length": ([(Y + ("half_length",), DELETE)], "obstacles[2].cylinder.half_length", "is missing"),
    "sphere not a table": ([(B, 0.1)], "obstacles[0].sphere", "must be a table"),
    "two shapes": ([(("obstacles", 0, "box"), {"centre": [0.0] * 3, "size": [0.1] * 3})], "obstacles[0]", "needs exactly one of the keys 'box', 'polytope', 'sphere', 'capsule', 'cylinder' and 'mesh'"),
    # radii and lengths: positive, finite numbers
    "sphere radius zero": ([(B + ("radius",), 0.0)], "obstacles[0].sphere.radius", "must be a positive number"),
    "sphere radius negative": ([(B + ("radius",), -0.1)], "obstacles[0].sphere.radius", "must be a positive number"),
    "sphere radius nan": ([(B + ("radius",), NAN)], "obstacles[0].sphere.radius", "must be a finite number"),
    "sphere radius bool": ([(B + ("radius",), True)], "obstacles[0].sphere.radius", "must be a number"),
    "capsule radius inf": ([(C + ("radius",), INF)], "obstacles[1].capsule.radius", "must be a finite number"),
    "capsule radius zero": ([(C + ("radius",), 0)], "obstacles[1].capsule.radius", "must be a positive number"),
    "cylinder radius negative": ([(Y + ("radius",), -0.08)], "obstacles[2].cylinder.radius", "must be a positive number"),
    "half_length zero": ([(Y + ("half_length",), 0.0)], "obstacles[2].cylinder.half_length", "must be a positive number"),
    "half_length nan": ([(Y + ("half_length",), NAN)], "obstacles[2].cylinder.half_length", "must be a finite number"),
    "half_length string": ([(Y + ("half_length",), "0.2")], "obstacles[2].cylinder.half_length", "must be a number"),
    # degenerate shapes
    "zero axis": ([(Y + ("axis",), [0.0, 0.0, 0.0])], "obstacles[2].cylinder.axis", "must be a non-zero vector"),
    "axis nan": ([(Y + ("axis", 1), NAN)], "obstacles[2].cylinder.axis[1]", "must be a finite number"),
    "capsule a == b": ([(C + ("b",), list(CAPSULE["a"]))], "obstacles[1].capsule.b", "must differ from a (a capsule with a == b is a sphere: use sphere)"),
    # wrong vector lengths
    "sphere centre length": ([(B + ("centre",), [0.4, 0.3])], "obstacles[0].sphere.centre", "must have 3 entries (x, y, z), not 2"),
    "capsule a length": ([(C + ("a",), [0.0] * 4)], "obstacles[1].capsule.a", "must have 3 entries (x, y, z), not 4"),
    "cylinder axis length": ([(Y + ("axis",), [1.0])], "obstacles[2].cylinder.axis", "must have 3 entries"),
    "cylinder centre not a list": ([(Y + ("centre",), 0.4)], "obstacles[2].cylinder.centre", "must be a list of 3 numbers"),
    "seed length": ([(("obstacles", 2, "seeds", 0), [0.0, 0.0])], "obstacles[2].seeds[0]", "must have 3 entries (x, y, z), not 2"),
    # seeds strictly inside
    "sphere seed outside": ([(("obstacles", 0, "seeds", 1), [0.1, 0.1, 0.0])], "obstacles[0].seeds[1]", "seed point must lie strictly inside the sphere: distance from the centre < 0.12 (obstacle coordinates: origin at the centre, base axes)"),
    "sphere seed on the surface": ([(("obstacles", 0, "seeds", 0), [0.0, 0.0, 0.12])], "obstacles[0].seeds[0]", "strictly inside the sphere"),
    "capsule seed outside": ([(("obstacles", 1, "seeds"), [[0.0, 0.0, 0.0], [0.0, 0.06, 0.0]])], "obstacles[1].seeds[1]", "strictly inside the capsule: distance from the segment [a, b] < 0.05 (obstacle coordinates: origin at the midpoint of [a, b], base axes)"),
    "capsule seed beyond an end": ([(("obstacles", 1, "seeds"), [[0.15, 0.0, 0.15]])], "obstacles[1].seeds[0]", "strictly inside the capsule"),
    "cylinder seed beyond a cap": ([(("obstacles", 2, "seeds", 1), [0.0, 0.15, 0.15])], "obstacles[2].seeds[1]", "strictly inside the cylinder: |s| < 0.2 along the axis and distance from the axis < 0.08"),
    "cylinder seed beside the side": ([(("obstacles", 2, "seeds", 1), [0.09, 0.0, 0.0])], "obstacles[2].seeds[1]", "strictly inside the cylinder"),
}


@pytest.mark.parametrize("edits, field, fragment", list(CASES.values()), ids=list(CASES))
def test_validation_error(base, edits, field, fragment):
    for path, value in edits:
        edit(base, path, value)
    expect_error(base, field, fragment)


def test_seed_error_value_is_the_offending_seed(base):
    edit(base, ("obstacles", 0, "seeds", 1), [0.1, 0.1, 0.0])
    assert expect_error(base, "obstacles[0].seeds[1]", "sphere").value == [0.1, 0.1, 0.0]


def test_tilted_cylinder_seed_is_checked_along_its_axis(base):
    """The axis is normalised: a seed 0.19 along the unit axis of [0, 1, 1] is inside (h = 0.2),
    one at 0.21 is not."""
    u = np.array([0.0, 1.0, 1.0]) / math.sqrt(2.0)
    edit(base, ("obstacles", 2, "seeds"), [(0.19 * u).tolist()])
    problem_from_dict(base)
    edit(base, ("obstacles", 2, "seeds"), [(0.21 * u).tolist()])
    expect_error(base, "obstacles[2].seeds[0]", "strictly inside the cylinder")


# ------------------------------------------------------------------------------------------
# The CLI: bad curved obstacles (one line, exit status 2, nothing written) and a solve


def growpath_cli(*args):
    return subprocess.run([sys.executable, "-m", "growpath.cli", *args], capture_output=True, text=True)


BAD_FILES = {
    "zero radius": (("0.9017], radius = 0.15 }", "0.9017], radius = 0.0 }"), "obstacles[1].sphere.radius"),
    "zero axis": (("axis = [0.0, 0.0, 1.0]", "axis = [0.0, 0.0, 0.0]"), "obstacles[0].cylinder.axis"),
    "seed outside": (("[0.07, -0.07, 0.07]", "[0.1, -0.1, 0.1]"), "obstacles[1].seeds[0]"),
    "unknown key": (("half_length = 0.15", "length = 0.3"), "obstacles[0].cylinder.length"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_cli_refuses_bad_curved_obstacles(tmp_path, case):
    (old, new), field = BAD_FILES[case]
    text = CURVED.read_text()
    assert old in text
    problem = tmp_path / "problem.toml"
    problem.write_text(text.replace(old, new, 1))
    out = tmp_path / "out"
    run = growpath_cli("solve", str(problem), "--out", str(out))
    assert run.returncode == 2, (run.stdout, run.stderr)
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    assert f"{problem}: {field}: " in lines[0], lines[0]
    assert not out.exists() and run.stdout == ""


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """`growpath solve examples/park1997_curved.toml --out DIR`: a cylinder and a sphere."""
    out = tmp_path_factory.mktemp("curved")
    run = growpath_cli("solve", str(CURVED), "--out", str(out))
    assert run.returncode == 0, run.stderr
    return {"out": out, "stdout": run.stdout, "data": load_results(out / "results.json")}


def test_cli_solve_among_a_cylinder_and_a_sphere(solved):
    data = solved["data"]
    assert [o.kind for o in load_problem(CURVED).obstacles] == ["cylinder", "sphere"]
    assert "certified clearance over [0, T]" in solved["stdout"]
    scene = Scene(data)
    margin = load_problem(CURVED).constraints.clearance
    for i, p in enumerate(data["paths"]):
        assert p["converged"] and p["J_o"] == 0.0, p["message"]
        # Zero penetration at the samples: sigma* > 1 for every link / obstacle pair, and the
        # Euclidean distance (GJK bounds) at least the margin.
        assert scene.sigma(i).min() > 1.0
        assert p["constraints"]["feasible"] and p["constraints"]["min_clearance"] >= margin - 1e-6
        cert = p["certificate"]
        assert cert["certified"] and cert["min_clearance"] > 0.0
    best = data["best"]
    poses = scene.body_poses(best)
    for m in range(0, poses.shape[0], 10):
        for b, body in enumerate(scene.bodies):
            for o, P, seed in zip(scene.obstacles, scene.obstacle_poses, scene.obstacle_seeds(best)):
                lower, _ = _core.distance(body.spec, poses[m, b].tolist(), {**o.spec, "seed": seed.tolist()}, P.tolist())
                assert lower >= margin - 1e-6


def test_results_file_round_trip(solved):
    data = solved["data"]
    problem = problem_from_dict(data["problem"], source=str(CURVED))
    assert problem == load_problem(CURVED)
    search = search_from_dict(data)
    assert [o.kind for o in search.problem.obstacles] == ["cylinder", "sphere"]
    assert search.best.certificate["certified"] and search.best_index == data["best"]
    # Written again, the problem is the same dict.
    assert json.loads(json.dumps(search.problem.to_dict())) == data["problem"]


def test_figure_draws_the_curved_obstacles(solved):
    """Fig. 3 draws each curved obstacle's tessellation (all its faces), without facet edges."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from growpath import figures

    scene = Scene(solved["data"])
    assert [(o.kind, o.smooth) for o in scene.obstacles] == [("cylinder", True), ("sphere", True)]
    fig = figures.fig3_paths(scene)
    try:
        for ax in (a for a in fig.axes if a.name == "3d"):
            faces = [c for c in ax.collections if isinstance(c, Poly3DCollection)][0]
            obstacle_faces = sum(len(o.faces) for o in scene.obstacles)
            assert obstacle_faces > 50  # tessellations, not boxes
            assert len(faces.get_facecolor()) == obstacle_faces + 6 * sum(len(b.faces) for b in scene.bodies)
            assert np.all(np.asarray(faces.get_linewidths())[:obstacle_faces] == 0.0)
            # Ragged faces (triangles and quadrilaterals) do not reach the data limits: matplotlib
            # pads them with uninitialised memory (once seen as limits of 1e308).
            limits = np.vstack([ax.xy_dataLim.get_points().T, ax.zz_dataLim.get_points()[:, :1].T])
            assert np.all(np.isfinite(limits)) and np.all(np.abs(limits) < 10.0), limits
    finally:
        figures.plt.close(fig)
    # The drawn vertices lie on the exact surfaces, placed where the file puts the obstacles.
    post, ball = scene.obstacles
    rim = post.placed(scene.obstacle_poses[0]) - [0.4722, -0.4308, 0.09835]
    assert np.allclose(np.abs(rim[:, 2]), 0.15) and np.allclose(np.linalg.norm(rim[:, :2], axis=1), 0.15)
    surface = ball.placed(scene.obstacle_poses[1]) - [0.4722, 0.4308, 0.9017]
    assert np.allclose(np.linalg.norm(surface, axis=1), 0.15)


def test_report_describes_the_curved_obstacles(solved):
    text = (solved["out"] / "report.html").read_text()
    assert "cylinder, centre (0.4722, -0.4308, 0.09835), axis (0, 0, 1), half length 0.15, radius 0.15" in text
    assert "sphere, centre (0.4722, 0.4308, 0.9017), radius 0.15" in text


def test_report_table_shows_the_constraints_and_the_certificate(solved):
    """The report's table has the constrained mode's columns, one cell per path."""
    import re

    text = (solved["out"] / "report.html").read_text()
    table = re.search(r'<table class="results">(.*?)</table>', text, re.S).group(1)
    for title in ("hard constraints met", "max. scaled violation (joint limits / velocity limits / torque limits / clearance)",
                  "clearance at the samples (mm)", "clearance certified over [0, T]", "certified clearance (mm)"):
        assert f'<th class="check">{title}</th>' in table
    rows = re.findall(r"<tr class=\"(?:best)?\">(.*?)</tr>", table, re.S)
    assert len(rows) == len(solved["data"]["paths"])
    for row, p in zip(rows, solved["data"]["paths"]):
        cells = re.findall(r'<td class="check">(.*?)</td>', row)
        assert cells[:5] == ["yes", "0 / 0 / 0 / 0", f"{1000 * p['constraints']['min_clearance']:.3f}", "yes",
                             f"{1000 * p['certificate']['min_clearance']:.3f}"]
        # Then each limit part of the certificate: held, and its worst margin with instant and joint.
        limits = [part for part in p["certificate"]["parts"] if part["unit"] != "m"]
        assert len(cells) == 5 + 2 * len(limits) and limits
        assert all(held == "yes" and " at t = " in worst for held, worst in zip(cells[5::2], cells[6::2])), cells
