"""The clearance margin at every instant (issue 13, item 2): with ``[constraints] clearance = c`` the
certificate proves a Euclidean distance >= c - 0.1 mm (and > 0) for every checked pair over all
of [0, T], the native solve adding constraint instants where the path comes closer between the
samples; Coal's distances on a 2 kHz resampling of the final path agree (tests/coal_clearance.py).
The examples' solves are checked the same way in tests/test_examples.py."""

import dataclasses

import numpy as np
import pytest

import growpath
from growpath.planner import build_planner
from growpath.problem import Constraints

from coal_clearance import min_distance

SLACK = 1e-4  # m: the certificate proves c - 0.1 mm


@pytest.fixture(scope="module", params=[0.0, 0.001, 0.005, 0.01], ids=lambda c: f"c={c}")
def margin_search(request):
    c = request.param
    problem = dataclasses.replace(growpath.paper_example(), constraints=Constraints(clearance=c))
    return c, problem, growpath.global_search(problem)


def test_the_paper_example_converges_and_certifies_the_margin_for_all_four_combinations(margin_search):
    c, problem, result = margin_search
    for path in result.paths:
        cert = path.certificate
        assert path.converged and path.feasible, (path.label, path.message)
        assert cert["certified"], (path.label, cert)
        assert cert["min_clearance"] > 0.0 and cert["min_clearance"] >= c - SLACK - 1e-12, (path.label, cert)
        assert cert["required"] == pytest.approx(max(c - SLACK, 0.5 * max(c, SLACK)))


def test_coal_distances_at_2_khz_hold_the_margin(margin_search):
    c, problem, result = margin_search
    for path in result.paths:
        distance, t, pair = min_distance(problem, path, rate=2000.0)
        print(f"c = {c}: {path.label}: Coal minimum {1e3 * distance:.4f} mm at t = {t} ({pair}); "
              f"certified {1e3 * path.certificate['min_clearance']:.4f} mm")
        assert distance > 0.0 and distance >= c - SLACK, (path.label, distance, t, pair)
        # The certificate is a lower bound of the true distance.
        assert path.certificate["min_clearance"] <= distance + 1e-9


def test_constraint_instants_are_where_the_sampled_path_cut_in():
    # Without instants (the first solve), the global path of c = 5 mm comes within 0.4 mm between
    # the samples (issue 13); the native solve added instants and the certificate holds 4.9 mm.
    problem = dataclasses.replace(growpath.paper_example(), constraints=Constraints(clearance=0.005))
    path = growpath.solve_seed(problem, (0, 0))
    assert path.constraints["instants"] >= 1
    planner = build_planner(problem, (0, 0))
    strict = planner.certify(np.asarray(path.free), required=0.005 - SLACK)
    assert strict["certified"] and strict["violations"] == 0
