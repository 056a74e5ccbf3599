"""The command line: the demo, solving a file, and one clear line with exit status 2 for bad input."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "park1997.toml"


def growpath(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "growpath.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_demo_prints_table_4_beside_the_paper_and_writes_results(tmp_path):
    run = growpath("demo", "--method", "fast", "--out", str(tmp_path))
    assert run.returncode == 0, run.stderr
    assert re.search(r"global\*\s+\[0, 0\]\s+2\s", run.stdout), run.stdout
    assert "0.214" in run.stdout  # the paper's J_d* of the global path, printed beside ours
    assert "4/4" in run.stderr  # progress
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["method"] == "fast" and len(data["paths"]) == 4 and data["paths"][data["best"]]["label"] == "global"
    assert (tmp_path / "best_trajectory.csv").exists()


def test_solve_reads_a_problem_file(tmp_path):
    run = growpath("solve", str(EXAMPLE), "--method", "fast", "--threads", "1")
    assert run.returncode == 0, run.stderr
    assert "global optimum: 'global'" in run.stdout


BASE = EXAMPLE.read_text()
POLYTOPE_CUBE = "[[0.3,-0.6,0.0],[0.6,-0.6,0.0],[0.3,-0.3,0.0],[0.6,-0.3,0.0],[0.3,-0.6,0.3],[0.6,-0.6,0.3],[0.3,-0.3,0.3],[0.6,-0.3,0.3]"


def obstacle_block(body: str, seeds: str = "[[0.0, 0.0, 0.0]]") -> str:
    return f"\n[[obstacles]]\nname = \"extra\"\n{body}\nseeds = {seeds}\n"


def with_search_all(text: str) -> str:
    # An extra obstacle changes the combinations: search all of them, without references.
    head, rest = text.split("[search]", 1)
    optimizer = rest[rest.index("[optimizer]"):rest.index("[[reference]]")]
    return head + '[search]\ncombinations = "all"\n\n' + optimizer


BAD_INPUTS = {
    "unknown key": (BASE.replace("[motion]\n", "[motion]\nspeed = 3\n"), "motion.speed"),
    "wrong vector length": (BASE.replace("torque = [1000.0, 1000.0, 200.0]", "torque = [1000.0, 200.0]"), "limits.torque"),
    "non-positive time": (re.sub(r"time = [0-9.]+", "time = -1.0", BASE, count=1), "motion.time"),
    "k too small": (re.sub(r"knot_intervals = \d+", "knot_intervals = 2", BASE), "path.knot_intervals"),
    "no samples": (re.sub(r"samples = \d+", "samples = 0", BASE), "path.samples"),
    "nan": (BASE.replace("velocity = [12.0, 12.0, 12.0]", "velocity = [12.0, nan, 12.0]"), "limits.velocity"),
    "seed outside its box": (BASE.replace("[-0.1, -0.1, 0.1]", "[-0.2, -0.1, 0.1]", 1), "obstacles[0].seeds[0]"),
    "seed outside its polytope": (with_search_all(BASE) + obstacle_block(f"polytope = {{ vertices = {POLYTOPE_CUBE}] }}", "[[0.2, 0.0, 0.0]]"), "obstacles[2].seeds[0]"),
    "non-convex polytope": (with_search_all(BASE) + obstacle_block(f"polytope = {{ vertices = {POLYTOPE_CUBE},[0.45,-0.45,0.15]] }}"), "obstacles[2].polytope.vertices"),
    "degenerate polytope": (with_search_all(BASE) + obstacle_block("polytope = { vertices = [[0,0,0],[1,0,0],[0,1,0],[1,1,0]] }"), "obstacles[2].polytope.vertices"),
    "TOML syntax": (BASE + "\n[broken\n", "<file>"),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_bad_input_gets_one_line_and_exit_status_2(tmp_path, case):
    text, field = BAD_INPUTS[case]
    problem = tmp_path / "problem.toml"
    problem.write_text(text)
    out = tmp_path / "out"
    run = growpath("solve", str(problem), "--out", str(out))
    assert run.returncode == 2, (run.stdout, run.stderr)
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    assert str(problem) in lines[0] and field in lines[0], lines[0]
    assert not out.exists(), "no partial output"
    assert run.stdout == ""


def test_missing_file_and_bad_thread_count(tmp_path):
    run = growpath("solve", str(tmp_path / "none.toml"))
    assert run.returncode == 2 and "file not found" in run.stderr and len(run.stderr.strip().splitlines()) == 1
    run = growpath("demo", "--threads", "-1")
    assert run.returncode == 2 and "--threads" in run.stderr
