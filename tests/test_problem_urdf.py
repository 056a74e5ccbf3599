"""Problem files with a URDF robot: the [robot] keys urdf, tip, base, package_dirs, urdf_package,
max_vertices; URDF joint limits on start/goal; default torque/velocity limits; every new error;
the planner builds and solves the URDF chain; the CLI refuses bad URDFs with exit status 2."""

import copy
import pathlib

import numpy as np
import pytest

import growpath
from growpath.cli import main
from growpath.planner import robot_model, solve_seed
from growpath.problem import ProblemError, load_problem, problem_from_dict

from test_urdf import SYNTHETIC, write_mesh

REPO = pathlib.Path(__file__).resolve().parent.parent
UR5_CELL = REPO / "examples" / "ur5_cell.toml"

PROBLEM = """\
[robot]
urdf = "arm/synthetic.urdf"
tip = "tool"
{robot_extra}

[motion]
time = 1.0
[motion.start]
position = [0.0, -0.5, 0.05]
[motion.goal]
position = [1.0, 0.5, 0.2]

[path]
knot_intervals = 4
samples = 20

[limits]
{limits}
"""
LIMITS = "jerk = [1000.0, 1000.0, 1000.0]"


@pytest.fixture
def folder(tmp_path):
    arm = tmp_path / "arm"
    (arm / "meshes").mkdir(parents=True)
    write_mesh(arm / "meshes" / "blob.stl")
    (arm / "synthetic.urdf").write_text(SYNTHETIC)
    return tmp_path


def write(folder, robot_extra="", limits=LIMITS, urdf=None, name="problem.toml"):
    if urdf is not None:
        (folder / "arm" / "synthetic.urdf").write_text(urdf)
    path = folder / name
    path.write_text(PROBLEM.format(robot_extra=robot_extra, limits=limits))
    return path


def expect(path, field, fragment):
    with pytest.raises(ProblemError) as info:
        load_problem(path)
    err = info.value
    text = str(err)
    assert err.field == field, text
    assert fragment in text, text
    assert "\n" not in text
    assert text.startswith(f"{path}: {field}: ")
    return err


def test_urdf_robot_problem_defaults_and_round_trip(folder):
    path = write(folder)
    p = load_problem(path)
    assert p.robot == "synthetic" and p.dof == 3
    assert p.urdf.file == str(folder / "arm" / "synthetic.urdf") and p.urdf.tip == "tool" and p.urdf.base is None
    assert p.limits.torque.tolist() == [50.0, 40.0, 100.0]  # the URDF's effort limits
    assert p.limits.velocity.tolist() == [3.0, 2.5, 0.5]  # its velocity limits
    assert p.limits.jerk.tolist() == [1000.0] * 3
    again = problem_from_dict(p.to_dict(), source=p.source)
    assert again == p
    robot = robot_model(p)
    assert robot.dof == 3 and robot.joint_names == ["j1", "j2", "j3"]
    # explicit limits win over the URDF's
    p = load_problem(write(folder, limits=LIMITS + "\ntorque = [1.0, 2.0, 3.0]"))
    assert p.limits.torque.tolist() == [1.0, 2.0, 3.0] and p.limits.velocity.tolist() == [3.0, 2.5, 0.5]


def test_package_dirs_relative_to_the_problem_file(folder):
    package = folder / "share" / "mypkg"
    (package / "meshes").mkdir(parents=True)
    write_mesh(package / "meshes" / "blob.stl")
    urdf = SYNTHETIC.replace("meshes/blob.stl", "package://mypkg/meshes/blob.stl")
    p = load_problem(write(folder, 'package_dirs = ["share"]\nbase = "world"\nmax_vertices = 24', urdf=urdf))
    assert p.urdf.package_dirs == (str(folder / "share"),) and p.urdf.base == "world"
    assert p.urdf.max_vertices == 24
    assert all(len(b["vertices"]) <= 24 for link in p.urdf.load().bodies for b in link if b["type"] == "polytope")
    expect(write(folder, 'package_dirs = ["elsewhere"]', urdf=urdf), "robot.urdf", "package 'mypkg'")


