"""The IK branches of a pose goal (growpath.planner.choose_ik_branches,
growpath.problem.pose_goal.ik_branches): a pose whose nearest IK posture collides is solved
through another branch; a pose with no free branch is refused by name. Reference kinematics:
Pinocchio on the same URDF."""

import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from growpath.planner import InadmissibleProblem, check_problem, solve_seed
from growpath.problem import load_problem
from growpath.problem.pose_goal import BRANCH_TOLERANCE, ik_branches

from test_pose_goal import FREE_TARGET, pinocchio_frame, pose_errors, pose_problem_text

CONSTRAINTS = "\n[constraints]\njoint_limits = true\nvelocity_limits = true\ntorque_limits = true\nclearance = 0.01\n"


def box(name, centre, size):
    return f'\n[[obstacles]]\nname = "{name}"\nbox = {{ centre = {list(map(float, centre))}, size = {list(map(float, size))} }}\n'


@pytest.fixture(scope="module")
def open_problem(tmp_path_factory):
    file = tmp_path_factory.mktemp("branches") / "open.toml"
    file.write_text(pose_problem_text(constraints=CONSTRAINTS))
    return load_problem(file)


@pytest.fixture(scope="module")
def branches(open_problem):
    arm = open_problem.urdf.load()
    return ik_branches(open_problem.goal.pose, arm.build(), open_problem.start.position, arm.lower, arm.upper)


def test_branches_are_distinct_within_limits_and_reach_the_pose(open_problem, branches):
    arm = open_problem.urdf.load()
    assert len(branches) >= 4, len(branches)
    assert np.array_equal(branches[0], open_problem.goal.position)  # the parse's nearest first
    for i, q in enumerate(branches):
        assert np.all(q >= arm.lower) and np.all(q <= arm.upper)
        position, orientation = pose_errors(q)
        assert position <= 1e-6 and orientation <= 1e-6, (i, position, orientation)
        for other in branches[:i]:
            assert np.max(np.abs(q - other)) > BRANCH_TOLERANCE
    # Spread over the redundancy and the sign patterns: the elbows (link 4's origin) lie apart.
    elbows = [pinocchio_frame(q, "panda_link4").translation for q in branches]
    assert max(np.linalg.norm(e - elbows[0]) for e in elbows) > 0.15


def test_nearest_branch_in_collision_is_solved_through_another(open_problem, branches, tmp_path):
    # A small block at the nearest branch's elbow (link 4's origin), away from the other
    # branches' elbows: only the nearest is in collision.
    elbows = [pinocchio_frame(q, "panda_link4").translation for q in branches]
    file = tmp_path / "elbow.toml"
    file.write_text(pose_problem_text(constraints=CONSTRAINTS) + box("elbow block", elbows[0], [0.06, 0.06, 0.06]))
    problem = load_problem(file)
    assert np.array_equal(problem.goal.position, branches[0])  # the parse keeps the nearest
    chosen = check_problem(problem)
    pose = chosen.goal.pose
    assert pose.branch > 0 and len(pose.skipped) == pose.branch, pose.skipped
    assert "elbow block" in pose.skipped[0] and "mm" in pose.skipped[0], pose.skipped
    assert np.array_equal(chosen.goal.position, pose.ik_solutions[pose.branch])
    assert np.linalg.norm(pinocchio_frame(chosen.goal.position, "panda_link4").translation - elbows[0]) > 0.05
    result = solve_seed(problem)
    assert result.converged, result.message
    assert result.constraints["solver"] == "sqp", result.message
    q_end = result.trajectory.q[-1]
    position, orientation = pose_errors(q_end)
    assert position <= 1e-6 and orientation <= 1e-6
    assert result.certificate["certified"], result.certificate
    print(f"nearest branch blocked: solved through branch {pose.branch + 1} of {len(pose.ik_solutions)}, J_d {result.J_d:.6f}, "
          f"pose error {position:.1e} m, {orientation:.1e} rad")


def test_a_pose_with_no_free_branch_is_refused_by_name(tmp_path):
    # A block around the hand's target: every branch puts the hand in it.
    file = tmp_path / "enclosed.toml"
    file.write_text(pose_problem_text(constraints=CONSTRAINTS) + box("crate", FREE_TARGET.translation, [0.12, 0.12, 0.12]))
    problem = load_problem(file)
    with pytest.raises(InadmissibleProblem) as refused:
        check_problem(problem)
    text = str(refused.value)
    assert "motion.goal.pose" in text and "IK branches" in text and "crate" in text and "mm" in text, text
    run = subprocess.run([sys.executable, "-m", "growpath.cli", "solve", str(file)], capture_output=True, text=True)
    assert run.returncode == 2 and run.stderr.count("\n") == 1, run.stderr
    assert "crate" in run.stderr and "IK branches" in run.stderr and "Traceback" not in run.stderr, run.stderr
