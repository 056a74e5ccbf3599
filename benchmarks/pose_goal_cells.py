"""The cells of benchmarks/cells/ with their goal given as a tool pose, under two builds side by side.

Each cell's goal posture becomes the pose of its arm's tip (``robot.tip``) there (``[motion.goal]
pose = {frame, position, quaternion}``, from growpath's forward kinematics), written to a folder
of its own; then ``benchmarks/compare_automatic.py`` runs the automatic search of every such cell
under both builds in interleaved rounds (each run a child process whose PYTHONPATH is one build's
``python`` folder) and prints their times, J_d and ratios side by side.

    .venv/bin/python benchmarks/pose_goal_cells.py OLD_PYTHON_DIR NEW_PYTHON_DIR ROUNDS OUT_DIR [CELL.toml ...]

OLD_PYTHON_DIR: a worktree of the older commit with its ``_core`` built in (see
growpath.bench_base's docstring). Without cells: every cell of benchmarks/cells/.
"""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def pose_goal_text(cell: Path) -> str:
    """The cell's text with ``[motion.goal] position = [...]`` replaced by the pose of the arm's
    tip (``robot.tip``) at that posture."""
    from scipy.spatial.transform import Rotation

    from growpath import _core
    from growpath.planner import robot_model
    from growpath.problem import load_problem

    problem = load_problem(cell)
    robot = robot_model(problem)
    poses = [np.asarray(t) for t in _core.forward_kinematics(robot, [float(x) for x in problem.goal.position])]
    frame = problem.urdf.tip
    group, offset = next((g, np.asarray(pose)) for link, g, pose in problem.urdf.load().link_frames if link == frame)
    pose = poses[group] @ offset
    x, y, z, w = Rotation.from_matrix(pose[:3, :3]).as_quat()
    position = ", ".join(f"{v:.12g}" for v in pose[:3, 3])
    quaternion = ", ".join(f"{v:.15g}" for v in (w, x, y, z))
    text = cell.read_text()
    goal = re.compile(r"(\[motion\.goal\][^\[]*?)position = \[[^\]]*\]", re.S)
    assert goal.search(text), f"{cell}: no [motion.goal] position"
    return goal.sub(lambda m: m.group(1) + f'pose = {{ frame = "{frame}", position = [{position}], quaternion = [{quaternion}] }}', text, count=1)


def main(argv: list[str]) -> None:
    if len(argv) < 4:
        sys.exit(__doc__)
    old, new, rounds, out = argv[:4]
    cells = [Path(c) for c in argv[4:]] or sorted((REPO / "benchmarks" / "cells").glob("*.toml"))
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    for cell in cells:
        target = out_dir / f"{cell.stem}_pose.toml"
        target.write_text(pose_goal_text(cell))
        files.append(str(target))
    subprocess.run([sys.executable, str(REPO / "benchmarks" / "compare_automatic.py"), old, new, rounds, *files], check=True)


if __name__ == "__main__":
    main(sys.argv[1:])