def test_urdf_joint_limits_are_checked_on_start_and_goal(folder):
    path = write(folder)
    text = path.read_text().replace("position = [1.0, 0.5, 0.2]", "position = [1.0, 0.5, 0.4]")
    path.write_text(text)
    err = expect(path, "motion.goal.position[2]",
                 "j3 of synthetic at 0.4 m is outside its limits [0 m, 0.3 m]: give a goal position within them")
    assert err.value == 0.4
    # a continuous joint has no limits
    path.write_text(text.replace("[1.0, 0.5, 0.4]", "[100.0, 0.5, 0.2]"))
    assert load_problem(path).goal.position[0] == 100.0


def test_urdf_robot_errors(folder):
    expect(write(folder, 'builtin = "park3r"'), "robot", "needs exactly one of the keys 'builtin' and 'urdf'")
    path = write(folder)
    path.write_text(path.read_text().replace('tip = "tool"\n', ""))
    expect(path, "robot.tip", "required key 'tip' is missing in [robot]")
    path.write_text(path.read_text().replace('urdf = "arm/synthetic.urdf"', 'urdf = "arm/none.urdf"\ntip = "tool"'))
    expect(path, "robot.urdf", "file not found")
    expect(write(folder, 'colour = "red"'), "robot.colour", "unknown key 'colour' in [robot] (allowed: urdf, tip")
    expect(write(folder, "max_vertices = 4"), "robot.max_vertices", "must be an integer >= 8")
    expect(write(folder, 'base = "side_link"'), "robot.tip", "is not below base link 'side_link'")
    expect(write(folder, 'base = "l3"'), "robot.urdf", "has no moving joint")
    p = write(folder)
    p.write_text(p.read_text().replace('tip = "tool"', 'tip = "hand"'))
    expect(p, "robot.tip", "unknown tip link 'hand'")
    expect(write(folder, 'urdf_package = "no-such-growpath-package"'), "robot.urdf_package", "is not installed")
    expect(write(folder, limits="torque = [1.0, 1.0, 1.0]"), "limits.jerk", "required key 'jerk' is missing in [limits]")
    no_effort = SYNTHETIC.replace('effort="40" ', "")
    expect(write(folder, urdf=no_effort), "limits.torque", "no positive effort limit for joint 'j2'")


