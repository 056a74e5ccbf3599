"""The automatic global search (growpath::search::automatic): the paper's example without its
seeds, the two-route cells of benchmarks/cells, bad input."""

import copy
import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import growpath
from growpath.problem import ProblemError, load_problem, paper_example, problem_from_dict

ROOT = Path(__file__).resolve().parents[1]
CELLS = ROOT / "benchmarks" / "cells"
#: Table 4 (our converged values of the paper's combinations)
TABLE_4 = (0.21595, 0.26018, 0.30259, 0.49513)


def seedless(data=None) -> dict:
    """The paper's example as a dict with its seeds, combinations and references removed."""
    data = copy.deepcopy(data or paper_example().to_dict())
    for obstacle in data["obstacles"]:
        del obstacle["seeds"]
    del data["search"]
    data.pop("reference", None)
    return data


def cli(*args):
    return subprocess.run([sys.executable, "-m", "growpath.cli", *args], capture_output=True, text=True, cwd=ROOT)


def class_bests(result):
    bests = {}
    for p in result.paths:
        bests[p.path_class] = min(bests.get(p.path_class, math.inf), p.J_d)
    return [bests[c] for c in sorted(bests)]


def test_no_seeds_and_no_combinations_is_the_automatic_search():
    problem = problem_from_dict(seedless())
    assert problem.automatic == growpath.problem.AutomaticSearch()
    assert problem_from_dict(problem.to_dict()) == problem
    assert paper_example().automatic is None


def test_paper_example_without_seeds_finds_the_four_classes_of_table_4():
    result = growpath.global_search(problem_from_dict(seedless()))
    bests = class_bests(result)
    assert all(p.converged for p in result.paths)
    assert result.automatic["stopped_by"] is None
    classes = {0}
    for table in TABLE_4[1:]:  # each matched within 1 % by a listed optimum of its own class
        match = [p for p in result.paths if abs(p.J_d - table) <= 0.01 * table]
        assert match and match[0].path_class not in classes, (table, [(p.path_class, p.J_d) for p in result.paths])
        classes.add(match[0].path_class)
    assert bests[0] <= 0.2140, bests
    assert result.best.path_class == 0 and result.best.J_d == bests[0]
    assert all(p.found_by for p in result.paths)
    # each optimum names the phase whose full solve gave it; the centre's is the single solve
    assert {p.found_in for p in result.paths} <= {"centre solve", "refinement", "warm refinement", "polish restart"}
    assert [p.found_in for p in result.paths if p.found_by == "centre seeds, initial path"] == ["centre solve"]
    assert result.paths[result.best_index].found_in == "polish restart"  # the restarts step down to 0.2134
    assert set(result.automatic["phase_seconds"]) == {"screening", "refinement", "warm refinement", "polish", "classes"}
    assert result.automatic["restarts_screened"] == 0  # no hard constraints: every restart is solved in full
    # the centre-seed single solve (what the seedless file gave before) is local (3)
    centre = growpath.solve_seed(problem_from_dict(seedless()))
    assert result.best.J_d <= centre.J_d


def test_results_json_lists_every_optimum(tmp_path):
    result = growpath.automatic_search(problem_from_dict(seedless()), max_candidates=12)
    assert result.automatic["stopped_by"] == "max_candidates"
    written = growpath.write_results(result, tmp_path)
    data = json.loads(Path(written["json"]).read_text())
    assert [p["class"] for p in data["paths"]] == [p.path_class for p in result.paths]
    assert [p["found_by"] for p in data["paths"]] == [p.found_by for p in result.paths]
    assert data["automatic"]["candidates_screened"] == 12
    again = growpath.results.search_from_dict(data)
    assert again.automatic["stopped_by"] == "max_candidates"
    from growpath.cli import table

    table = table(again)
    assert "automatic search: 12 candidates screened" in table and "stopped by max_candidates" in table


@pytest.mark.parametrize("search, field, fragment", [
    ({"max_candidates": 0}, "search.max_candidates", "integer >= 1"),
    ({"max_candidates": 2.5}, "search.max_candidates", "integer >= 1"),
    ({"max_candidates": True}, "search.max_candidates", "integer >= 1"),
    ({"time_budget": 0}, "search.time_budget", "positive"),
    ({"time_budget": -1.0}, "search.time_budget", "positive"),
    ({"time_budget": float("nan")}, "search.time_budget", "finite"),
    ({"automatic": True, "combinations": [[0, 0]]}, "search.combinations", "contradicts search.automatic"),
    ({"automatic": "yes"}, "search.automatic", "true or false"),
])
def test_bad_budgets_are_one_line_errors(search, field, fragment):
    data = seedless()
    data["search"] = search
    with pytest.raises(ProblemError) as info:
        problem_from_dict(data)
    assert info.value.field == field and fragment in str(info.value) and "\n" not in str(info.value)


def test_budgets_of_a_problem_with_seeds_contradict_it():
    data = paper_example().to_dict()
    data["search"]["max_candidates"] = 10
    with pytest.raises(ProblemError, match="search.max_candidates: is a budget of the automatic search"):
        problem_from_dict(data)
    data = paper_example().to_dict()
    data["search"] = {"automatic": True}
    with pytest.raises(ProblemError, match=r"obstacles\[0\].seeds: contradicts search.automatic"):
        problem_from_dict(data)


