"""Problem files (growpath.problem): the paper's example, the format's defaults, the round trip
through to_dict, and every validation error."""

import copy
import dataclasses
import json
import math
import pathlib

import numpy as np
import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

import growpath
import growpath.problem as gp
from growpath.problem import ProblemError, load_problem, paper_example, problem_from_dict

REPO = pathlib.Path(__file__).resolve().parent.parent
PACKAGED = REPO / "python" / "growpath" / "problems" / "park1997.toml"
EXAMPLE = REPO / "examples" / "park1997.toml"

DELETE = object()

CUBE = [[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)]
TETRA = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]


@pytest.fixture
def base():
    """The paper's example as a parsed TOML table (a fresh deep copy per test)."""
    with open(PACKAGED, "rb") as fh:
        return tomllib.load(fh)


def edit(data, path, value):
    """Set (or with DELETE remove) data[path[0]][path[1]]...; returns data."""
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


def expect_error(data, field, fragment, source="<dict>"):
    with pytest.raises(ProblemError) as info:
        problem_from_dict(data, source=source)
    err = info.value
    text = str(err)
    assert err.field == field, text
    assert err.file == source
    assert fragment in text, text
    assert "\n" not in text
    assert text == f"{source}: {field}: {err.what} (got {err.value!r})"
    assert isinstance(err, ValueError)
    return err


def polytope_problem(base, vertices, seeds=None):
    obs = {"name": "poly", "polytope": {"vertices": vertices}}
    if seeds is not None:
        obs["seeds"] = seeds
    base["obstacles"] = [obs]
    del base["search"]
    del base["reference"]
    return base


# ------------------------------------------------------------------------------------------
# The paper's example


def test_paper_example_values():
    p = paper_example()
    assert pathlib.Path(p.source).resolve() == PACKAGED.resolve()
    assert p.robot == "park3r" and p.dof == 3
    assert p.time == 1.0 and p.knot_intervals == 20 and p.samples == 100
    q0 = [-4 * math.pi / 9, -math.pi / 4, -math.pi / 4]
    assert p.start.position.tolist() == q0  # full double precision
    assert p.goal.position.tolist() == [-x for x in q0]
    for s in (p.start, p.goal):
        assert s.velocity.tolist() == [0.0] * 3 and s.acceleration.tolist() == [0.0] * 3
    assert p.limits.torque.tolist() == [1000.0, 1000.0, 200.0]
    assert p.limits.velocity.tolist() == [12.0] * 3
    assert p.limits.jerk.tolist() == [1000.0] * 3

    o1, o2 = p.obstacles
    assert (o1.name, o2.name) == ("obstacle 1", "obstacle 2")
    assert o1.kind == o2.kind == "box"
    assert o1.centre.tolist() == [0.4722, -0.4308, 0.09835]
    assert o2.centre.tolist() == [0.4722, 0.4308, 0.9017]
    for o in (o1, o2):
        assert o.size.tolist() == [0.3] * 3
        assert np.array_equal(o.pose[:3, :3], np.eye(3))
        assert o.vertices.shape == (8, 3) and np.allclose(np.abs(o.vertices), 0.15)
    assert o1.seeds.tolist() == [[-0.1, -0.1, 0.1], [0.1, 0.1, -0.1]]
    assert o2.seeds.tolist() == [[0.1, -0.1, 0.1], [-0.1, 0.1, -0.1]]

    assert p.combinations == ((0, 0), (1, 1), (0, 1), (1, 0))
    assert p.labels == ("global", "local (1)", "local (2)", "local (3)")
    assert p.optimizer == gp.OptimizerOptions()  # the file spells out the defaults

    table4 = [
        ((0, 0), "global", 0.214, 1.46e-9, (86, 68)),
        ((1, 1), "local (1)", 0.261, 3.94e-9, (85, 68)),
        ((0, 1), "local (2)", 0.302, 3.81e-8, (84, 74)),
        ((1, 0), "local (3)", 0.497, 4.87e-8, (70, 71)),
    ]
    assert [
        (r.combination, r.label, r.J_d, r.J_o, r.line_searches) for r in p.references
    ] == table4
    assert all(r.bfgs_runs == 2 for r in p.references)
    assert p.reference_for([1, 0]).J_d == 0.497
    assert p.reference_for((1, 0)).label == p.labels[p.combinations.index((1, 0))]

    # Table 3 in base coordinates: the global row's seed of obstacle 1.
    assert np.allclose(o1.seed_in_base(0), [0.3722, -0.5308, 0.19835])
    assert [s.tolist() for s in p.seed_points((0, 1))] == [[-0.1, -0.1, 0.1], [-0.1, 0.1, -0.1]]


def test_examples_symlink_is_the_packaged_file():
    assert EXAMPLE.is_symlink()
    assert EXAMPLE.resolve() == PACKAGED.resolve()
    loaded = load_problem(EXAMPLE)
    assert loaded.source == str(EXAMPLE)
    assert dataclasses.replace(loaded, source="x") == dataclasses.replace(paper_example(), source="x")


