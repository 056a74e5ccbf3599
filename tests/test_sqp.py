"""The SQP solver of the constrained mode (``[optimizer] constrained_solver = "sqp"``, issue 13):
trust-region sequential quadratic programming on the constraint Jacobians (crates/growpath/src/
optimize/sqp.rs). It meets every hard constraint and holds the clearance margin at every instant
(certificate >= c - 0.1 mm, Coal at 2 kHz >= c - 0.1 mm) on the paper's example (all four
combinations) and on examples/panda_table.toml, with J_d within 1 % of the augmented Lagrangian's
and a fraction of its cost evaluations. Gradient rows, the Gauss-Newton matrix and the QP's KKT
conditions are checked in the crate's tests (objective::cost, optimize::sqp)."""

import dataclasses
from pathlib import Path

import pytest

import growpath
from growpath.problem import Constraints, load_problem

from coal_clearance import min_distance

SLACK = 1e-4  # m: the certificate proves c - 0.1 mm
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def with_solver(problem, solver):
    return dataclasses.replace(problem, optimizer=dataclasses.replace(problem.optimizer, constrained_solver=solver))


def evaluations(path):
    return sum(run.evaluations for run in path.runs)


def assert_holds_the_margin(problem, path, c):
    assert path.converged and path.feasible, (path.label, path.message)
    assert all(v <= 0.0 for v in path.constraints["max_violation"].values()), path.constraints
    cert = path.certificate
    assert cert["certified"] and cert["min_clearance"] >= c - SLACK - 1e-12, (path.label, cert)
    distance, t, pair = min_distance(problem, path, rate=2000.0)
    assert distance >= c - SLACK, (path.label, distance, t, pair)
    return distance


def test_paper_example_with_a_centimetre_margin_all_four_combinations():
    problem = dataclasses.replace(growpath.paper_example(), constraints=Constraints(clearance=0.01))
    sqp = growpath.global_search(with_solver(problem, "sqp"), threads=2)
    augmented = growpath.global_search(with_solver(problem, "augmented"), threads=2)
    for ours, theirs in zip(sqp.paths, augmented.paths):
        distance = assert_holds_the_margin(problem, ours, 0.01)
        print(f"{ours.label}: J_d {ours.J_d:.5f} (augmented {theirs.J_d:.5f}), evaluations {evaluations(ours)} "
              f"(augmented {evaluations(theirs)}), certified {1e3 * ours.certified_clearance:.4f} mm, Coal {1e3 * distance:.4f} mm")
        assert ours.J_d <= 1.01 * theirs.J_d, (ours.label, ours.J_d, theirs.J_d)
        assert 3 * evaluations(ours) < evaluations(theirs), (ours.label, evaluations(ours), evaluations(theirs))


def test_panda_table_meets_every_constraint():
    problem = load_problem(EXAMPLES / "panda_table.toml")
    combination = problem.combinations[0]
    ours = growpath.solve_seed(with_solver(problem, "sqp"), combination)
    theirs = growpath.solve_seed(with_solver(problem, "augmented"), combination)
    distance = assert_holds_the_margin(problem, ours, problem.constraints.clearance)
    print(f"panda_table: J_d {ours.J_d:.5f} (augmented {theirs.J_d:.5f}), evaluations {evaluations(ours)} "
          f"(augmented {evaluations(theirs)}), Coal {1e3 * distance:.4f} mm")
    assert ours.J_d <= 1.01 * theirs.J_d
    assert 8 * evaluations(ours) < evaluations(theirs)


def test_the_same_bits_with_one_or_two_threads():
    problem = with_solver(dataclasses.replace(growpath.paper_example(), constraints=Constraints(clearance=0.005)), "sqp")
    one, two = growpath.global_search(problem, threads=1), growpath.global_search(problem, threads=2)
    for a, b in zip(one.paths, two.paths):
        assert a.J_d == b.J_d and (a.free == b.free).all(), a.label
