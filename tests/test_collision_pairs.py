"""The certificate is true of the robot as its SRDF describes it (issue 21, item 1): every pair of
URDF links with collision geometry, the base link included, less the pairs the SRDF disables and
the pairs on one rigid body; the base against the obstacles unless the problem allows the pair;
the self pairs with a margin of their own. Checked against Pinocchio's collision model built
from the URDF and SRDF themselves (``addAllCollisionPairs`` less ``removeCollisionPairs``), with
Coal distances on the URDF's own meshes: nothing of growpath's pair list or bodies."""

import dataclasses
import os

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

import growpath  # noqa: E402
from growpath.export import resample  # noqa: E402
from growpath import _core  # noqa: E402
from growpath.planner import InadmissibleProblem, automatic_search, build_planner, check_problem, robot_model, solve_seed  # noqa: E402
from growpath.problem import ProblemError, load_problem  # noqa: E402
from growpath.results import table_data  # noqa: E402
from growpath.urdf import read_srdf_disabled  # noqa: E402

from panda_problem import panda_problem  # noqa: E402

#: Clear postures whose straight joint-space line (and the paper's quintic initial path, whose
#: midpoint it shares) puts panda_hand into panda_link0 half way.
THROUGH_BASE = ([0.719, -1.546, 2.337, -2.587, 0.508, 1.866, 2.518], [0.885, -0.854, 2.727, -2.323, -0.065, 1.899, 2.48])
#: A posture where panda_link5 overlaps panda_link7 (a pair the SRDF disables, "Default") and no
#: pair the SRDF leaves collides.
LINK5_ON_LINK7 = [-2.635, -1.591, 2.893, -1.113, -1.538, 1.622, 2.748]


class SrdfCollisions:
    """Pinocchio's collision model of the Panda from the URDF, its pairs less the SRDF's."""

    def __init__(self, problem, with_srdf=True):
        urdf = problem.urdf
        # package://example-robot-data/... resolves against the folder that holds the package.
        dirs = list(urdf.package_dirs) + [os.path.dirname(d) for d in urdf.package_dirs]
        self.model, self.geometry = pin.buildModelsFromUrdf(urdf.file, dirs, geometry_types=pin.GeometryType.COLLISION)
        self.geometry.addAllCollisionPairs()
        if with_srdf:
            pin.removeCollisionPairs(self.model, self.geometry, urdf.srdf)
        self.data, self.geometry_data = self.model.createData(), pin.GeometryData(self.geometry)
        self.names = [problem.urdf.load().joint_names[i] for i in range(problem.dof)]

    def configuration(self, q):
        """The full Pinocchio configuration: the chain's joints, the fingers closed (0, growpath's
        default for joints off the chain)."""
        full = pin.neutral(self.model)
        for name, value in zip(self.names, q):
            joint = self.model.getJointId(name)
            full[self.model.joints[joint].idx_q] = value
        return full

    def colliding(self, q):
        """The URDF link pairs in collision at ``q``."""
        pin.computeCollisions(self.model, self.data, self.geometry, self.geometry_data, self.configuration(q), False)
        links = []
        for k, pair in enumerate(self.geometry.collisionPairs):
            if self.geometry_data.collisionResults[k].isCollision():
                a, b = (self.geometry.geometryObjects[i] for i in (pair.first, pair.second))
                links.append(tuple(sorted(self.model.frames[g.parentFrame].name for g in (a, b))))
        return links

    def pairs(self):
        """Every checked pair as URDF link names."""
        return {tuple(sorted(self.model.frames[self.geometry.geometryObjects[i].parentFrame].name for i in (p.first, p.second)))
                for p in self.geometry.collisionPairs}


def panda(tmp_path, start, goal, extra=""):
    text = panda_problem(robot_extra='srdf = "robots/panda_description/srdf/panda.srdf"',
                         goal=f"position = {list(goal)}").replace(
        "[-1.1, 0.3, 0.0, -1.9, 0.0, 2.2, 0.785]", str(list(start)), 1)
    path = tmp_path / "p.toml"
    path.write_text(text + extra)
    return load_problem(path)