def test_arrays_read_only_and_dataclasses_frozen():
    p = paper_example()
    arrays = [p.start.position, p.goal.velocity, p.limits.torque]
    for o in p.obstacles:
        arrays += [o.vertices, o.pose, o.seeds, o.size, o.rpy, o.base_vertices]
    for a in arrays:
        assert a.dtype == np.float64
        with pytest.raises(ValueError):
            a[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.time = 2.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.obstacles[0].name = "x"


# ------------------------------------------------------------------------------------------
# Round trip and defaults


def test_round_trip_paper_example():
    p = paper_example()
    d = p.to_dict()
    json.loads(json.dumps(d))  # storable in a result JSON file
    q = problem_from_dict(json.loads(json.dumps(d)), source=p.source)
    assert q == p
    assert q.to_dict() == d
    assert problem_from_dict(d) != p  # the source differs


def test_round_trip_rotated_box_and_polytope(base, monkeypatch):
    monkeypatch.setattr(growpath._core, "validate_convex_body", lambda v, s: None, raising=False)
    base["obstacles"][0]["box"]["rpy"] = [0.3, -0.2, 1.1]
    base["obstacles"][1] = {
        "polytope": {"vertices": [[0.1 * x + 0.3, 0.7 * y, 0.2 * z + 1.0 / 3.0] for x, y, z in CUBE]},
        "seeds": [[0.01, 0.02, 0.03], [-0.01, 0.0, 0.0]],
    }
    p = problem_from_dict(base, source="s")
    assert p.obstacles[1].name == "obstacle 2" and p.obstacles[1].kind == "polytope"
    q = problem_from_dict(json.loads(json.dumps(p.to_dict())), source="s")
    assert q == p
    assert np.array_equal(q.obstacles[1].base_vertices, base["obstacles"][1]["polytope"]["vertices"])


def test_int_where_float_expected(base):
    edit(base, ("motion", "time"), 2)
    edit(base, ("limits", "torque"), [1000, 1000, 200])
    p = problem_from_dict(base)
    assert p.time == 2.0 and isinstance(p.time, float)
    assert p.limits.torque.dtype == np.float64


def test_defaults(base):
    for end in ("start", "goal"):
        del base["motion"][end]["velocity"]
        del base["motion"][end]["acceleration"]
    for obs in base["obstacles"]:
        del obs["name"]
        del obs["seeds"]
        del obs["box"]["rpy"]
    del base["search"]
    del base["optimizer"]
    del base["reference"]
    p = problem_from_dict(base)
    assert p.start.velocity.tolist() == [0.0] * 3 and p.goal.acceleration.tolist() == [0.0] * 3
    assert [o.name for o in p.obstacles] == ["obstacle 1", "obstacle 2"]
    assert all(o.seeds.tolist() == [[0.0, 0.0, 0.0]] for o in p.obstacles)
    assert all(o.rpy.tolist() == [0.0] * 3 for o in p.obstacles)
    assert p.combinations == ((0, 0),) and p.labels == ("combination 1",)
    assert p.optimizer == gp.OptimizerOptions(
        method="fast",
        relative_decrease=1e-12,
        obstacle_tolerance=1e-5,
        penalty_factor=100.0,
        initial_penalty_ratio=100.0,
        max_bfgs_runs=8,
        max_line_searches=2000,
        threads=0,
    )
    assert p.references == ()
    assert "reference" not in p.to_dict()
    assert problem_from_dict(p.to_dict()) == p


def test_combinations_all_is_the_cartesian_product(base):
    base["obstacles"][1]["seeds"].append([0.0, 0.0, 0.0])
    base["search"] = {"combinations": "all"}
    del base["reference"]
    p = problem_from_dict(base)
    assert p.combinations == ((0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2))
    assert p.labels == tuple(f"combination {i}" for i in range(1, 7))


def test_explicit_combinations_without_labels(base):
    base["search"] = {"combinations": [[1, 0], [0, 1]]}
    base["reference"] = [{"combination": [0, 1], "J_d": 0.3}]
    p = problem_from_dict(base)
    assert p.labels == ("combination 1", "combination 2")
    (ref,) = p.references
    assert ref.label == "combination 2"  # defaults to the combination's label
    assert (ref.J_o, ref.bfgs_runs, ref.line_searches) == (None, None, None)


def test_no_obstacles(base):
    base["obstacles"] = []
    del base["search"]
    del base["reference"]
    p = problem_from_dict(base)
    assert p.obstacles == () and p.combinations == ((),) and p.labels == ("combination 1",)
    assert problem_from_dict(p.to_dict()) == p


def test_box_pose_rpy(base):
    roll, pitch, yaw = 0.3, -0.5, 1.2
    base["obstacles"][0]["box"]["rpy"] = [roll, pitch, yaw]
    o = problem_from_dict(base).obstacles[0]

    def rx(a):
        return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])

    def ry(a):
        return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])

    def rz(a):
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])

    assert np.allclose(o.pose[:3, :3], rz(yaw) @ ry(pitch) @ rx(roll), atol=1e-15)
    assert o.pose[3].tolist() == [0.0, 0.0, 0.0, 1.0]
    assert np.allclose(o.base_vertices, o.vertices @ o.pose[:3, :3].T + o.centre)
    assert np.allclose(o.seed_in_base(1), o.pose[:3, :3] @ [0.1, 0.1, -0.1] + o.centre)
    # a pure yaw of 90 degrees maps the box's x axis onto the base y axis
    base["obstacles"][0]["box"]["rpy"] = [0.0, 0.0, math.pi / 2]
    o = problem_from_dict(base).obstacles[0]
    assert np.allclose(o.pose[:3, 0], [0.0, 1.0, 0.0])


