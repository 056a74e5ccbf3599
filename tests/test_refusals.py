"""The main refusals in the user's words (issue 24, item 5), through the real command: a start or
goal posture in collision, a start in self-collision, an unreachable pose and a bad field each
give one line (exit status 2, nothing written) that names the URDF link, the scene object or the
joint, in mm / degrees, without the solver's body indices, and says what to change."""

import os
import re
import subprocess
import sys

import numpy as np

import growpath
from growpath import _core
from growpath.urdf import load_urdf, package_data_dir
from panda_problem import START, panda_problem
from test_admissible import write

#: A 6 cm cube on the Panda's tool flange (panda_link8's origin) at the start posture.
CUBE = '\n[[obstacles]]\nname = "crate_lid"\nbox = {{ centre = {centre}, size = [0.06, 0.06, 0.06] }}\nseeds = [[0.0, 0.0, 0.0]]\n'


def solve(tmp_path, text):
    file = tmp_path / "cell.toml"
    file.write_text(text)
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "growpath", "solve", str(file), "--out", str(out)], capture_output=True, text=True,
                         cwd=tmp_path, timeout=600)
    assert run.returncode == 2, (run.stdout, run.stderr)
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    assert not out.exists()
    assert not re.search(r"\bbody \d|\bpair \d|sigma\*", lines[0]), lines[0]  # no solver vocabulary
    return lines[0]


def flange_centre(q) -> list[float]:
    """World position of panda_link8 (the chain's last frame) at the joint vector q."""
    package = package_data_dir("example-robot-data")
    arm = load_urdf(os.path.join(package, "robots/panda_description/urdf/panda.urdf"), tip="panda_link8", base="panda_link0",
                    package_dirs=[package], max_vertices=24)
    frames = _core.forward_kinematics(arm.build(), list(q))
    return [round(float(x), 6) for x in np.asarray(frames[-1])[:3, 3]]


def test_a_start_in_collision_names_the_link_and_the_object_and_what_to_change(tmp_path):
    start = [float(x) for x in START.strip("[]").split(",")]
    line = solve(tmp_path, panda_problem() + CUBE.format(centre=flange_centre(start)))
    assert "motion.start.position" in line and "the start posture puts link 'panda_link" in line, line
    assert "obstacle 'crate_lid'" in line and " mm" in line, line
    assert "move motion.start clear of it, or move the obstacle" in line, line


def test_a_goal_in_collision_names_the_link_and_the_object(tmp_path):
    goal = [1.1, 0.3, 0.0, -1.9, 0.0, 2.2, 0.785]
    line = solve(tmp_path, panda_problem() + CUBE.format(centre=flange_centre(goal)))
    assert "motion.goal.position" in line and "the goal posture puts link 'panda_link" in line and "'crate_lid'" in line, line
    assert "move motion.goal" in line, line


def test_a_start_closer_than_the_margin_says_which_key_to_lower(tmp_path):
    start = [float(x) for x in START.strip("[]").split(",")]
    centre = flange_centre(start)
    centre[2] += 0.15  # above the flange, within a 300 mm margin of the arm (and farther from the base)
    text = panda_problem().replace("[path]", "[constraints]\nclearance = 0.3\n[path]") + CUBE.format(centre=centre)
    line = solve(tmp_path, text)
    assert "motion.start.position" in line and "obstacle 'crate_lid'" in line, line
    assert "closer than the clearance margin of 300.00 mm" in line and "the start posture puts link 'panda_" in line, line
    assert "lower [constraints] clearance" in line, line


def test_a_start_in_self_collision_names_both_links_and_the_allowed_collisions_table(tmp_path):
    d = growpath.paper_example().to_dict()
    d["robot"] = {"builtin": "park3r", "self_collision": True}
    d["motion"]["start"]["position"] = [0.5, 0.2, -2.9]  # link 3 folded back onto link 1
    line = solve(tmp_path, write(tmp_path, d, "self.toml").read_text())
    assert "motion.start.position" in line and "self-collision" in line, line
    assert re.search(r"link 'link(1|3)' into link 'link(3|1)'", line), line
    assert "change motion.start, or allow the pair in [allowed_collisions]" in line, line


def test_an_unreachable_pose_names_the_frame_in_mm_and_says_what_to_change(tmp_path):
    goal = 'pose = { frame = "panda_link8", position = [2.0, 0.0, 0.5], quaternion = [1.0, 0.0, 0.0, 0.0] }'
    line = solve(tmp_path, panda_problem(goal=goal))
    assert "motion.goal.pose" in line and "'panda_link8'" in line, line
    assert re.search(r"misses it by [0-9.]+ mm and [0-9.]+ deg", line), line
    assert "move the pose within the arm's reach" in line, line


def test_a_start_beyond_a_joint_limit_names_the_joint_in_degrees(tmp_path):
    text = panda_problem().replace(f"position = {START}", "position = [-1.1, 0.3, 0.0, 0.5, 0.0, 2.2, 0.785]", 1)
    line = solve(tmp_path, text)
    assert "motion.start.position[3]" in line and "panda_joint4" in line, line
    assert re.search(r"at 0\.5 rad \(28\.6 deg\) is outside its limits \[-3\.0718 rad \(-176\.0 deg\), -0\.0698 rad \(-4\.0 deg\)\]", line), line
    assert "give a start position within them" in line, line
