"""Attached objects in the collision checks: each shape a body of the link that holds it, checked
against every obstacle and every other link but the touch links; the independent check
(benchmarks/independent_check.py: Pinocchio and Coal on the URDF's own meshes, the object added
there from the problem file) at 2 kHz on the solved path; the empty hand's optimum, which passes
the object through a bar under the hand, avoided once the hand holds it."""

import os
import sys
import tomllib

import numpy as np
import pytest

from growpath.planner import build_planner, robot_model, score, solve_seed
from growpath.problem import problem_from_dict
from growpath.violations import collision_violations

from panda_problem import panda_problem
import coal_clearance

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
import independent_check as check  # noqa: E402

MARGIN = 0.01

#: The Panda's SRDF, the fingers open; hard limits and a 1 cm margin.
ROBOT = ('srdf = "robots/panda_description/srdf/panda.srdf"\n'
         'locked_joints = { panda_finger_joint1 = 0.04 }')
CONSTRAINTS = f"""
[constraints]
joint_limits = true
velocity_limits = true
torque_limits = true
clearance = {MARGIN}
[optimizer]
method = "fast"
"""
#: A 12 cm tall box hanging 10 cm below the fingertips.
PART = """
[[robot.attached]]
name = "part"
frame = "panda_hand"
box = { centre = [0.0, 0.0, 0.16], size = [0.05, 0.05, 0.12] }
mass = 1.0
touch_links = ["panda_leftfinger", "panda_rightfinger"]
"""
#: A thin bar across the hand's way, 4.7 cm below the empty hand's lowest point there and 6 cm
#: above the carried box's.
BAR = """
[[obstacles]]
name = "bar"
box = { centre = [0.475, 0.0, 0.07], size = [0.35, 0.02, 0.02] }
seeds = [[0.0, 0.0, -0.009]]
"""


def problem(*parts):
    return problem_from_dict(tomllib.loads(panda_problem(ROBOT) + "".join(parts) + CONSTRAINTS), source="carry.toml")


def independent(problem_text_parts):
    """The independent checker's robot and obstacles of the same problem text."""
    table = tomllib.loads(panda_problem(ROBOT) + "".join(problem_text_parts) + CONSTRAINTS)
    return check.robot_of_problem(table, os.getcwd()), check.obstacles_of(table.get("obstacles", []))


def test_each_attached_shape_is_checked_against_every_obstacle_and_every_link_but_its_touch_links():
    carry = problem(PART, BAR)
    arm = carry.arm()
    info = arm.link_bodies_info
    (hand, k), = [(g, i) for g, bodies in enumerate(info) for i, b in enumerate(bodies) if b.link == "part"]
    assert hand == 6 and "attached to 'panda_hand'" in info[hand][k].element
    pairs = carry.native_pairs()
    with_part = {tuple(sorted((a, b))) for a, b in pairs.self_body_pairs if (hand, k) in (a, b)}
    expected = {tuple(sorted(((hand, k), (g, i)))) for g, bodies in enumerate(info) if g != hand
                for i, b in enumerate(bodies) if b.link not in ("panda_leftfinger", "panda_rightfinger")}
    assert with_part == expected and len(expected) == 6  # links 1-6, one hull each
    assert not any(body == (hand, k) for body, _ in pairs.allowed)  # the bar and the base: checked
    # The empty hand has the same pairs less the object's.
    empty = carry.with_attached()
    assert len(empty.native_pairs().self_body_pairs) == len(pairs.self_body_pairs) - 6
    # [allowed_collisions] names the object like a link: with a link, and with an obstacle.
    allowing = problem(PART, BAR, '\n[allowed_collisions]\npairs = [["part", "panda_link6"], ["part", "bar"]]\n')
    allowed = allowing.native_pairs()
    assert len(allowed.self_body_pairs) == len(pairs.self_body_pairs) - 1
    assert ((hand, k), 0) in allowed.allowed and ((hand, k), 0) not in pairs.allowed


@pytest.fixture(scope="module")
def solved():
    carry, empty = problem(PART, BAR), problem(BAR)
    return carry, empty, solve_seed(carry), solve_seed(empty)


def test_the_empty_hands_optimum_sweeps_the_object_through_the_bar(solved):
    carry, empty, _, without = solved
    assert without.converged and without.certificate["certified"]
    # Independent: the object on Pinocchio's hand frame, Coal's distance to the bar at 2 kHz.
    robot, obstacles = independent([PART, BAR])
    found = check.check_path(robot, obstacles, without.coefficients, empty.time, empty.start.position,
                             empty.goal.position, MARGIN)
    assert found.obstacle.value < -0.02 and found.obstacle.what == "part/bar", found.obstacle
    # growpath's certificate of that path under the carrying problem names the object.
    planner = build_planner(carry)
    certificate = dict(planner.certify(np.asarray(without.free)))
    assert not certificate["certified"]
    names = {(v["link"], v["other"]) for v in collision_violations(carry, robot_model(carry), planner, without.free, certificate)}
    assert ("part", "bar") in names, names