def test_polytope_frame(base, monkeypatch):
    monkeypatch.setattr(growpath._core, "validate_convex_body", lambda v, s: None, raising=False)
    shifted = [[x + 1.0, y + 2.0, z + 3.0] for x, y, z in TETRA]
    o = problem_from_dict(polytope_problem(base, shifted)).obstacles[0]
    assert o.kind == "polytope" and o.size is None and o.rpy is None
    assert np.allclose(o.centre, [1.25, 2.25, 3.25])
    assert np.array_equal(o.pose[:3, :3], np.eye(3))
    assert np.allclose(o.vertices.mean(axis=0), 0.0, atol=1e-15)
    assert np.allclose(o.vertices + o.centre, shifted)
    assert o.base_vertices.tolist() == shifted
    assert o.seeds.tolist() == [[0.0, 0.0, 0.0]]


def test_joint_limits_of_builtin_robot(base, monkeypatch):
    monkeypatch.setitem(gp.BUILTIN_ROBOT_JOINT_LIMITS, "park3r", ([-1.0, -2.0, -2.0], [1.0, 2.0, 2.0]))
    err = expect_error(copy.deepcopy(base), "motion.start.position[0]",
                       "joint 1 of park3r at -1.39626 rad (-80.0 deg) is outside its limits [-1 rad (-57.3 deg), 1 rad (57.3 deg)]: "
                       "give a start position within them")
    assert err.value == -4 * math.pi / 9
    edit(base, ("motion", "start", "position"), [0.5, 0.0, 0.0])
    expect_error(copy.deepcopy(base), "motion.goal.position[0]", "is outside its limits")
    edit(base, ("motion", "goal", "position"), [1.0, 2.0, -2.0])  # bounds are inclusive
    problem_from_dict(base)
    assert gp.BUILTIN_ROBOT_JOINT_LIMITS is not None


def test_builtin_robot_table():
    assert gp.BUILTIN_ROBOT_DOF == {"park3r": 3}
    assert gp.BUILTIN_ROBOT_JOINT_LIMITS == {"park3r": None}


def test_builtin_dof_matches_native_model():
    robot = growpath._core.Robot.park3r()
    assert robot.dof == gp.BUILTIN_ROBOT_DOF["park3r"]


# ------------------------------------------------------------------------------------------
# Validation errors: (edits, field, fragment of the message)

NAN, INF = float("nan"), float("inf")
O0 = ("obstacles", 0)
O1 = ("obstacles", 1)
R0 = ("reference", 0)

