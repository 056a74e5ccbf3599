"""Tool-pose goals solved by the SQP (optimize/sqp.rs with the free goal posture as variables,
objective/pose_goal.rs's rows): the answer meets the pose to 1e-6 m and 1e-6 rad by Pinocchio's
kinematics, the diagnostics name the solver (results.json ``constraints.solver``, the table's
posture note), and the automatic search gives the same bits on 1 and 2 threads."""

import json
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

import growpath
from growpath.planner import solve_seed
from growpath.problem import load_problem
from growpath.results import table_data, write_results

from test_pose_goal import pinocchio_frame

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
from pose_goal_cells import pose_goal_text  # noqa: E402


def hand_error(q, target):
    reached = pinocchio_frame(q, "panda_hand", opening=0.04)
    return np.linalg.norm(reached.translation - target[:3, 3]), np.linalg.norm(pin.log3(reached.rotation @ target[:3, :3].T))


def test_the_panda_pose_goal_is_answered_by_the_sqp(tmp_path):
    problem = load_problem(REPO / "examples" / "panda_pose_goal.toml")
    result = solve_seed(problem)
    assert result.converged, result.message
    assert result.constraints["solver"] == "sqp" and "SQP" in result.message, result.message
    q_end = result.trajectory.q[-1]
    assert np.allclose(q_end, result.postures["goal"], rtol=0, atol=1e-12)
    position, orientation = hand_error(q_end, problem.goal.pose.target)
    print(f"panda_pose_goal: SQP, pose error {position:.1e} m, {orientation:.1e} rad (Pinocchio), J_d {result.J_d:.6f}")
    assert position <= 1e-6 and orientation <= 1e-6
    assert result.certificate["certified"]
    search = growpath.planner.SearchResult(problem, "fast", (result,), 0, 0.0)
    assert any("solved by the SQP" in note for note in table_data(search)["notes"]), table_data(search)["notes"]
    write_results(search, tmp_path)
    written = json.loads((tmp_path / "results.json").read_text())
    assert written["paths"][0]["constraints"]["solver"] == "sqp"
    assert written["ik_branches"]["goal"]["branch"] == 1


def test_a_pose_goal_search_gives_the_same_bits_on_one_or_two_threads(tmp_path):
    file = tmp_path / "ur5_wall_pose.toml"
    file.write_text(pose_goal_text(REPO / "benchmarks" / "cells" / "ur5_wall.toml"))
    problem = load_problem(file)
    one, two = growpath.global_search(problem, threads=1), growpath.global_search(problem, threads=2)
    assert one.best is not None and one.best.constraints["solver"] == "sqp", one.best.message if one.best else one.paths
    assert len(one.paths) == len(two.paths)
    for a, b in zip(one.paths, two.paths):
        assert a.J_d == b.J_d and (a.free == b.free).all() and a.postures == b.postures
    assert max(one.best.postures["pose_errors"]["goal"]) <= 1e-6