def test_the_carrying_optimum_keeps_the_margin_for_the_object_at_2_khz(solved):
    carry, _, with_part, without = solved
    assert with_part.converged and with_part.certificate["certified"], with_part.message
    assert with_part.certified_clearance >= MARGIN - 1e-4
    robot, obstacles = independent([PART, BAR])
    found = check.check_path(robot, obstacles, with_part.coefficients, carry.time, carry.start.position,
                             carry.goal.position, with_part.certified_clearance)
    assert found.holds, found.failures
    print(f"independent check: obstacle {found.obstacle}, self {found.self_pairs}, torque {found.torque:.3f}")
    # Coal on growpath's own bodies (the attached box among them) agrees.
    distance, _, _ = coal_clearance.min_distance(carry, with_part, part="obstacles")
    assert distance >= MARGIN - 1e-4
    self_distance, _, _ = coal_clearance.min_distance(carry, with_part, part="self")
    assert self_distance > 0.0
    # Carrying costs: the empty hand's path was cheaper (for the empty hand) but passes through.
    assert with_part.J_d > without.J_d


def test_score_gives_a_paths_cost_under_another_problem(solved):
    carry, empty, with_part, without = solved
    assert score(empty, without).J_d == pytest.approx(without.J_d, rel=1e-12)
    assert score(carry, with_part).J_d == pytest.approx(with_part.J_d, rel=1e-12)
    heavier = score(carry, without)  # the empty hand's path, the payload's weight on it
    assert heavier.J_d > without.J_d and heavier.J_o > 0.0  # and the box in the bar
    assert (heavier.torque_peak >= score(empty, without).torque_peak - 1e-12).sum() >= 5
    other = problem_from_dict(tomllib.loads(panda_problem(ROBOT, goal="position = [1.0, 0.3, 0.0, -1.9, 0.0, 2.2, 0.785]")
                                            + PART + CONSTRAINTS))
    with pytest.raises(ValueError, match="boundary states"):
        score(other, without)


def test_the_report_and_the_viewer_show_the_carried_object(solved):
    """results.json keeps the object (the problem reads back with it); the viewer draws its box
    among the hand's bodies, named after it; the report prints the torque peaks with and without
    the payload (the same path scored with the empty hand)."""
    import json
    import re

    from growpath.planner import SearchResult
    from growpath.report import report_html
    from growpath.results import search_from_dict, search_to_dict
    from growpath.viewer import viewer_html

    carry, empty, with_part, _ = solved
    data = json.loads(json.dumps(search_to_dict(SearchResult(carry, "fast", (with_part,), 0, 0.0))))
    assert search_from_dict(data).problem.attached == carry.attached
    page = viewer_html(data)
    shown = json.loads(re.search(r'<script type="application/json" id="growpath-data">(.*?)</script>', page, re.S).group(1))
    (box,) = [b for b in shown["bodies"] if b["name"] == "part"]
    assert box["link"] == 6 and len(box["vertices"]) == 8
    report = re.sub(r"<[^>]+>", " ", report_html(data, viewer=None))
    assert "Carried objects" in report and "panda_hand" in report
    with_peak, without_peak = score(carry, with_part).torque_peak, score(empty, with_part).torque_peak
    row = re.search(r"joint 2\s+([\d.]+)\s+([\d.]+)\s+\+([\d.]+)", report)
    assert row is not None, report[-2000:]
    assert float(row.group(1)) == pytest.approx(with_peak[1], abs=1e-3)
    assert float(row.group(2)) == pytest.approx(without_peak[1], abs=1e-3) and with_peak[1] > without_peak[1] + 1.0


def test_the_cost_gradient_with_the_object_in_the_bar_matches_finite_differences(solved):
    """The empty hand's optimum passes the box through the bar: J_o's growth distances of the
    attached body enter the exact gradient, checked against the paper's central differences."""
    carry, empty, _, without = solved
    x = np.asarray(without.free)
    planner = build_planner(carry)
    cost, exact = planner.gradient(x, 10.0)
    assert cost["J_o"] > 0.0 and build_planner(empty).evaluate(x, 10.0)["J_o"] == 0.0
    _, fd = planner.gradient(x, 10.0, finite_difference_step=1e-7)
    np.testing.assert_allclose(exact, fd, rtol=1e-5, atol=1e-6 * np.abs(exact).max())