def test_a_path_through_the_base_is_caught_by_the_certificate(tmp_path):
    problem = panda(tmp_path, *THROUGH_BASE)
    reference = SrdfCollisions(problem)
    assert reference.colliding(THROUGH_BASE[0]) == [] and reference.colliding(THROUGH_BASE[1]) == []
    middle = np.add(*THROUGH_BASE) / 2
    assert ("panda_hand", "panda_link0") in reference.colliding(middle)
    check_problem(problem)
    planner = build_planner(problem)
    certificate = dict(planner.certify(planner.initial_guess()))
    assert not certificate["certified"] and certificate["penetration"] is not None
    from growpath.violations import clearance_parts

    assert "panda_link0" in certificate["penetration"][1]
    parts = {p["part"]: p for p in clearance_parts(problem, robot_model(problem), planner, certificate)}
    assert not parts["self pairs"]["held"] and "panda_link0" in parts["self pairs"]["where"]


def test_the_solved_path_keeps_every_srdf_pair_apart_the_base_included(tmp_path):
    problem = panda(tmp_path, *THROUGH_BASE, extra="[constraints]\nclearance = 0.01\n")
    path = solve_seed(problem)
    assert path.converged, path.message
    parts = {p["part"]: p for p in path.certificate["parts"]}
    assert parts["self pairs"]["held"] and parts["self pairs"]["worst"] > 0
    reference = SrdfCollisions(problem)
    sampled = resample(np.asarray(path.coefficients), problem.time, 2000.0)
    hits = [(t, reference.colliding(q)) for t, q in zip(sampled["t"], sampled["q"])]
    assert not any(pairs for _, pairs in hits), [h for h in hits if h[1]][:3]


def test_growpath_checks_exactly_the_pairs_the_srdf_leaves(tmp_path):
    problem = panda(tmp_path, *THROUGH_BASE)
    reference = SrdfCollisions(problem).pairs()
    arm = problem.urdf.load()
    names = [[b.link for b in g] for g in arm.link_bodies_info]
    pairs = problem.native_pairs()
    ours = {tuple(sorted((names[a][i], names[b][j]))) for (a, i), (b, j) in pairs.self_body_pairs}
    base = arm.base_bodies_info
    allowed = {(body, j - len(problem.obstacles)) for body, j in pairs.allowed if j >= len(problem.obstacles)}
    ours |= {tuple(sorted((names[g][i], base[k].link))) for g in range(len(names)) for i in range(len(names[g]))
             for k in range(len(base)) if ((g, i), k) not in allowed}
    # Pinocchio's pairs between links growpath folds into one rigid body (link7, hand and the
    # closed fingers: fixed joints here) are not pairs of two bodies that can move apart.
    rigid = {frozenset(p) for p in reference if all(x in arm.group_links[-1] for x in p)}
    assert ours == {p for p in reference if frozenset(p) not in rigid}


def test_a_pair_the_srdf_disables_is_not_checked(tmp_path):
    problem = panda(tmp_path, LINK5_ON_LINK7, LINK5_ON_LINK7)
    disabled = read_srdf_disabled(problem.urdf.srdf)
    assert frozenset(("panda_link5", "panda_link7")) in disabled
    # growpath's hulls of link5 and link7 overlap there (the pair checked alone refuses it) ...
    native = problem.native_pairs()
    planner = _core.Planner(robot_model(problem), [], *[(LINK5_ON_LINK7, [0.0] * 7, [0.0] * 7)] * 2,
                            *(x.tolist() for x in (problem.limits.torque, problem.limits.velocity, problem.limits.jerk)),
                            problem.time, problem.knot_intervals, problem.samples, self_body_pairs=[((4, 0), (6, 0))])
    fault = planner.check_boundary_postures()
    assert fault["self_pair"] and "link5" in fault["message"] and "link7" in fault["message"]
    assert ((4, 0), (6, 0)) not in native.self_body_pairs
    # ... and no pair the SRDF leaves collides (Pinocchio on the meshes): MoveIt accepts it.
    assert SrdfCollisions(problem).colliding(LINK5_ON_LINK7) == []
    check_problem(problem)  # refused as "in collision" before


