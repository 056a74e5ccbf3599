"""The progress of `growpath solve` / `demo` (growpath.progress), through the real command in a
subprocess on a fast cell: the phase lines on stderr in order with their times, `--quiet`
silent on stderr, `--json` JSON lines alone on stdout whose answer matches results.json; and the
search's answer the same, bit for bit, with the progress callback or without it."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import growpath
from growpath.planner import global_search
from growpath.progress import Progress

ROOT = Path(__file__).resolve().parent.parent
CELL = ROOT / "benchmarks" / "cells" / "panda_wall.toml"  # an automatic search of about a second
PHASES = ["robot 'panda' loaded", "automatic search (fast)", "candidates: ", "local solves: ", "certificate of 'class 1': held",
          "outputs written"]


def growpath_command(*args, cwd):
    return subprocess.run([sys.executable, "-m", "growpath", *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          env={**os.environ, "GROWPATH_CACHE_DIR": str(Path(cwd) / "cache")}, timeout=600)


def test_solve_prints_the_phase_lines_in_order_with_times(tmp_path):
    run = growpath_command("solve", CELL, "--out", tmp_path / "out", "--no-figures", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    lines = [line for line in run.stderr.splitlines() if line.startswith("[")]
    found = [next(i for i, line in enumerate(lines) if phase in line) for phase in PHASES]
    assert found == sorted(found), lines
    times = [float(re.match(r"\[\s*([0-9.]+) s\]", line).group(1)) for line in lines]
    assert times == sorted(times) and times[-1] > 0, lines
    robot = lines[found[0]]
    assert "7 joints" in robot and "collision bodies" in robot and "checked body pairs" in robot, robot
    certificate = lines[found[4]]
    assert re.search(r"worst clearance \d+\.\d\d mm at t = \d\.\d{3} s \(panda_\w+ / wall\)", certificate), certificate
    assert "results.json" in lines[found[5]] and str(tmp_path / "out") in lines[found[5]]
    assert "global optimum" in run.stdout or "class 1*" in run.stdout  # the table stays on stdout


def test_quiet_is_silent_on_stderr_and_keeps_the_table(tmp_path):
    run = growpath_command("solve", CELL, "--quiet", cwd=tmp_path)
    assert run.returncode == 0
    assert run.stderr == ""
    assert "class 1*" in run.stdout and "J_d*" in run.stdout


def test_json_lines_alone_on_stdout_and_the_answer_matches_results_json(tmp_path):
    out = tmp_path / "out"
    run = growpath_command("solve", CELL, "--json", "--out", out, "--no-figures", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert run.stderr == ""
    events = [json.loads(line) for line in run.stdout.splitlines()]  # every line parses
    kinds = [e["event"] for e in events]
    assert kinds == ["robot", "search", "candidates", "local_solves", "certificate", "outputs", "answer"], kinds
    assert all(isinstance(e["elapsed_s"], float) for e in events)
    assert [e["elapsed_s"] for e in events] == sorted(e["elapsed_s"] for e in events)
    answer = events[-1]
    results = json.loads((out / "results.json").read_text())
    best = results["paths"][results["best"]]
    assert answer["converged"] is True and answer["exit_status"] == 0
    assert answer["best"] == best["label"] and answer["J_d"] == best["J_d"]
    obstacle_part = next(p for p in best["certificate"]["parts"] if p["part"] == "obstacle pairs")
    assert answer["certificate"]["held"] is True and answer["certificate"]["failed_parts"] == []
    assert answer["certificate"]["worst_clearance_mm"] == round(1e3 * obstacle_part["worst"], 3)
    assert answer["certificate"]["instant_s"] == obstacle_part["instant"] and answer["certificate"]["where"] == obstacle_part["where"]
    assert sorted(answer["outputs"]) == sorted(str(p) for p in out.iterdir() if p.is_file())
    robot = events[0]
    assert robot["name"] == "panda" and len(robot["joints"]) == 7 and robot["joints"][0] == "panda_joint1"
    solves = events[3]
    assert solves["converged"] <= solves["solved"] and solves["best_J_d"] <= min(p["J_d"] for p in results["paths"] if p["converged"]) + 1e-12


def test_json_of_bad_input_is_one_line_on_stderr_and_nothing_on_stdout(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(re.sub(r"^time = 2.0$", "time = -1.0", CELL.read_text(), count=1, flags=re.M))
    run = growpath_command("solve", bad, "--json", cwd=tmp_path)
    assert run.returncode == 2
    assert run.stdout == ""
    assert len(run.stderr.strip().splitlines()) == 1 and "motion.time" in run.stderr, run.stderr


def test_demo_json_answers_for_each_method(tmp_path):
    run = growpath_command("demo", "--method", "fast", "--no-retime", "--json", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    events = [json.loads(line) for line in run.stdout.splitlines()]
    assert events[0]["event"] == "robot" and events[0]["name"] == "park3r"
    candidates = next(e for e in events if e["event"] == "candidates")
    assert candidates["automatic"] is False and candidates["candidates"] == 4
    solves = next(e for e in events if e["event"] == "local_solves")
    assert solves["solved"] == 4
    assert events[-1]["event"] == "answer" and events[-1]["best"] == "global" and events[-1]["outputs"] == []


def test_the_progress_callback_changes_nothing_in_the_search():
    problem = growpath.paper_example()
    events = []
    with open(os.devnull, "w") as sink:
        watch = Progress("text", stream=sink).search(problem, "fast")
        watched = global_search(problem, method="fast", threads=2, on_event=lambda e: (events.append(e), watch(e)))
    plain = global_search(problem, method="fast", threads=1)
    assert [p.J_d for p in watched.paths] == [p.J_d for p in plain.paths]
    assert all((a.free == b.free).all() for a, b in zip(watched.paths, plain.paths))
    assert sorted(e["index"] for e in events if e["phase"] == "combination") == [0, 1, 2, 3]
    assert events[-1] == {"phase": "certification"}
    assert watch.solved == 4 and watch.best == min(p.J_d for p in plain.paths if p.converged)


def test_batch_json_gives_one_event_per_task_and_the_answer(tmp_path):
    from test_batch import small_problem

    (tmp_path / "cell.toml").write_text(small_problem())
    (tmp_path / "bad.toml").write_text(small_problem().replace("[path]", "[path]\nknots = 12"))
    (tmp_path / "manifest.toml").write_text('[[task]]\nid = "cell"\nproblem = "cell.toml"\n[[task]]\nid = "bad"\nproblem = "bad.toml"\n')
    run = growpath_command("batch", tmp_path / "manifest.toml", "--out", tmp_path / "out", "--workers", 1, "--json", cwd=tmp_path)
    assert run.returncode == 1, run.stderr  # the bad task is an error
    events = [json.loads(line) for line in run.stdout.splitlines()]
    assert [e["event"] for e in events] == ["batch", "tasks", "task", "task", "outputs", "answer"]
    tasks = {e["id"]: e for e in events if e["event"] == "task"}
    summary = {r["id"]: r for r in json.loads((tmp_path / "out" / "summary.json").read_text())}
    assert tasks["cell"]["status"] == summary["cell"]["status"] == "ok" and tasks["cell"]["J_d"] == summary["cell"]["J_d"]
    assert tasks["bad"]["status"] == summary["bad"]["status"] == "failed" and "path.knots" in tasks["bad"]["error"]
    assert events[-1]["exit_status"] == 1 and events[-1]["tasks"] == 2
    quiet = growpath_command("batch", tmp_path / "manifest.toml", "--out", tmp_path / "again", "--workers", 1, "--quiet", cwd=tmp_path)
    assert quiet.stderr == "" and "2 tasks" in quiet.stdout


def test_json_events_are_valid_json_with_nan_and_numpy_values():
    import io

    import numpy as np

    out = io.StringIO()
    Progress("json", out=out).event("task", "", J_d=float("nan"), worst=[np.float64(1.5), float("inf")], q=np.array([0.0, np.nan]))
    assert json.loads(out.getvalue()) | {"elapsed_s": 0} == {"event": "task", "elapsed_s": 0, "J_d": None, "worst": [1.5, None],
                                                             "q": [0.0, None]}
