"""Hard constraints (augmented Lagrangian), self-collision with SRDFs, and the certified
continuous clearance (issue 5, items 3-5): problem keys and their errors, limits met to 1e-6 at
every sample, the certificate is a lower bound of the true distance (Coal) on a dense
resampling, an obstacle passed between samples is found and removed by refined sampling."""

import dataclasses
import pathlib

import coal
import numpy as np
import pytest

import growpath
from growpath.export import resample
from growpath.planner import build_planner, global_search, solve_seed
from growpath.problem import Constraints, ProblemError, problem_from_dict
from growpath.urdf import UrdfError, read_srdf_disabled

REPO = pathlib.Path(__file__).resolve().parent.parent


def paper(**changes):
    return dataclasses.replace(growpath.paper_example(), **changes)


def base_dict():
    return growpath.paper_example().to_dict()


# ---- problem files ---------------------------------------------------------------------------


def test_constraints_section_defaults_and_round_trip():
    d = base_dict()
    d["constraints"] = {"clearance": 0.02}
    p = problem_from_dict(d)
    assert p.constraints == Constraints(clearance=0.02)
    assert problem_from_dict(p.to_dict()) == p
    assert growpath.paper_example().constraints is None and not growpath.paper_example().self_collision


@pytest.mark.parametrize("key, value, fragment", [
    ("joint_limits", 1, "must be a boolean"),
    ("velocity_limits", "yes", "must be a boolean"),
    ("clearance", -0.01, "must be a non-negative number"),
    ("clearance", float("nan"), "finite"),
    ("tolerance", 0.0, "must be a positive number"),
    ("refine_samples", -1, "integer >= 0"),
    ("margin", 0.1, "unknown key 'margin' in [constraints]"),
])
def test_constraints_errors(key, value, fragment):
    d = base_dict()
    d["constraints"] = {key: value}
    with pytest.raises(ProblemError) as info:
        problem_from_dict(d)
    assert info.value.field == f"constraints.{key}" and fragment in str(info.value), str(info.value)


def test_self_collision_key():
    d = base_dict()
    d["robot"]["self_collision"] = True
    p = problem_from_dict(d)
    assert p.self_collision and p.self_collision_pairs() == [(0, 2)]
    d["robot"]["self_collision"] = "true"
    with pytest.raises(ProblemError, match="robot.self_collision: must be a boolean"):
        problem_from_dict(d)


def test_srdf_is_parsed_safely(tmp_path):
    good = tmp_path / "a.srdf"
    good.write_text('<robot name="a"><disable_collisions link1="x" link2="y" reason="Never"/></robot>')
    assert read_srdf_disabled(good) == {frozenset(("x", "y"))}
    evil = tmp_path / "b.srdf"
    evil.write_text('<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY e "x">]><robot name="a">'
                    '<disable_collisions link1="&e;" link2="y"/></robot>')
    with pytest.raises(UrdfError, match="refused"):
        read_srdf_disabled(evil)
    with pytest.raises(UrdfError, match="not found"):
        read_srdf_disabled(tmp_path / "missing.srdf")
    bad = tmp_path / "c.srdf"
    bad.write_text('<robot name="a"><disable_collisions link1="x"/></robot>')
    with pytest.raises(UrdfError, match="link1 and link2"):
        read_srdf_disabled(bad)


def test_ur5_srdf_pairs_map_folded_links_to_their_group():
    p = growpath.load_problem(REPO / "examples" / "ur5_cell.toml")
    arm = p.urdf.load()
    disabled = read_srdf_disabled(p.urdf.srdf)
    pairs = p.self_collision_pairs()
    # shoulder (0) / forearm (2) is not disabled by the SRDF: checked.
    assert (0, 2) in pairs
    # A pair whose links are all disabled is dropped: forearm (2) / wrist_2 (4).
    assert frozenset(("forearm_link", "wrist_2_link")) in disabled and (2, 4) not in pairs
    # Folded links (ee_link into wrist_3's group) are checked body by body, by their own URDF
    # link: wrist_2 / wrist_3 is disabled, wrist_2 / ee_link is not (MoveIt checks it).
    assert "ee_link" in arm.group_links[5]
    names = [[b.link for b in g] for g in arm.link_bodies_info]
    checked = {(names[a][i], names[b][j]) for (a, i), (b, j) in p.native_pairs().self_body_pairs if (a, b) == (4, 5)}
    assert checked == {("wrist_2_link", "ee_link")}


# ---- hard constraints ------------------------------------------------------------------------


def park3r_fk(q):
    """World poses of the three park3r links (PAPER.md section 5) and their boxes (size, centre)."""
    def rz(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def ry(a):  # rotation about -Y by a
        c, s = np.cos(-a), np.sin(-a)
        return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])

    def tr(x, y, z):
        t = np.eye(4)
        t[:3, 3] = (x, y, z)
        return t

    t1 = rz(q[0])
    t2 = t1 @ tr(0, 0, 0.5) @ ry(q[1])
    t3 = t2 @ tr(0.5, 0, 0) @ ry(q[2])
    return [(t1, (0.1, 0.1, 0.5), (0, 0, 0.25)), (t2, (0.5, 0.1, 0.1), (0.25, 0, 0)), (t3, (0.5, 0.1, 0.1), (0.25, 0, 0))]