CASES = {
    # unknown keys, at every level
    "unknown top-level key": ([(("colour",), "red")], "colour", "unknown key 'colour' at the top level (allowed: robot, motion, path, limits, obstacles, scene, search, optimizer, constraints, reference, allowed_collisions)"),
    "unknown robot key": ([(("robot", "file"), "x.urdf")], "robot.file", "unknown key 'file' in [robot] (allowed: builtin, self_collision)"),
    "unknown motion key": ([(("motion", "duration"), 1.0)], "motion.duration", "(allowed: time, start, goal)"),
    "unknown boundary key": ([(("motion", "start", "jerk"), [0.0] * 3)], "motion.start.jerk", "(allowed: position, pose, velocity, acceleration)"),
    "unknown path key": ([(("path", "k"), 20)], "path.k", "(allowed: knot_intervals, samples)"),
    "unknown limits key": ([(("limits", "acceleration"), [1.0] * 3)], "limits.acceleration", "(allowed: torque, velocity, jerk)"),
    "unknown obstacle key": ([(O0 + ("colour",), "red")], "obstacles[0].colour", "(allowed: name, box, polytope, sphere, capsule, cylinder, mesh, seeds, approximation)"),
    "unknown box key": ([(O0 + ("box", "radius"), 1.0)], "obstacles[0].box.radius", "(allowed: centre, size, rpy)"),
    "misspelt centre": ([(O0 + ("box", "center"), [0.0] * 3)], "obstacles[0].box.center", "unknown key 'center'"),
    "unknown polytope key": ([(O1, {"polytope": {"vertices": TETRA, "faces": []}})], "obstacles[1].polytope.faces", "(allowed: vertices)"),
    "unknown search key": ([(("search", "order"), "random")], "search.order", "(allowed: combinations, labels, automatic, max_candidates, time_budget)"),
    "unknown optimizer key": ([(("optimizer", "tolerance"), 1e-9)], "optimizer.tolerance", "(allowed: method, relative_decrease, obstacle_tolerance, penalty_factor, initial_penalty_ratio, max_bfgs_runs, max_line_searches, constrained_solver, threads)"),
    "unknown reference key": ([(R0 + ("J",), 0.2)], "reference[0].J", "(allowed: combination, label, J_d, J_o, bfgs_runs, line_searches)"),
    # missing required keys
    "missing robot": ([(("robot",), DELETE)], "robot", "required key 'robot' is missing at the top level"),
    "missing motion": ([(("motion",), DELETE)], "motion", "required key 'motion' is missing"),
    "missing path": ([(("path",), DELETE)], "path", "required key 'path' is missing"),
    "missing limits": ([(("limits",), DELETE)], "limits", "required key 'limits' is missing"),
    "missing builtin": ([(("robot", "builtin"), DELETE)], "robot.builtin", "required key 'builtin' is missing in [robot]"),
    "missing time": ([(("motion", "time"), DELETE)], "motion.time", "is missing"),
    "missing start": ([(("motion", "start"), DELETE)], "motion.start", "is missing"),
    "missing goal": ([(("motion", "goal"), DELETE)], "motion.goal", "is missing"),
    "missing start position": ([(("motion", "start", "position"), DELETE)], "motion.start.position", "is missing"),
    "missing goal position": ([(("motion", "goal", "position"), DELETE)], "motion.goal.position", "is missing"),
    "missing k": ([(("path", "knot_intervals"), DELETE)], "path.knot_intervals", "is missing"),
    "missing l": ([(("path", "samples"), DELETE)], "path.samples", "is missing"),
    "missing torque": ([(("limits", "torque"), DELETE)], "limits.torque", "is missing"),
    "missing velocity limit": ([(("limits", "velocity"), DELETE)], "limits.velocity", "is missing"),
    "missing jerk": ([(("limits", "jerk"), DELETE)], "limits.jerk", "is missing"),
    "missing box centre": ([(O0 + ("box", "centre"), DELETE)], "obstacles[0].box.centre", "is missing"),
    "missing box size": ([(O0 + ("box", "size"), DELETE)], "obstacles[0].box.size", "is missing"),
    "missing polytope vertices": ([(O1, {"polytope": {}})], "obstacles[1].polytope.vertices", "is missing"),
    "obstacle without body": ([(O0 + ("box",), DELETE)], "obstacles[0]", "needs exactly one of the keys 'box', 'polytope', 'sphere', 'capsule', 'cylinder' and 'mesh'"),
    "obstacle with two bodies": ([(O0 + ("polytope",), {"vertices": TETRA})], "obstacles[0]", "needs exactly one of"),
    "missing reference combination": ([(R0 + ("combination",), DELETE)], "reference[0].combination", "is missing"),
    # wrong types
    "robot not a table": ([(("robot",), "park3r")], "robot", "must be a table"),
    "motion.start not a table": ([(("motion", "start"), [0.0] * 3)], "motion.start", "must be a table"),
    "box not a table": ([(O0 + ("box",), [0.3] * 3)], "obstacles[0].box", "must be a table"),
    "builtin not a string": ([(("robot", "builtin"), 3)], "robot.builtin", "must be the name of a built-in robot ('park3r')"),
    "unknown robot": ([(("robot", "builtin"), "puma560")], "robot.builtin", "unknown built-in robot (known: 'park3r')"),
    "time is bool": ([(("motion", "time"), True)], "motion.time", "must be a number"),
    "time is string": ([(("motion", "time"), "1 s")], "motion.time", "must be a number"),
    "position entry is bool": ([(("motion", "start", "position", 1), False)], "motion.start.position[1]", "must be a number"),
    "position entry is string": ([(("motion", "goal", "position", 2), "pi/4")], "motion.goal.position[2]", "must be a number"),
    "position not a list": ([(("motion", "start", "position"), 0.0)], "motion.start.position", "must be a list of 3 numbers"),
    "k is float": ([(("path", "knot_intervals"), 20.0)], "path.knot_intervals", "must be an integer >= 3 (the boundary elimination of 3 spline coefficients at each end needs k >= 3)"),
    "k is bool": ([(("path", "knot_intervals"), True)], "path.knot_intervals", "must be an integer >= 3"),
    "l is string": ([(("path", "samples"), "100")], "path.samples", "must be an integer >= 1"),
    "torque not a list": ([(("limits", "torque"), 1000.0)], "limits.torque", "must be a list of 3 numbers"),
    "torque entry is string": ([(("limits", "torque", 0), "1 kNm")], "limits.torque[0]", "must be a number"),
    "obstacles not an array": ([(("obstacles",), {"box": {}})], "obstacles", "must be an array of tables"),
    "obstacle not a table": ([(O1, [0.0] * 3)], "obstacles[1]", "must be a table"),
    "obstacle name not a string": ([(O0 + ("name",), 1)], "obstacles[0].name", "must be a string"),
    "obstacle name empty": ([(O0 + ("name",), " ")], "obstacles[0].name", "must be a non-empty string"),
    "duplicate obstacle name": ([(O1 + ("name",), "obstacle 1")], "obstacles[1].name", "duplicate obstacle name (obstacles[0] has it too)"),
    "seeds not a list": ([(O0 + ("seeds",), 0.0)], "obstacles[0].seeds", "must be a list of [x, y, z] points"),
    "seeds empty": ([(O0 + ("seeds",), [])], "obstacles[0].seeds", "must have at least 1 point (seed points in obstacle coordinates), not 0"),
    "seed entry is bool": ([(O1 + ("seeds", 1, 0), True)], "obstacles[1].seeds[1][0]", "must be a number"),
    "combinations unknown string": ([(("search", "combinations"), "some")], "search.combinations", 'must be "all" or a list'),
    "combinations not a list": ([(("search", "combinations"), 4)], "search.combinations", 'search.combinations: must be "all" or a list of seed-index lists (got 4)'),
    "combination not a list": ([(("search", "combinations", 0), 0)], "search.combinations[0]", "must be a list of 2 seed indices"),
    "combination index float": ([(("search", "combinations", 2, 1), 1.0)], "search.combinations[2][1]", "must be an integer seed index of obstacles[1]"),
    "combination index bool": ([(("search", "combinations", 2, 0), False)], "search.combinations[2][0]", "must be an integer seed index"),
    "labels not a list": ([(("search", "labels"), "global")], "search.labels", "must be a list of strings"),
    "label not a string": ([(("search", "labels", 1), 1)], "search.labels[1]", "must be a string"),
    "label empty": ([(("search", "labels", 3), "")], "search.labels[3]", "must be a non-empty string"),
    "method not a string": ([(("optimizer", "method"), 1)], "optimizer.method", "must be one of 'fast', 'paper'"),
    "max_bfgs_runs float": ([(("optimizer", "max_bfgs_runs"), 8.0)], "optimizer.max_bfgs_runs", "must be an integer >= 1"),
    "threads bool": ([(("optimizer", "threads"), True)], "optimizer.threads", "must be an integer >= 0"),
    "reference not an array": ([(("reference",), {"combination": [0, 0]})], "reference", "must be an array of tables"),
    "reference J_d string": ([(R0 + ("J_d",), "0.214")], "reference[0].J_d", "must be a number"),
    "reference label not a string": ([(R0 + ("label",), 0)], "reference[0].label", "must be a string"),
    "reference line_searches not a list": ([(R0 + ("line_searches",), 86)], "reference[0].line_searches", "must be a list of integers"),
    "reference line_searches float": ([(R0 + ("line_searches", 0), 86.5)], "reference[0].line_searches[0]", "must be an integer >= 0"),
    "reference bfgs_runs float": ([(R0 + ("bfgs_runs",), 2.0)], "reference[0].bfgs_runs", "must be an integer >= 1"),
    # wrong vector lengths
    "start position length": ([(("motion", "start", "position"), [0.0, 0.0])], "motion.start.position", "must have 3 entries (one per joint of park3r), not 2"),
    "start velocity length": ([(("motion", "start", "velocity"), [0.0] * 4)], "motion.start.velocity", "must have 3 entries"),
    "goal acceleration length": ([(("motion", "goal", "acceleration"), [])], "motion.goal.acceleration", "must have 3 entries"),
    "jerk limit length": ([(("limits", "jerk"), [1000.0] * 2)], "limits.jerk", "must have 3 entries (one per joint of park3r)"),
    "box centre length": ([(O0 + ("box", "centre"), [0.0, 0.0])], "obstacles[0].box.centre", "must have 3 entries (x, y, z)"),
    "box size length": ([(O1 + ("box", "size"), [0.3] * 4)], "obstacles[1].box.size", "must have 3 entries (edge lengths x, y, z)"),
    "box rpy length": ([(O0 + ("box", "rpy"), [0.0])], "obstacles[0].box.rpy", "must have 3 entries (roll, pitch, yaw)"),
    "seed length": ([(O1 + ("seeds", 1), [0.1, 0.1])], "obstacles[1].seeds[1]", "must have 3 entries (x, y, z), not 2"),
    "polytope vertex length": ([(O1, {"polytope": {"vertices": TETRA[:3] + [[1.0, 1.0]]}})], "obstacles[1].polytope.vertices[3]", "must have 3 entries"),
    # NaN and infinities
    "time nan": ([(("motion", "time"), NAN)], "motion.time", "must be a finite number (nan and inf are not allowed)"),
    "time inf": ([(("motion", "time"), INF)], "motion.time", "must be a finite number"),
    "time huge integer": ([(("motion", "time"), 10**400)], "motion.time", "must be a finite number"),
    "position inf": ([(("motion", "start", "position", 1), INF)], "motion.start.position[1]", "must be a finite number"),
    "velocity nan": ([(("motion", "goal", "velocity", 0), NAN)], "motion.goal.velocity[0]", "must be a finite number"),
    "acceleration -inf": ([(("motion", "start", "acceleration", 2), -INF)], "motion.start.acceleration[2]", "must be a finite number"),
    "limit nan": ([(("limits", "velocity", 0), NAN)], "limits.velocity[0]", "must be a finite number"),
    "limit inf": ([(("limits", "torque", 2), INF)], "limits.torque[2]", "must be a finite number"),
    "centre -inf": ([(O0 + ("box", "centre", 0), -INF)], "obstacles[0].box.centre[0]", "must be a finite number"),
    "size inf": ([(O0 + ("box", "size", 0), INF)], "obstacles[0].box.size[0]", "must be a finite number"),
    "rpy nan": ([(O1 + ("box", "rpy", 2), NAN)], "obstacles[1].box.rpy[2]", "must be a finite number"),
    "seed nan": ([(O0 + ("seeds", 0, 2), NAN)], "obstacles[0].seeds[0][2]", "must be a finite number"),
    "vertex inf": ([(O1, {"polytope": {"vertices": TETRA[:3] + [[0.0, INF, 0.0]]}})], "obstacles[1].polytope.vertices[3][1]", "must be a finite number"),
    "relative_decrease nan": ([(("optimizer", "relative_decrease"), NAN)], "optimizer.relative_decrease", "must be a finite number"),
    "obstacle_tolerance inf": ([(("optimizer", "obstacle_tolerance"), INF)], "optimizer.obstacle_tolerance", "must be a finite number"),
    "penalty_factor inf": ([(("optimizer", "penalty_factor"), INF)], "optimizer.penalty_factor", "must be a finite number"),
    "initial_penalty_ratio nan": ([(("optimizer", "initial_penalty_ratio"), NAN)], "optimizer.initial_penalty_ratio", "must be a finite number"),
    "max_line_searches inf": ([(("optimizer", "max_line_searches"), INF)], "optimizer.max_line_searches", "must be an integer >= 1"),
    "reference J_d nan": ([(R0 + ("J_d",), NAN)], "reference[0].J_d", "must be a finite number"),
    "reference J_o inf": ([(R0 + ("J_o",), INF)], "reference[0].J_o", "must be a finite number"),
    # values out of range
    "time zero": ([(("motion", "time"), 0.0)], "motion.time", "must be a positive number"),
    "time negative": ([(("motion", "time"), -1.0)], "motion.time", "must be a positive number"),
    "k two": ([(("path", "knot_intervals"), 2)], "path.knot_intervals", "needs k >= 3"),
    "k zero": ([(("path", "knot_intervals"), 0)], "path.knot_intervals", "must be an integer >= 3 (the boundary elimination"),
    "k negative": ([(("path", "knot_intervals"), -20)], "path.knot_intervals", "needs k >= 3"),
    "l zero": ([(("path", "samples"), 0)], "path.samples", "must be an integer >= 1"),
    "l negative": ([(("path", "samples"), -100)], "path.samples", "must be an integer >= 1"),
    "torque zero": ([(("limits", "torque", 2), 0.0)], "limits.torque[2]", "must be a positive number"),
    "velocity limit negative": ([(("limits", "velocity", 1), -12.0)], "limits.velocity[1]", "must be a positive number"),
    "jerk limit zero": ([(("limits", "jerk", 0), 0)], "limits.jerk[0]", "must be a positive number"),
    "box size zero": ([(O0 + ("box", "size", 0), 0.0)], "obstacles[0].box.size[0]", "must be a positive number"),
    "box size negative": ([(O1 + ("box", "size", 1), -0.3)], "obstacles[1].box.size[1]", "must be a positive number"),
    "polytope three vertices": ([(O1, {"polytope": {"vertices": TETRA[:3]}})], "obstacles[1].polytope.vertices", "must have at least 4 points (a polytope needs at least 4 vertices), not 3"),
    "box seed outside": ([(O0 + ("seeds", 1), [0.2, 0.0, 0.0])], "obstacles[0].seeds[1]", "seed point must lie strictly inside the box: |x| < 0.15, |y| < 0.15, |z| < 0.15 in box coordinates"),
    "box seed on the surface": ([(O1 + ("seeds", 0), [0.0, 0.0, -0.15])], "obstacles[1].seeds[0]", "strictly inside the box"),
    "box seed outside a flat box": ([(O0 + ("box", "size"), [0.3, 0.3, 0.1])], "obstacles[0].seeds[0]", "|z| < 0.05"),
    "combination index too large": ([(("search", "combinations", 1), [1, 2])], "search.combinations[1][1]", "seed index out of range: obstacles[1] ('obstacle 2') has 2 seed(s), indices 0..1"),
    "combination index negative": ([(("search", "combinations", 0), [-1, 0])], "search.combinations[0][0]", "seed index out of range"),
    "combination too short": ([(("search", "combinations", 3), [1])], "search.combinations[3]", "must have 2 seed indices (one per obstacle), not 1"),
    "combination too long": ([(("search", "combinations", 3), [1, 0, 0])], "search.combinations[3]", "must have 2 seed indices (one per obstacle), not 3"),
    "duplicate combination": ([(("search", "combinations", 3), [1, 1])], "search.combinations[3]", "duplicate combination (same as search.combinations[1])"),
    "empty combinations": ([(("search", "combinations"), []), (("search", "labels"), DELETE), (("reference",), DELETE)], "search.combinations", "must not be empty"),
    "too few labels": ([(("search", "labels"), ["global", "local"])], "search.labels", "must have one label per combination (4), not 2"),
    "too many labels": ([(("search", "labels"), list("abcde"))], "search.labels", "must have one label per combination (4), not 5"),
    "labels with all": ([(("search", "combinations"), "all")], "search.labels", 'labels need an explicit list in search.combinations (not "all")'),
    "duplicate labels": ([(("search", "labels", 2), "global")], "search.labels[2]", "duplicate label (search.labels[0] has it too)"),
    "unknown method": ([(("optimizer", "method"), "slow")], "optimizer.method", "must be one of 'fast', 'paper'"),
    "unknown constrained_solver": ([(("optimizer", "constrained_solver"), "interior")], "optimizer.constrained_solver", "must be one of 'augmented', 'sqp'"),
    "constrained_solver not a string": ([(("optimizer", "constrained_solver"), 1)], "optimizer.constrained_solver", "must be one of 'augmented', 'sqp'"),
    "relative_decrease zero": ([(("optimizer", "relative_decrease"), 0.0)], "optimizer.relative_decrease", "must be a positive number"),
    "obstacle_tolerance negative": ([(("optimizer", "obstacle_tolerance"), -1e-5)], "optimizer.obstacle_tolerance", "must be a positive number"),
    "penalty_factor zero": ([(("optimizer", "penalty_factor"), 0.0)], "optimizer.penalty_factor", "must be a positive number"),
    "penalty_factor one": ([(("optimizer", "penalty_factor"), 1)], "optimizer.penalty_factor", "must be greater than 1 (the penalty weight w_o must grow)"),
    "initial_penalty_ratio negative": ([(("optimizer", "initial_penalty_ratio"), -100.0)], "optimizer.initial_penalty_ratio", "must be a positive number"),
    "max_bfgs_runs zero": ([(("optimizer", "max_bfgs_runs"), 0)], "optimizer.max_bfgs_runs", "must be an integer >= 1"),
    "max_line_searches zero": ([(("optimizer", "max_line_searches"), 0)], "optimizer.max_line_searches", "must be an integer >= 1"),
    "threads negative": ([(("optimizer", "threads"), -1)], "optimizer.threads", "must be an integer >= 0 (0 = all cores)"),
    "reference combination not searched": ([(("search", "combinations"), [[0, 0], [1, 1], [0, 1]]), (("search", "labels"), DELETE)], "reference[3].combination", "is not one of the combinations in search.combinations"),
    "reference combination out of range": ([(R0 + ("combination",), [0, 5])], "reference[0].combination[1]", "seed index out of range"),
    "reference combination length": ([(R0 + ("combination",), [0])], "reference[0].combination", "must have 2 seed indices"),
    "duplicate reference": ([(("reference", 1, "combination"), [0, 0])], "reference[1].combination", "duplicate reference for this combination (reference[0] has it)"),
    "reference J_d negative": ([(R0 + ("J_d",), -0.2)], "reference[0].J_d", "must be a non-negative number"),
    "reference J_o negative": ([(R0 + ("J_o",), -1e-9)], "reference[0].J_o", "must be a non-negative number"),
    "reference bfgs_runs zero": ([(R0 + ("bfgs_runs",), 0), (R0 + ("line_searches",), [])], "reference[0].bfgs_runs", "must be an integer >= 1"),
    "reference line_searches negative": ([(R0 + ("line_searches", 1), -68)], "reference[0].line_searches[1]", "must be an integer >= 0"),
    "reference line_searches count": ([(R0 + ("line_searches",), [86, 68, 10])], "reference[0].line_searches", "must have one count per BFGS run (bfgs_runs = 2), not 3"),
}


