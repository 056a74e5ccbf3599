"""Does ur5_pillar have a second route? (issue 12; the evidence cited in the module doc of
crates/growpath/src/search/automatic.rs.)

Solves benchmarks/cells/ur5_pillar.toml in full (penalty loop at the problem's sampling, then the
augmented Lagrangian with the margin held between the samples, as the automatic search's full
solves) from initial paths built by hand: the paper's minimum-jerk line plus a half-sine bump of
several joints whose middle passes through a via configuration (arm folded low on the pillar's
near side: a collision-free initial path; tool over the pillar), and prints per solve J_d, the
tool's distance from the base axis and height around mid-time, and Coal's least distance over a
2 kHz resampling (tests/coal_clearance.py). Run: .venv/bin/python benchmarks/ur5_pillar_routes.py
"""

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

import growpath
from growpath.planner import _finish, _options, build_planner
from growpath.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import coal_clearance  # noqa: E402

#: Mid-time configuration of the straight joint-space line.
LINE_MIDDLE = np.array([0.0, -1.2, 1.5, -1.87, -1.5708, 0.0])
#: Via configurations at mid-time (q1 = 0.1 rad: the pillar's azimuth).
VIA = {
    "folded low, near side (collision-free start)": [0.1, -1.9, 2.35, -1.8, -1.5708, 0.0],
    "tool over the pillar (0.52 m from the axis, z 0.85 m)": [0.1, -1.35, 0.6, -1.6, -1.5708, 0.0],
    "elbow bent +1.1 rad, shoulder -0.6, wrist -0.53": list(LINE_MIDDLE + [0.0, -0.6, 1.1, -0.53, 0.0, 0.0]),
}


def main():
    problem = load_problem(ROOT / "benchmarks" / "cells" / "ur5_pillar.toml")
    combination = (0,) * len(problem.obstacles)
    unconstrained = dataclasses.replace(problem, constraints=None)
    k = problem.knot_intervals
    model = growpath.planner.robot_model(problem)
    for name, via in VIA.items():
        began = time.perf_counter()
        planner = build_planner(problem, combination)
        free = np.asarray(planner.initial_guess(), dtype=float).copy()
        for joint, delta in enumerate(np.asarray(via) - LINE_MIDDLE):
            for c in range(1, k):
                free[joint * (k - 1) + c - 1] += delta * np.sin(np.pi * c / k)
        penalty = build_planner(unconstrained, combination)
        start_Jo = penalty.evaluate(free, 1.0)["J_o"]
        warm = penalty.solve(start=free.tolist(), **_options(unconstrained, None))
        path = _finish(problem, combination, planner, planner.solve(start=list(warm["free"]), **_options(problem, None)), None)
        q = path.trajectory.q
        middle = len(q) // 2
        tool = []
        for sample in q[middle - 3: middle + 4]:
            p = np.asarray(growpath._core.forward_kinematics(model, sample.tolist())[-1])[:3, 3]
            tool.append(f"({np.hypot(p[0], p[1]):.2f}, {p[2]:.2f})")
        distance, instant, pair = coal_clearance.min_distance(problem, path)
        print(f"{name}: initial J_o {start_Jo:.2e}; J_d {path.J_d:.5f}, converged {path.converged}; "
              f"tool (distance from the axis, z) m around mid-time {' '.join(tool)}; "
              f"Coal least distance {1000 * distance:.2f} mm ({pair}); {time.perf_counter() - began:.1f} s", flush=True)


if __name__ == "__main__":
    main()
