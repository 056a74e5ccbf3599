"""The planner end to end on the paper's example (PAPER.md section 5, Table 4), and the spline
path against scipy's BSpline."""

import dataclasses
import json

import numpy as np
import pytest
from scipy.interpolate import BSpline

import growpath
from growpath import _core
from growpath.planner import build_planner, robot_model
from growpath.results import search_to_dict

PAPER = growpath.paper_example()
# Table 4 of the paper, in the order of the example's combinations.
PAPER_J_D = {"global": 0.214, "local (1)": 0.261, "local (2)": 0.302, "local (3)": 0.497}


@pytest.fixture(scope="module")
def searches():
    return {method: growpath.global_search(PAPER, method=method) for method in ("fast", "paper")}


@pytest.mark.parametrize("method", ["fast", "paper"])
def test_table_4_is_reproduced(searches, method):
    result = searches[method]
    assert [p.label for p in result.paths] == list(PAPER_J_D)
    for path in result.paths:
        assert path.converged, (path.label, path.message)
        assert path.bfgs_runs == 2, (path.label, path.line_searches)
        assert path.J_o <= 1e-5
        assert abs(path.J_d - PAPER_J_D[path.label]) <= 0.05 * PAPER_J_D[path.label], (path.label, path.J_d)
    j_d = [p.J_d for p in result.paths]
    assert j_d == sorted(j_d), "global < local (1) < local (2) < local (3)"
    assert result.best.label == "global"


@pytest.mark.parametrize("label", list(PAPER_J_D))
def test_fast_and_paper_agree(searches, label):
    fast = next(p for p in searches["fast"].paths if p.label == label)
    paper = next(p for p in searches["paper"].paths if p.label == label)
    assert abs(fast.J_d - paper.J_d) <= 1e-3 * paper.J_d, (fast.J_d, paper.J_d)


def test_fast_line_searches_need_far_fewer_evaluations(searches):
    def per_line_search(path):
        return sum(r.history["evaluations"].sum() for r in path.runs) / sum(path.line_searches)
    for fast, paper in zip(searches["fast"].paths, searches["paper"].paths):
        assert per_line_search(fast) < 0.5 * per_line_search(paper), (per_line_search(fast), per_line_search(paper))


def test_result_json_is_self_consistent(searches, tmp_path):
    """J_d and J_o recomputed from the stored trajectory with the formulas of PAPER.md."""
    written = growpath.write_results(searches["fast"], tmp_path)
    data = json.loads(written["json"].read_text())
    problem = growpath.problem_from_dict(data["problem"])
    robot = robot_model(problem)
    limits = problem.limits
    link_bodies = robot.link_bodies()
    for stored in data["paths"]:
        traj = {k: np.array(v) for k, v in stored["trajectory"].items()}
        l, T = problem.samples, problem.time
        integrand = ((traj["tau"] / limits.torque) ** 2 + (traj["qd"] / limits.velocity) ** 2 + (traj["jerk"] / limits.jerk) ** 2).sum(axis=1)
        j_d = (integrand.sum() - 0.5 * (integrand[0] + integrand[-1])) * T / l
        assert j_d == pytest.approx(stored["J_d"], rel=1e-9)
        j_o = 0.0
        for q in traj["q"]:
            poses = _core.forward_kinematics(robot, q)
            for bodies, pose in zip(link_bodies, poses):
                for spec in bodies:
                    vertices, seed = spec["vertices"], spec["seed"]
                    for obstacle, index in zip(problem.obstacles, stored["combination"]):
                        sigma = _core.growth_function(vertices, seed, pose, obstacle.vertices, obstacle.seeds[index], obstacle.pose)
                        d_link = 0.5 * max(np.linalg.norm(np.subtract(a, b)) for a in vertices for b in vertices)
                        d_obstacle = 0.5 * np.linalg.norm(obstacle.size)
                        j_o += ((d_link + d_obstacle) * max(0.0, 1.0 - sigma)) ** 2
        assert j_o == pytest.approx(stored["J_o"], rel=1e-9)
        for end, state in ((0, problem.start), (-1, problem.goal)):
            for key, expected in (("q", state.position), ("qd", state.velocity), ("qdd", state.acceleration)):
                np.testing.assert_allclose(traj[key][end], expected, atol=1e-9)
        coefficients = np.array(stored["coefficients"])
        assert coefficients.shape == (problem.dof, problem.knot_intervals + 5)
    csv_rows = written["csv"].read_text().splitlines()
    assert len(csv_rows) == problem.samples + 2 and csv_rows[0].startswith("t,q1,q2,q3,qd1")


def test_spline_path_matches_scipy_bspline(searches):
    """Positions and time derivatives up to the jerk, from the stored coefficient matrix."""
    path = searches["fast"].best
    k, T = PAPER.knot_intervals, PAPER.time
    knots = np.arange(-5.0, k + 6.0)  # uniform knots: B_j (column j + 2) spans (j - 3, j + 3)
    s = k * path.trajectory.t / T
    beta = k / T
    for joint in range(PAPER.dof):
        spline = BSpline(knots, path.coefficients[joint], 5, extrapolate=False)
        for order, values in enumerate((path.trajectory.q, path.trajectory.qd, path.trajectory.qdd, path.trajectory.jerk)):
            reference = spline.derivative(order)(s) * beta**order if order else spline(s)
            np.testing.assert_allclose(values[:, joint], reference, rtol=1e-9, atol=1e-9 * np.abs(reference).max())


def test_exact_gradient_matches_the_papers_finite_differences():
    planner = build_planner(PAPER, (0, 0))
    x = planner.initial_guess() + 0.01 * np.sin(np.arange(planner.free_len))
    cost, exact = planner.gradient(x, 10.0)
    cost_fd, fd = planner.gradient(x, 10.0, finite_difference_step=1e-7)
    assert cost["J"] == cost_fd["J"]
    np.testing.assert_allclose(exact, fd, rtol=1e-5, atol=1e-6 * np.abs(exact).max())


def test_results_are_the_same_bits_whatever_the_thread_count():
    one = growpath.global_search(PAPER, threads=1)
    two = growpath.global_search(PAPER, threads=2)
    for a, b in zip(one.paths, two.paths):
        assert a.J_d == b.J_d and a.J_o == b.J_o
        assert np.array_equal(a.free, b.free)
    assert json.dumps(search_to_dict(dataclasses.replace(one, wall_time=0))) == json.dumps(search_to_dict(dataclasses.replace(two, wall_time=0)))


def test_solve_seed_equals_the_same_combination_of_the_search(searches):
    single = growpath.solve_seed(PAPER, (1, 0))
    in_search = next(p for p in searches["fast"].paths if p.combination == (1, 0))
    assert single.J_d == in_search.J_d and np.array_equal(single.free, in_search.free)
    assert single.label == "local (3)"


def test_a_budget_too_small_is_reported_as_not_converged():
    tight = dataclasses.replace(PAPER, optimizer=dataclasses.replace(PAPER.optimizer, max_bfgs_runs=1))
    result = growpath.global_search(tight)
    assert len(result.paths) == 4, "never silently dropped"
    for path in result.paths:
        assert not path.converged and "still above the tolerance" in path.message
    assert result.best is None