@pytest.mark.parametrize("edits, field, fragment", list(CASES.values()), ids=list(CASES))
def test_validation_error(base, edits, field, fragment):
    for path, value in edits:
        edit(base, path, value)
    expect_error(base, field, fragment)


def test_error_value_is_the_offending_value(base):
    edit(base, ("motion", "time"), -1.0)
    err = expect_error(base, "motion.time", "must be a positive number")
    assert err.value == -1.0
    assert str(err) == "<dict>: motion.time: must be a positive number (got -1.0)"


def test_unknown_key_error_carries_its_value(base):
    edit(base, ("limits", "torqe"), [1.0, 2.0, 3.0])
    err = expect_error(base, "limits.torqe", "unknown key 'torqe' in [limits]")
    assert err.value == [1.0, 2.0, 3.0]


def test_missing_key_value_is_none(base):
    del base["motion"]["time"]
    err = expect_error(base, "motion.time", "required key 'time' is missing in [motion]")
    assert err.value is None and str(err).endswith("(got None)")


def test_document_not_a_table():
    err = expect_error([1, 2], "<document>", "must be a table")
    assert err.value == [1, 2]


def test_source_names_the_file(base):
    edit(base, ("motion", "time"), 0)
    expect_error(base, "motion.time", "must be a positive number", source="examples/x.toml")