@pytest.mark.parametrize("case,urdf,fragment", [
    ("entity", SYNTHETIC.replace('<?xml version="1.0"?>', '<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY e "x">]>'), "entity declaration"),
    ("malformed", SYNTHETIC.replace("</robot>", ""), "malformed XML"),
    ("escaping mesh", SYNTHETIC.replace("meshes/blob.stl", "../../outside.stl"), "leaves the robot's folder"),
    ("missing mesh", SYNTHETIC.replace("meshes/blob.stl", "meshes/gone.stl"), "not found"),
    ("floating joint", SYNTHETIC.replace('name="j3" type="prismatic"', 'name="j3" type="floating"'), "joint type 'floating'"),
])
def test_bad_urdf_in_a_problem_file(folder, case, urdf, fragment, capsys):
    path = write(folder, urdf=urdf)
    err = expect(path, "robot.urdf", fragment)
    assert str(folder / "arm" / "synthetic.urdf") in str(err)
    out = folder / "out"
    assert main(["solve", str(path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and fragment in captured.err
    assert not out.exists()


def test_urdf_problem_solves(folder):
    path = write(folder)
    text = path.read_text() + """
[[obstacles]]
box = { centre = [0.3, 0.3, 0.3], size = [0.1, 0.1, 0.1] }
"""
    path.write_text(text)
    p = load_problem(path)
    result = solve_seed(p)
    assert result.converged, result.message
    t = result.trajectory
    assert np.allclose(t.q[0], p.start.position) and np.allclose(t.q[-1], p.goal.position)
    # the torques of the planner are the URDF robot's (Pinocchio-checked in test_urdf.py)
    robot = robot_model(p)
    m = len(t.t) // 2
    tau = growpath._core.rnea(robot, t.q[m].tolist(), t.qd[m].tolist(), t.qdd[m].tolist())
    assert np.allclose(tau, t.tau[m], rtol=1e-12, atol=1e-12)


def test_ur5_cell_example_loads_from_the_installed_package():
    p = load_problem(UR5_CELL)
    assert p.robot == "ur5" and p.dof == 6
    assert p.urdf.file.endswith("robots/ur_description/urdf/ur5_robot.urdf")
    assert p.limits.torque.tolist() == [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
    arm = p.urdf.load()
    # The example uses 24-vertex polytopes (for speed): they stick out by at most about 4 cm.
    assert p.urdf.max_vertices == 24 and 0.0 < arm.max_inflation < 0.05


def _with_obstacle(path, body: str, name: str = "probe"):
    path.write_text(path.read_text() + f'\n[[obstacles]]\nname = "{name}"\n{body}\n')
    return path


def test_obstacle_overlapping_the_fixed_base_link_is_refused(folder, capsys):
    """The base link's box (0.3 x 0.3 x 0.1, at (0.1, 0, 0.05) yawed by 0.3 under the root link
    "world") is fixed: an obstacle that overlaps it stops the set-up with one line naming it."""
    inside = 'sphere = { centre = [0.1, 0.0, 0.05], radius = 0.02 }'
    err = expect(_with_obstacle(write(folder), inside, "crate"), "obstacles[0]",
                 "overlaps the fixed base link 'base' (collision[0] box): no path can avoid it; move the obstacle, or if "
                 "the base stands on it allow the pair: [allowed_collisions] pairs = [[\"base\", \"crate\"]]")
    assert err.value == "crate"
    # A corner of the yawed box: inside it only if the yaw is applied.
    corner = np.array([0.1, 0.0]) + np.array([[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]]) @ [0.14, 0.14]
    expect(_with_obstacle(write(folder), f"sphere = {{ centre = [{corner[0]}, {corner[1]}, 0.05], radius = 0.005 }}"),
           "obstacles[0]", "overlaps the fixed base link 'base'")
    # Just above the box top (z = 0.1), and off a side of the yawed box: apart, accepted.
    assert load_problem(_with_obstacle(write(folder), 'sphere = { centre = [0.1, 0.0, 0.111], radius = 0.01 }')).obstacles[0].kind == "sphere"
    assert load_problem(_with_obstacle(write(folder), 'sphere = { centre = [0.25, -0.155, 0.05], radius = 0.005 }'))
    # The second obstacle is named when it is the one that overlaps; the CLI stops with status 2.
    path = _with_obstacle(_with_obstacle(write(folder), 'box = { centre = [0.3, 0.3, 0.3], size = [0.1, 0.1, 0.1] }', "clear"),
                          'box = { centre = [0.1, 0.0, -0.02], size = [1.0, 1.0, 0.1] }', "floor")
    expect(path, "obstacles[1]", "overlaps the fixed base link 'base'")
    out = folder / "out"
    assert main(["solve", str(path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and "obstacles[1]" in captured.err and "'floor'" in captured.err
    assert captured.out == "" and not out.exists()


def test_base_link_check_uses_the_chosen_base_frame(folder):
    """With base = "base" the planner's frame is the base link's own: its box spans z in
    [-0.05, 0.05] there, so a sphere at z = -0.03 overlaps it (below the box in the root frame)."""
    probe = 'sphere = { centre = [0.1, 0.0, -0.03], radius = 0.01 }'
    assert load_problem(_with_obstacle(write(folder), probe))
    expect(_with_obstacle(write(folder, 'base = "base"'), probe), "obstacles[0]", "overlaps the fixed base link 'base'")