def test_the_self_margin_is_its_own(tmp_path):
    close = [-1.1, 0.3, 0.0, -1.9, 0.0, 2.2, 0.785]
    problem = panda(tmp_path, close, close, extra="[constraints]\nclearance = 0.01\nself_clearance = 0.3\n")
    assert problem.constraints.self_clearance == 0.3 and problem.constraints.clearance == 0.01
    with pytest.raises(InadmissibleProblem, match=r"closer than the self margin of 300.00 mm: .* lower \[constraints\] self_clearance"):
        check_problem(problem)
    relaxed = dataclasses.replace(problem, constraints=dataclasses.replace(problem.constraints, self_clearance=0.0))
    check_problem(relaxed)
    with pytest.raises(ProblemError, match="constraints.self_clearance"):
        panda(tmp_path, close, close, extra="[constraints]\nself_clearance = -1.0\n")


def test_the_report_names_both_margins_and_every_part(tmp_path):
    problem = load_problem(os.path.join(os.path.dirname(__file__), "..", "benchmarks", "cells", "ur5_wall.toml"))
    result = automatic_search(problem, max_candidates=4)
    notes = "\n".join(table_data(result)["notes"])
    assert "obstacle pairs over [0, T]: held" in notes and "(margin 9.90 mm)" in notes, notes
    assert "self pairs over [0, T]: held" in notes and "(margin 0.05 mm)" in notes, notes
    parts = {p["part"]: p for p in result.best.certificate["parts"]}
    assert parts["self pairs"]["where"].count("/") == 1 and parts["obstacle pairs"]["instant"] is not None


def test_a_base_on_its_table_needs_the_pair_allowed(tmp_path):
    cell = os.path.join(os.path.dirname(__file__), "..", "benchmarks", "cells", "panda_wall.toml")
    text = open(cell).read()
    assert "[allowed_collisions]" in text
    without = tmp_path / "without.toml"
    without.write_text(text.split("# The base stands on the table")[0])
    with pytest.raises(ProblemError, match=r'allowed_collisions\] pairs = \[\["panda_link0", "table"\]\]') as info:
        load_problem(without)
    assert info.value.field == "obstacles[0]"
    wrong = tmp_path / "wrong.toml"
    wrong.write_text(text.replace('pairs = [["panda_link0", "table"]]', 'pairs = [["panda_link0", "tabel"]]'))
    with pytest.raises(ProblemError) as info:
        load_problem(wrong)
    assert info.value.field == "allowed_collisions.pairs[0][1]" and "tabel" in str(info.value)
    problem = load_problem(cell)
    base_table = [(body, j) for body, j in problem.native_pairs().allowed if j < len(problem.obstacles)]
    assert base_table == [] and problem.allowed_collisions == (("panda_link0", "table"),)


def test_a_moveit_scenes_allowed_collision_matrix_allows_its_pairs(tmp_path):
    example = os.path.join(os.path.dirname(__file__), "..", "examples")
    problem = load_problem(os.path.join(example, "moveit_bookshelf.toml"))
    assert problem.allowed_collisions == (("panda_link0", "table"),)
    scene = open(os.path.join(example, "moveit_bookshelf.scene.yaml")).read()
    (tmp_path / "moveit_bookshelf.toml").write_text(open(os.path.join(example, "moveit_bookshelf.toml")).read())
    (tmp_path / "moveit_bookshelf.scene.yaml").write_text(scene.split("allowed_collision_matrix:")[0])
    with pytest.raises(ProblemError, match="panda_link0"):
        load_problem(tmp_path / "moveit_bookshelf.toml")
    (tmp_path / "moveit_bookshelf.scene.yaml").write_text(scene.replace("- enabled: [false, true]", "- enabled: [false]"))
    with pytest.raises(ProblemError, match=r"entry_values\[0\]\.enabled: must be 2 booleans"):
        load_problem(tmp_path / "moveit_bookshelf.toml")