def test_error_str_is_one_line():
    err = ProblemError("a.toml", "obstacles[0].name", "bad\nname\r\n  here", "two\nlines")
    assert str(err) == "a.toml: obstacles[0].name: bad name here (got 'two\\nlines')"
    assert len(str(err).splitlines()) == 1
    assert (err.file, err.field, err.value) == ("a.toml", "obstacles[0].name", "two\nlines")


# ------------------------------------------------------------------------------------------
# Polytopes: the native convex validation, its wrapping, and the fallback without it


def test_polytope_validator_wrapping_vertices(base, monkeypatch):
    calls = []

    def fake(vertices, seed):
        calls.append((vertices, seed))
        raise ValueError("vertex 4 is not an extreme point\nof the hull")

    monkeypatch.setattr(growpath._core, "validate_convex_body", fake, raising=False)
    err = expect_error(polytope_problem(base, CUBE + [[0.0, 0.0, 0.0]]), "obstacles[0].polytope.vertices", "not a valid convex body: vertex 4 is not an extreme point of the hull")
    assert err.value == CUBE + [[0.0, 0.0, 0.0]]
    (vertices, seed), = calls
    assert seed == [0.0, 0.0, 0.0]  # the centroid, in obstacle coordinates
    assert isinstance(vertices, list) and all(isinstance(v, list) and len(v) == 3 for v in vertices)


