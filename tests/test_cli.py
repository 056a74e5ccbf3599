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
    # Retimed by default: the table of minimum times, retimed/ and a viewer with both timings.
    assert "minimum time" in run.stdout and (tmp_path / "retimed" / "retimed.json").exists()
    assert all("optimal" in p["motions"] for p in _viewer_data(tmp_path / "viewer.html")["paths"])


def test_solve_reads_a_problem_file(tmp_path):
    run = growpath("solve", str(EXAMPLE), "--method", "fast", "--threads", "1")
    assert run.returncode == 0, run.stderr
    assert "global optimum: 'global'" in run.stdout


def test_solve_and_plot_without_figures_write_viewer_and_report(tmp_path):
    out = tmp_path / "solved"
    run = growpath("solve", str(EXAMPLE), "--method", "fast", "--threads", "1", "--out", str(out), "--no-figures")
    assert run.returncode == 0, run.stderr
    assert (out / "results.json").exists() and (out / "viewer.html").exists() and (out / "report.html").exists()
    assert not list(out.glob("fig*"))
    again = tmp_path / "again"
    assert growpath("plot", str(out / "results.json"), "--out", str(again), "--no-figures").returncode == 0
    assert (again / "report.html").exists() and not list(again.glob("fig*"))
    assert growpath("plot", str(out / "results.json"), "--out", str(again)).returncode == 0
    assert {f.name for f in again.glob("fig*.png")} == {"fig3_paths.png", "fig4_convergence.png", "fig5_joints.png", "fig6_dynamics.png"}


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


# ---------------------------------------------------------------------------------------------
# plot and retime: the outputs with the time-optimal motions, and bad input (one line, status 2,
# nothing written).


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """`growpath solve --retime --out DIR` of the paper's example (fast)."""
    out = tmp_path_factory.mktemp("solved")
    run = growpath("solve", str(EXAMPLE), "--method", "fast", "--retime", "--out", str(out))
    assert run.returncode == 0, run.stderr
    return out


def _viewer_data(page: Path) -> dict:
    text = page.read_text()
    return json.loads(re.search(r'<script type="application/json" id="growpath-data">(.*?)</script>', text, re.S).group(1))


def test_solve_retime_writes_a_viewer_and_report_with_both_timings(solved):
    retimed = json.loads((solved / "retimed" / "retimed.json").read_text())["paths"]
    data = _viewer_data(solved / "viewer.html")
    assert data["meta"]["retimed"]
    for p, r in zip(data["paths"], retimed):
        assert set(p["motions"]) == {"fixed", "optimal"}
        assert p["motions"]["optimal"]["duration"] == pytest.approx(r["total_time"]) == p["minimum_time"]
    report = (solved / "report.html").read_text()
    assert 'id="minimum-times"' in report and "the fastest" in report
    assert report.count("data:image/png;base64,") == 4 + 3 * len(retimed)  # Figs. 3-6, speed, torque and velocity per path
    assert 'href="retimed/retime_global_speed.svg"' in report
    for r in retimed:
        assert f"{r['total_time']:.4f}" in report


def test_plot_picks_up_the_retiming_beside_the_results(solved, tmp_path):
    run = growpath("plot", str(solved / "results.json"), "--out", str(tmp_path / "again"))
    assert run.returncode == 0, run.stderr
    assert "optimal" in _viewer_data(tmp_path / "again" / "viewer.html")["paths"][0]["motions"]
    assert 'id="minimum-times"' in (tmp_path / "again" / "report.html").read_text()


def test_retime_command_writes_viewer_and_report(solved, tmp_path):
    out = tmp_path / "fast"
    run = growpath("retime", str(solved / "results.json"), "--out", str(out), "--safety-factor", "0.9")
    assert run.returncode == 0, run.stderr
    data = _viewer_data(out / "viewer.html")
    times = [p["motions"]["optimal"]["duration"] for p in data["paths"]]
    written = json.loads((out / "retimed.json").read_text())["paths"]
    assert times == pytest.approx([r["total_time"] for r in written])
    assert 'id="minimum-times"' in (out / "report.html").read_text() and (out / "fig3_paths.png").exists()
    bare = tmp_path / "bare"
    assert growpath("retime", str(solved / "results.json"), "--out", str(bare), "--no-figures").returncode == 0
    assert (bare / "viewer.html").exists() and (bare / "report.html").exists() and not list(bare.glob("*.png"))


