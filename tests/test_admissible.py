"""Problems refused before any solve (issue 13, items 3 and 4): a start or goal posture in which a
checked body pair overlaps an obstacle or itself, or lies closer than the clearance margin, and
sizes whose buffers would exceed the machine's memory. The API raises InadmissibleProblem (a
ProblemError), the CLI prints one line and exits with status 2 without writing anything."""

import dataclasses

import numpy as np
import pytest

import growpath
from growpath import _core
from growpath.cli import main
from growpath.planner import InadmissibleProblem, check_problem, global_search, solve_seed
from growpath.problem import Constraints, ProblemError, problem_from_dict


def paper_dict():
    return growpath.paper_example().to_dict()


def link_centre(q, link=2):
    """World centre of a park3r link box (PAPER.md section 5: each box centred half way along its link)."""
    frames = _core.forward_kinematics(_core.Robot.park3r(), list(q))
    local = [0.0, 0.0, 0.25] if link == 0 else [0.25, 0.0, 0.0]
    f = np.asarray(frames[link])
    return f[:3, :3] @ local + f[:3, 3]


def write(tmp_path, d, name="problem.toml"):
    """The problem dict as a TOML file (only the tables these tests use)."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(float(v)) if isinstance(v, float) else str(v)

    lines = []
    for table in ("robot", "path", "limits", "constraints", "optimizer"):
        if table in d:
            lines.append(f"[{table}]")
            lines += [f"{k} = {value(v)}" for k, v in d[table].items()]
    lines.append("[motion]")
    lines.append(f"time = {d['motion']['time']!r}")
    for end in ("start", "goal"):
        lines.append(f"[motion.{end}]")
        lines.append(f"position = {value(d['motion'][end]['position'])}")
    for o in d.get("obstacles", []):
        lines.append("[[obstacles]]")
        lines += [f"{k} = {value(v)}" for k, v in o.items()]
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def run_cli(tmp_path, capsys, d):
    out = tmp_path / "out"
    status = main(["solve", str(write(tmp_path, d)), "--out", str(out)])
    captured = capsys.readouterr()
    return status, captured.err.strip().splitlines(), out


def assert_refused(status, err_lines, out, *fragments):
    assert status == 2
    assert len(err_lines) == 1, err_lines
    for fragment in fragments:
        assert fragment in err_lines[0], err_lines[0]
    assert not out.exists()


def with_block_at_start(d):
    d = dict(d)
    d.pop("search", None)
    d.pop("reference", None)
    centre = link_centre(d["motion"]["start"]["position"])
    d["obstacles"] = d["obstacles"] + [{"name": "block", "box": {"centre": [float(x) for x in centre], "size": [0.08, 0.08, 0.08]},
                                        "seeds": [[0.0, 0.0, 0.0]]}]
    return d


def test_the_paper_example_and_the_robot_examples_are_admissible():
    check_problem(growpath.paper_example())
    check_problem(dataclasses.replace(growpath.paper_example(), constraints=Constraints(clearance=0.01), self_collision=True))


def test_a_start_inside_an_obstacle_is_refused_by_the_api_with_the_pair_and_depth():
    problem = problem_from_dict(with_block_at_start(paper_dict()), source="cell.toml")
    for solve in (lambda: solve_seed(problem), lambda: global_search(problem, threads=1)):
        with pytest.raises(InadmissibleProblem) as info:
            solve()
        err = info.value
        assert isinstance(err, ProblemError) and err.file == "cell.toml" and err.field == "motion.start.position"
        text = str(err)
        assert "\n" not in text
        assert "link3" in text and "'block'" in text.replace('"', "'") and "penetration growth distance" in text, text
        depth = float(text.split("penetration growth distance ")[1].split(" mm")[0])
        # The 8 cm cube sits at the centre of link 3's box: sigma* is near 0, and D^P near its
        # largest value d_A + d_B (the two half diameters, 0.26 m and 0.07 m).
        d_a, d_b = np.hypot(0.25, np.hypot(0.05, 0.05)), np.sqrt(3) * 0.04
        assert 0.5 * (d_a + d_b) < depth / 1000 <= d_a + d_b + 1e-5, text  # (printed to 0.01 mm)


def test_a_start_inside_an_obstacle_gives_one_line_and_exit_2(tmp_path, capsys):
    status, err, out = run_cli(tmp_path, capsys, with_block_at_start(paper_dict()))
    assert_refused(status, err, out, "motion.start.position", "block", "penetration growth distance")


def test_a_goal_in_self_collision_is_refused(tmp_path, capsys):
    d = paper_dict()
    d["robot"] = {"builtin": "park3r", "self_collision": True}
    d["motion"]["goal"]["position"] = [0.5, 0.2, -2.9]  # link 3 folded back onto link 1
    status, err, out = run_cli(tmp_path, capsys, d)
    assert_refused(status, err, out, "motion.goal.position", "self-collision", "link1", "link3")


def test_a_start_closer_than_the_margin_is_refused_with_the_distance(tmp_path, capsys):
    d = paper_dict()
    d["constraints"] = {"clearance": 0.5}
    status, err, out = run_cli(tmp_path, capsys, d)
    assert_refused(status, err, out, "motion.", "closer than the clearance margin of 500.00 mm")
    distance = float(err[0].split(" mm apart")[0].split()[-1])
    assert 0.0 < distance < 500.0
    # The same posture is fine with a margin below that distance.
    d["constraints"] = {"clearance": 0.9 * distance / 1000}
    check_problem(problem_from_dict(d))


@pytest.mark.parametrize("field, value", [("samples", 100_000_000), ("knot_intervals", 100_000)])
def test_sizes_that_cannot_fit_are_refused_before_allocation(tmp_path, capsys, field, value):
    d = paper_dict()
    d["path"][field] = value
    status, err, out = run_cli(tmp_path, capsys, d)
    assert_refused(status, err, out, f"path.{field}", "needs about", "GB of memory")
    with pytest.raises(InadmissibleProblem, match="needs about"):
        growpath.global_search(problem_from_dict(d))


def test_the_memory_estimate_is_below_a_measured_solve_and_grows_with_the_sizes():
    small = _core.memory_needed(3, 20, 100, 6, 4, 2, False)
    assert 1e5 < small < 50e6, small
    assert _core.memory_needed(3, 20, 10_000, 6, 4, 2, False) > 50 * small
    assert _core.memory_needed(7, 1000, 100, 6, 1, 1, True) >= 8 * (7 * 999) ** 2