def test_polytope_validator_wrapping_seeds(base, monkeypatch):
    calls = []

    def fake(vertices, seed):
        calls.append(seed)
        if seed[0] > 0.5:
            raise ValueError("seed point is not in the interior")

    monkeypatch.setattr(growpath._core, "validate_convex_body", fake, raising=False)
    data = polytope_problem(base, [[2.0 * x, y, z] for x, y, z in CUBE], [[0.0, 0.0, 0.0], [0.4, 0.0, 0.0], [1.9, 0.0, 0.0]])
    err = expect_error(data, "obstacles[0].seeds[2]", "seed point must lie strictly inside the polytope: seed point is not in the interior")
    assert err.value == [1.9, 0.0, 0.0]
    assert calls == [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.4, 0.0, 0.0], [1.9, 0.0, 0.0]]


def test_native_polytope_accepts_cube(base):
    p = problem_from_dict(polytope_problem(base, CUBE, [[0.0, 0.0, 0.0], [0.9, -0.9, 0.9]]))
    assert p.obstacles[0].kind == "polytope"


def test_native_polytope_degenerate(base):
    flat = [[x, y, 0.0] for x, y in ((0, 0), (1, 0), (0, 1), (1, 1))]
    expect_error(polytope_problem(base, flat), "obstacles[0].polytope.vertices", "not a valid convex body")


