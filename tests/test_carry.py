"""examples/panda_carry.toml (issue 23): the Panda carrying a 2.5 kg box out of a shelf
compartment. The optimum found with the box, scored with the box, costs less than the empty
hand's optimum scored with the box (growpath.score); the carrying optimum holds the margin and
the limits by the independent check (Pinocchio and Coal on the URDF's meshes, the box added
there from the problem file, its payload in Pinocchio's torques). Two automatic searches on a
Panda: about a minute each, marked slow."""

import os
import pathlib
import sys

import pytest

import growpath
from growpath.problem import load_problem

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
import independent_check as check  # noqa: E402

EXAMPLE = pathlib.Path(__file__).resolve().parent.parent / "examples" / "panda_carry.toml"


@pytest.mark.slow
def test_the_carrying_optimum_beats_the_empty_hands_optimum_scored_with_the_box():
    carry = load_problem(EXAMPLE)
    empty = carry.with_attached()
    with_box, without = growpath.global_search(carry).best, growpath.global_search(empty).best
    assert with_box is not None and with_box.certificate["certified"], "no certified path with the box"
    assert without is not None and without.certificate["certified"], "no certified path for the empty hand"
    scored = growpath.score(carry, without)
    print(f"J_d with the box: its optimum {with_box.J_d:.4f}, the empty hand's optimum {scored.J_d:.4f} "
          f"(that path, empty hand: {without.J_d:.4f}); torque peak ratio {growpath.score(carry, with_box).torque_ratio:.3f}")
    assert with_box.J_d < scored.J_d
    assert growpath.score(carry, with_box).J_d == pytest.approx(with_box.J_d, rel=1e-12)
    table = check.load_problem_table(str(EXAMPLE))
    robot = check.robot_of_problem(table, str(EXAMPLE.parent))
    found = check.check_path(robot, check.obstacles_of(table["obstacles"]), with_box.coefficients, carry.time,
                             carry.start.position, carry.goal.position, check.certified_margin(table, {"certificate": with_box.certificate}))
    assert found.holds, found.failures