def _write_toml(data, path):
    """A minimal TOML writer for the problem dicts of these tests."""
    lines = []

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        return repr(float(v)) if isinstance(v, float) else str(v)

    def table(name, t):
        lines.append(f"[{name}]")
        for k, v in t.items():
            if not isinstance(v, dict) or name == "obstacles":
                lines.append(f"{k} = {value(v)}")
        for k, v in t.items():
            if isinstance(v, dict) and name != "obstacles":
                table(f"{name}.{k}", v)

    for name, t in data.items():
        if name == "obstacles":
            for o in t:
                lines.append("[[obstacles]]")
                lines.extend(f"{k} = {value(v)}" for k, v in o.items())
        elif isinstance(t, dict):
            table(name, t)
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("flag, value", [("--max-candidates", "0"), ("--max-candidates", "2.5"), ("--max-candidates", "x"),
                                          ("--time-budget", "0"), ("--time-budget", "nan"), ("--time-budget", "-3")])
def test_bad_budget_flags(tmp_path, flag, value):
    file = tmp_path / "seedless.toml"
    _write_toml(seedless(), file)
    assert load_problem(file).automatic is not None
    run = cli("solve", str(file), flag, value, "--out", str(tmp_path / "out"))
    assert run.returncode == 2, run.stderr
    assert run.stderr.count("\n") == 1 and flag in run.stderr, run.stderr
    assert not (tmp_path / "out").exists()


def test_budget_flags_on_a_problem_with_seeds_exit_2():
    run = cli("solve", "examples/park1997.toml", "--max-candidates", "10")
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and "runs no automatic search" in run.stderr, run.stderr


def _tip_height_at_the_middle(problem, path):
    """z of the arm's last link origin at the middle sample (forward kinematics of the stored path)."""
    model = growpath.planner.robot_model(problem)
    q = path.trajectory.q[len(path.trajectory.q) // 2]
    frames = growpath._core.forward_kinematics(model, q.tolist())
    return float(np.asarray(frames[-1])[2, 3])


@pytest.mark.slow
def test_two_route_cell_finds_both_routes_and_beats_the_centre_solve():
    """panda_beam: the hand over the beam (top at z = 0.43 m), or low beside its near end."""
    problem = load_problem(CELLS / "panda_beam.toml")
    result = growpath.global_search(problem)
    centre = growpath.solve_seed(problem)
    assert result.best is not None and result.best.J_d <= centre.J_d
    heights = [_tip_height_at_the_middle(problem, p) for p in result.paths if p.converged]
    assert max(heights) > 0.5 and min(heights) < 0.3, heights
    assert len({p.path_class for p in result.paths}) >= 2


@pytest.mark.slow
def test_pillar_cell_keeps_the_screened_low_route():
    """panda_pillar: the hand low between the robot and the pillar, or over its top (z 0.8 m).
    The low route's full solve from its own initial path ends over the top; it is kept by the
    full solve warm from its screened optimum (time budget raised so that no job is skipped)."""
    problem = load_problem(CELLS / "panda_pillar.toml")
    problem = dataclasses.replace(problem, automatic=dataclasses.replace(problem.automatic, time_budget=1200.0))
    result = growpath.global_search(problem)
    assert result.automatic["stopped_by"] is None and not result.automatic["failures"], result.automatic
    # hard constraints by the SQP: every restart is solved in full, none screened
    assert result.automatic["restarts_screened"] == 0
    assert any(p.found_in == "polish restart" for p in result.paths)
    # the centre's full solve converged; it is listed, or merged into an optimum of the same J_d
    centre = result.automatic["centre_J_d"]
    assert centre is not None and result.best.J_d <= centre
    assert any(abs(p.J_d - centre) <= 1e-4 * centre for p in result.paths), (centre, [p.J_d for p in result.paths])
    heights = [_tip_height_at_the_middle(problem, p) for p in result.paths if p.converged]
    assert max(heights) > 0.8 and min(heights) < 0.3, heights
    assert len({p.path_class for p in result.paths}) >= 2


def test_with_the_augmented_lagrangian_the_polish_screens_its_restarts():
    """ur5_wall with ``constrained_solver = "augmented"`` (a full solve costs 10-20 screenings):
    each polish round screens its 8 restarts and solves at most 2 of them in full."""
    problem = load_problem(CELLS / "ur5_wall.toml")
    problem = dataclasses.replace(problem, optimizer=dataclasses.replace(problem.optimizer, constrained_solver="augmented"))
    result = growpath.global_search(problem)
    screened = result.automatic["restarts_screened"]
    assert screened % 8 == 0 and screened >= 8, result.automatic
    assert sum(p.found_in == "polish restart" for p in result.paths) <= screened // 4
    assert result.best is not None and result.best.certified_clearance >= problem.constraints.clearance - 1e-4


@pytest.mark.parametrize("cell", ["panda_wall", "ur5_wall"])
def test_a_cells_search_gives_the_same_bits_on_one_or_two_threads(cell):
    """The automatic search with hard constraints (SQP screenings, refinements and polish run
    in parallel jobs; the optima certified side by side on 2 threads, in turn on 1): the same
    optima, bit for bit, the same classes, labels and certificates on 1 and 2 threads."""
    problem = load_problem(CELLS / f"{cell}.toml")
    one, two = growpath.global_search(problem, threads=1), growpath.global_search(problem, threads=2)
    assert len(one.paths) == len(two.paths) >= 2
    for a, b in zip(one.paths, two.paths):
        assert a.J_d == b.J_d and (a.free == b.free).all() and a.path_class == b.path_class and a.found_by == b.found_by
        assert a.label == b.label and a.certificate == b.certificate and a.message == b.message
    assert one.best_index == two.best_index and one.best.certified_clearance >= problem.constraints.clearance - 1e-4