def _bad_results(tmp_path) -> dict:
    folder = tmp_path / "inputs"
    folder.mkdir(exist_ok=True)
    files = {}
    (folder / "notjson.json").write_text("{ this is not json")
    files["not JSON"] = folder / "notjson.json"
    (folder / "list.json").write_text("[1, 2, 3]")
    files["a JSON list"] = folder / "list.json"
    (folder / "nopaths.json").write_text(json.dumps({"paths": []}))
    files["no paths"] = folder / "nopaths.json"
    (folder / "binary.json").write_bytes(b"\xff\xfe\x00garbage")
    files["binary"] = folder / "binary.json"
    files["missing"] = folder / "missing.json"
    files["a folder"] = folder
    return files


def _truncated(solved, tmp_path, edit) -> Path:
    data = json.loads((solved / "results.json").read_text())
    edit(data)
    target = tmp_path / "truncated.json"
    target.write_text(json.dumps(data))
    return target


def _one_line_exit_2(run, *fragments):
    assert run.returncode == 2, (run.stdout, run.stderr)
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


@pytest.mark.parametrize("command", ["plot", "retime"])
def test_plot_and_retime_reject_bad_files_with_one_line(command, tmp_path):
    for case, file in _bad_results(tmp_path).items():
        out = tmp_path / f"out-{command}-{case.replace(' ', '_')}"
        run = growpath(command, str(file), "--out", str(out))
        _one_line_exit_2(run, str(file))
        assert not out.exists(), f"{case}: partial output"


@pytest.mark.parametrize("command", ["plot", "retime"])
def test_plot_and_retime_reject_incomplete_results_with_one_line(command, solved, tmp_path):
    edits = {
        "no problem": lambda d: d.pop("problem"),
        "no coefficients": lambda d: [p.pop("coefficients") for p in d["paths"]],
        "bad problem": lambda d: d["problem"]["motion"].__setitem__("time", -1.0),
        "paths not a list": lambda d: d.__setitem__("paths", {"a": 1}),
    }
    if command == "plot":
        edits["no trajectory"] = lambda d: [p.pop("trajectory") for p in d["paths"]]
    for case, edit in edits.items():
        file = _truncated(solved, tmp_path, edit)
        out = tmp_path / f"out-{case.replace(' ', '_')}"
        _one_line_exit_2(growpath(command, str(file), "--out", str(out)), str(file))
        assert not out.exists(), case


def test_retime_rejects_bad_options_with_one_line(solved, tmp_path):
    results = str(solved / "results.json")
    out = tmp_path / "out"
    cases = {
        ("--grid", "0"): "--grid",
        ("--safety-factor", "2"): "--safety-factor",
        ("--safety-factor", "0"): "--safety-factor",
        ("--torque-limit", "1,2"): "torque_limit",
        ("--velocity-limit", "x"): "--velocity-limit",
        ("--torque-limit", "1000,100,200"): "joint 2",  # below gravity: infeasible
    }
    for args, fragment in cases.items():
        _one_line_exit_2(growpath("retime", results, "--out", str(out), *args), fragment)
        assert not out.exists(), args


def test_plot_rejects_a_bad_retimed_file_with_one_line(solved, tmp_path):
    results = str(solved / "results.json")
    out = tmp_path / "out"
    _one_line_exit_2(growpath("plot", results, "--out", str(out), "--retimed", str(tmp_path / "none.json")), "not found")
    other = json.loads((solved / "retimed" / "retimed.json").read_text())
    other["paths"][0]["J_d"] += 0.01
    (tmp_path / "other.json").write_text(json.dumps(other))
    _one_line_exit_2(growpath("plot", results, "--out", str(out), "--retimed", str(tmp_path / "other.json")), "another search")
    (tmp_path / "bad.json").write_text("[]")
    _one_line_exit_2(growpath("plot", results, "--out", str(out), "--retimed", str(tmp_path / "bad.json")), "--retimed")
    assert not out.exists()
    blocked = tmp_path / "file"
    blocked.write_text("")
    _one_line_exit_2(growpath("plot", results, "--out", str(blocked / "sub")), "--out")


def test_demo_retimes_by_default(tmp_path):
    run = growpath("demo", "--method", "fast", "--no-retime", "--out", str(tmp_path / "plain"))
    assert run.returncode == 0, run.stderr
    assert "minimum time" not in run.stdout and not (tmp_path / "plain" / "retimed").exists()
    assert list(_viewer_data(tmp_path / "plain" / "viewer.html")["paths"][0]["motions"]) == ["fixed"]