def test_native_polytope_seed_outside(base):
    data = polytope_problem(base, CUBE, [[0.0, 0.0, 0.0], [1.5, 0.0, 0.0]])
    expect_error(data, "obstacles[0].seeds[1]", "seed point must lie strictly inside the polytope")


def test_native_polytope_seed_on_surface(base):
    data = polytope_problem(base, CUBE, [[1.0, 0.0, 0.0]])
    expect_error(data, "obstacles[0].seeds[0]", "seed point must lie strictly inside the polytope")


# ------------------------------------------------------------------------------------------
# Files


def test_load_problem_file_not_found(tmp_path):
    path = tmp_path / "missing.toml"
    with pytest.raises(ProblemError) as info:
        load_problem(path)
    err = info.value
    assert (err.file, err.field) == (str(path), "<file>")
    assert str(err) == f"{path}: <file>: file not found (got {str(path)!r})"


def test_load_problem_directory(tmp_path):
    with pytest.raises(ProblemError) as info:
        load_problem(tmp_path)
    assert info.value.field == "<file>" and "cannot read file" in str(info.value)


def test_load_problem_toml_syntax_error(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[robot]\nbuiltin = "park3r"\n[motion]\ntime = \n')
    with pytest.raises(ProblemError) as info:
        load_problem(str(path))
    err = info.value
    assert (err.file, err.field) == (str(path), "<file>")
    assert "invalid TOML" in str(err) and "line 4" in str(err)
    assert err.value == "time = "
    assert "\n" not in str(err)


def test_load_problem_not_utf8(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'[robot]\nbuiltin = "p\xe4rk3r"\n')
    with pytest.raises(ProblemError) as info:
        load_problem(path)
    assert info.value.field == "<file>" and "not UTF-8" in str(info.value)


def test_load_problem_toml_nan_and_inf(tmp_path):
    text = PACKAGED.read_text()
    for literal, field in (("time = nan", "motion.time"), ("time = inf", "motion.time"), ("time = -inf", "motion.time")):
        path = tmp_path / "x.toml"
        path.write_text(text.replace("time = 1.0", literal, 1))
        with pytest.raises(ProblemError) as info:
            load_problem(path)
        assert info.value.field == field and "must be a finite number" in str(info.value)
    path.write_text(text.replace("torque = [1000.0, 1000.0, 200.0]", "torque = [1000.0, nan, 200.0]"))
    with pytest.raises(ProblemError, match=r"limits\.torque\[1\]: must be a finite number"):
        load_problem(path)


def test_load_problem_message_names_relative_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    pathlib.Path("examples").mkdir()
    pathlib.Path("examples/x.toml").write_text(PACKAGED.read_text().replace("time = 1.0", "time = -1.0"))
    with pytest.raises(ProblemError) as info:
        load_problem("examples/x.toml")
    assert str(info.value) == "examples/x.toml: motion.time: must be a positive number (got -1.0)"