def coal_tf(pose):
    return coal.Transform3s(pose[:3, :3].copy(), pose[:3, 3].copy())


def true_min_distance(problem, path, rate=2000.0):
    """Smallest Coal distance between each park3r link box and each obstacle, and between links
    1 and 3, over a dense exact resampling of the path."""
    sampled = resample(np.asarray(path.coefficients), problem.time, rate)
    best = np.inf
    for q in sampled["q"]:
        links = [(coal.Box(np.array(size)), coal_tf(pose @ np.block([[np.eye(3), np.array(c)[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]])))
                 for pose, size, c in park3r_fk(q)]
        others = [(coal.Box(np.asarray(o.size)), coal_tf(np.asarray(o.pose))) for o in problem.obstacles]
        pairs = [(l, o) for l in links for o in others]
        if problem.self_collision:
            pairs.append((links[0], links[2]))
        for (g1, t1), (g2, t2) in pairs:
            res = coal.DistanceResult()
            coal.distance(g1, t1, g2, t2, coal.DistanceRequest(), res)
            best = min(best, res.min_distance)
    return best


@pytest.fixture(scope="module")
def constrained_global():
    """The paper's global combination with hard limits (a torque limit that binds), a 1 cm
    clearance margin and self-collision."""
    base = growpath.paper_example()
    limits = dataclasses.replace(base.limits, torque=np.array([1000.0, 180.0, 200.0]), velocity=np.array([5.0, 12.0, 12.0]))
    problem = dataclasses.replace(base, limits=limits, constraints=Constraints(clearance=0.01), self_collision=True)
    return problem, solve_seed(problem, (0, 0))


def test_hard_limits_are_met_at_every_sample(constrained_global):
    problem, path = constrained_global
    assert path.converged and path.feasible, path.message
    c = path.constraints
    assert all(v <= 1e-6 for v in c["max_violation"].values()), c
    t = path.trajectory
    rel = lambda x, lim: np.max(np.abs(x) / lim - 1.0)  # noqa: E731
    assert rel(t.tau, problem.limits.torque) <= 1e-6
    assert rel(t.qd, problem.limits.velocity) <= 1e-6
    # The velocity limit of joint 1 binds (the unconstrained optimum needs 5.9 rad/s).
    assert np.max(np.abs(t.qd[:, 0])) > 5.0 * (1 - 1e-3)
    assert c["min_clearance"] >= 0.01 - 1e-6 * 2
    assert path.J_o == 0.0


def test_penalty_mode_needs_more_torque_than_the_limit():
    # Without [constraints] the limits only normalise the cost: the optimum exceeds 180 N m.
    base = growpath.paper_example()
    path = solve_seed(base, (0, 0))
    assert path.constraints is None and np.max(np.abs(path.trajectory.tau[:, 1])) > 180.0


def test_certified_clearance_is_a_lower_bound_of_the_true_distance(constrained_global):
    problem, path = constrained_global
    cert = path.certificate
    assert cert["certified"], cert
    assert cert["min_clearance"] > 0.0
    true = true_min_distance(problem, path)
    print(f"certified {cert['min_clearance']:.3e} m <= true minimum {true:.3e} m (dense 2 kHz, Coal)")
    assert cert["min_clearance"] <= true
    # GJK's lower bound at the instants keeps the certificate close (the in-radius bound of the
    # growth function alone gave 5e-4 m here, an eighth of the true minimum).
    assert cert["min_clearance"] >= 0.3 * true


def test_overlap_between_samples_is_found_and_refined_away():
    # Four sampling intervals: the straight-line path is clear at the samples but sweeps through
    # a thin plate between them; the certificate finds it, and the planner adds constraint
    # instants there (issue 13) or doubles l, and re-solves.
    d = base_dict()
    d["path"] = {"knot_intervals": 6, "samples": 3}
    d["motion"]["start"]["position"] = [-1.2, 0.3, 0.2]
    d["motion"]["goal"]["position"] = [1.2, 0.3, 0.2]
    d["obstacles"] = [{"name": "plate", "box": {"centre": [0.7, 0.0, 0.6], "size": [0.2, 0.004, 0.8]}, "seeds": [[0.0, 0.0, 0.0]]}]
    d["search"] = {"combinations": [[0]], "labels": ["only"]}
    d.pop("reference", None)
    d["constraints"] = {"clearance": 0.0, "refine_samples": 0}
    problem = problem_from_dict(d)
    planner = build_planner(problem)
    guess = planner.initial_guess()
    assert planner.evaluate(guess, 1.0)["J_o"] == 0.0
    cert = planner.certify(guess)
    assert not cert["certified"] and cert["penetration"] is not None and "plate" in cert["penetration"][1]
    d["constraints"] = {"clearance": 0.005, "refine_samples": 4}
    refined = solve_seed(problem_from_dict(d))
    assert (refined.samples > 3 or refined.constraints["instants"] > 0) and refined.certificate["certified"], (refined.samples, refined.certificate)
