"""`growpath batch`: a manifest of 20 small tasks (the paper's example at k = 12, l = 48, two seed
combinations, with its obstacles moved and its start and goal varied; 2 of them bad) on the local
pool and on a real local Ray cluster (2 CPUs, loopback only), with a worker killed mid-run;
resume after Ctrl-C; bad input."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

import growpath
from growpath import batch
from growpath.cli import main
from growpath.results import search_to_dict

from failing_problems import paper_without_budget

PAPER = Path(growpath.__file__).parent / "problems" / "park1997.toml"
BAD_IDS = {"bad-key", "bad-start"}
CLI = [sys.executable, "-m", "growpath.cli", "batch"]


def small_problem(dx: float = 0.0, dy: float = 0.0) -> str:
    """The paper's example, smaller (k = 12, l = 48, combinations global and local (1), no
    reference numbers), with obstacle 1 moved by (dx, dy)."""
    text = PAPER.read_text().split("# Table 4")[0]
    for old, new in (("knot_intervals = 20", "knot_intervals = 12"), ("samples = 100", "samples = 48"),
                     ("combinations = [[0, 0], [1, 1], [0, 1], [1, 0]]", "combinations = [[0, 0], [1, 1]]"),
                     ('labels = ["global", "local (1)", "local (2)", "local (3)"]', 'labels = ["global", "local (1)"]'),
                     ("centre = [0.4722, -0.4308, 0.09835]", f"centre = [{0.4722 + dx!r}, {-0.4308 + dy!r}, 0.09835]")):
        assert old in text, old
        text = text.replace(old, new)
    return text


def write_manifest(folder: Path) -> Path:
    """20 tasks: 9 problem files with obstacle 1 moved, 9 template tasks with start and goal
    varied, a problem file with an unknown key and a template task whose start has 2 entries."""
    cells = folder / "cells"
    cells.mkdir(parents=True)
    (cells / "cell.toml").write_text(small_problem())
    (cells / "bad.toml").write_text(small_problem().replace("[path]", "[path]\nknots = 12"))
    lines = []
    for i in range(9):
        dx, dy = 0.01 * (i % 3 - 1), 0.01 * (i // 3 - 1)
        (cells / f"moved-{i}.toml").write_text(small_problem(dx, dy))
        lines += ["[[task]]", f'id = "moved-{i}"', f'problem = "cells/moved-{i}.toml"']
    for i in range(9):
        start = [-1.3962634015954636 + 0.03 * (i - 4), -0.7853981633974483 + 0.02 * (i % 3), -0.7853981633974483]
        goal = [1.3962634015954636, 0.7853981633974483 - 0.02 * (i % 2), 0.7853981633974483 + 0.03 * (i - 4)]
        lines += ["[[task]]", f'id = "pick-{i}"', 'template = "cells/cell.toml"', f"start = {start!r}", f"goal = {goal!r}"]
    lines += ["[[task]]", 'id = "bad-key"', 'problem = "cells/bad.toml"',
              "[[task]]", 'id = "bad-start"', 'template = "cells/cell.toml"', "start = [0.0, 0.0]", "goal = [1.0, 0.5, 0.5]"]
    manifest = folder / "manifest.toml"
    manifest.write_text("\n".join(lines) + "\n")
    return manifest


@pytest.fixture(scope="module")
def manifest(tmp_path_factory) -> Path:
    return write_manifest(tmp_path_factory.mktemp("batch"))


def run_cli(args, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True, timeout=300, **kwargs)


@pytest.fixture(scope="module")
def local_run(manifest, tmp_path_factory) -> Path:
    """The manifest on a local pool of 2 workers."""
    out = tmp_path_factory.mktemp("local") / "out"
    run = run_cli([manifest, "--out", out, "--workers", 2])
    assert run.returncode == 1, run.stderr  # the two bad tasks
    assert "Traceback" not in run.stderr
    return out


def summary(out: Path) -> list[dict]:
    return json.loads((out / "summary.json").read_text())


def results_without_times(out: Path, task_id: str) -> dict:
    data = json.loads((out / "tasks" / task_id / "results.json").read_text())
    data.pop("wall_time_s")
    return data


def assert_same_results(out: Path, reference: Path, rows: list[dict]) -> None:
    """Every task that solved has the same results.json as in the reference run (bits, apart from wall times)."""
    solved = [r["id"] for r in rows if r["status"] != "failed"]
    assert len(solved) == 18
    for task_id in solved:
        assert results_without_times(out, task_id) == results_without_times(reference, task_id), task_id


def test_local_pool_solves_every_task_and_records_the_bad_ones(local_run, manifest):
    rows = summary(local_run)
    tasks = batch.load_manifest(manifest)
    assert [r["id"] for r in rows] == [t.id for t in tasks]  # manifest order, every task
    assert list(rows[0]) == list(batch.SUMMARY_FIELDS)
    for row in rows:
        if row["id"] in BAD_IDS:
            assert row["status"] == "failed" and row["attempts"] == 1 and row["J_d"] is None
            assert "\n" not in row["error"]
        else:
            assert row["status"] == "ok" and row["converged"] and row["error"] == "", row
            assert 0.1 < row["J_d"] < 0.5 and row["attempts"] == 1 and row["worker"]
            assert row["certified"] in (True, False)  # the penalised paths have body pairs to check
    errors = {r["id"]: r["error"] for r in rows}
    assert errors["bad-key"].startswith(str(manifest.parent / "cells" / "bad.toml") + ": path.knots: unknown key")
    assert "motion.start.position" in errors["bad-start"] and "(got [0.0, 0.0])" in errors["bad-start"]
    assert len({r["J_d"] for r in rows if r["J_d"] is not None}) == 18  # the tasks differ
    # summary.csv: the same rows; report.html: the table and the histograms.
    lines = (local_run / "summary.csv").read_text().splitlines()
    assert lines[0] == ",".join(batch.SUMMARY_FIELDS) and len(lines) == 21
    report = (local_run / "report.html").read_text()
    assert report.count("<tr class=") == 20 and "data:image/png;base64," in report
    assert "18 ok, 0 not converged, 2 failed" in report
    # Each task's folder: results.json with its content hash, task.json with the same row.
    for task in tasks:
        folder = local_run / "tasks" / task.id
        record = json.loads((folder / "task.json").read_text())
        assert record["content_hash"] == task.content_hash == rows[[t.id for t in tasks].index(task.id)]["content_hash"]
        if task.id in BAD_IDS:
            assert not (folder / "results.json").exists()
        else:
            assert json.loads((folder / "results.json").read_text())["batch"] == {"id": task.id, "content_hash": task.content_hash}
            assert (folder / "best_trajectory.csv").exists()
        assert not list(folder.glob(".*.partial"))


def test_batch_gives_the_bits_of_the_in_process_search(local_run, manifest):
    """A task's results.json is what growpath.global_search gives in this process for the same
    problem table (template start and goal replaced), whatever process ran it."""
    tasks = {t.id: t for t in batch.load_manifest(manifest)}
    for task_id in ("moved-4", "pick-0", "pick-8"):
        task = tasks[task_id]
        problem = growpath.problem_from_dict(batch.resolved_problem_table(task.payload()), source=task.source)
        expected = json.loads(json.dumps(search_to_dict(growpath.global_search(problem, threads=2))))
        expected.pop("wall_time_s")
        stored = results_without_times(local_run, task_id)
        assert stored.pop("batch")["id"] == task_id
        assert stored == expected, task_id
    assert tasks["pick-0"].payload()["start"][0] == pytest.approx(-1.3962634015954636 - 0.12)


def _task_files(out: Path) -> set[str]:
    return {p.parent.name for p in (out / "tasks").glob("*/task.json")}


def _terminal_ctrl_c() -> None:
    """In the child before exec: SIGINT at its default, as under a terminal. A shell that starts
    a job in the background without job control (`cmd &` in a script, as CI runners may) makes
    its children ignore SIGINT, Python keeps it ignored, and the batch would never see Ctrl-C."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for_tasks(process, out: Path, count: int, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while len(_task_files(out)) < count:
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the batch did not start"
        time.sleep(0.02)


def _pool_workers(pid: int) -> list[int]:
    """The worker processes of a batch: its children started by multiprocessing's spawn."""
    children = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (entry / "cmdline").read_bytes()
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid and b"spawn_main" in cmdline:
            children.append(int(entry.name))
    return children


def test_resume_after_ctrl_c_redoes_only_the_missing_tasks(manifest, local_run, tmp_path):
    out = tmp_path / "out"
    process = subprocess.Popen(CLI + [str(manifest), "--out", str(out), "--workers", "2"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, preexec_fn=_terminal_ctrl_c)
    _wait_for_tasks(process, out, 5)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr and "--resume" in stderr
    finished = _task_files(out)
    assert 5 <= len(finished) < 20, finished
    rows = summary(out)
    assert len(rows) == 20
    interrupted = {r["id"] for r in rows if r["error"].startswith("interrupted")}
    assert interrupted == {r["id"] for r in rows} - finished
    stamps = {i: (out / "tasks" / i / "task.json").stat().st_mtime_ns for i in finished}
    # One finished task's output lost: it runs again with the unfinished ones, nothing else does.
    lost = sorted(finished - BAD_IDS)[0]
    shutil.rmtree(out / "tasks" / lost)
    run = run_cli([manifest, "--out", out, "--workers", 2, "--resume"])
    assert run.returncode == 1, run.stderr
    assert f"({len(finished) - 1} done before, skipped)" in run.stdout
    assert _task_files(out) == {r["id"] for r in rows}
    for task_id, stamp in stamps.items():
        if task_id != lost:
            assert (out / "tasks" / task_id / "task.json").stat().st_mtime_ns == stamp, task_id
    rows = summary(out)
    assert [r["status"] for r in rows] == [r["status"] for r in summary(local_run)]
    assert_same_results(out, local_run, rows)
    # Other content (a moved start) is not the same task: --resume runs it again, only it.
    lines = manifest.read_text().splitlines()
    start = lines.index('id = "pick-0"') + 2
    assert lines[start].startswith("start = ")
    lines[start] = "start = [-1.5, -0.78, -0.78]"
    changed = manifest.parent / "changed.toml"
    changed.write_text("\n".join(lines) + "\n")
    run = run_cli([changed, "--out", out, "--workers", 2, "--resume"])
    assert "(19 done before, skipped)" in run.stdout, run.stdout + run.stderr


@pytest.mark.parametrize("retries", [2, 0])
def test_a_killed_worker_has_its_task_retried(manifest, local_run, tmp_path, retries):
    out = tmp_path / "out"
    process = subprocess.Popen(CLI + [str(manifest), "--out", str(out), "--workers", "2", "--retries", str(retries)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_tasks(process, out, 3)
    workers = _pool_workers(process.pid)
    assert len(workers) == 2, workers
    os.kill(workers[0], signal.SIGKILL)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 1, stderr
    rows = summary(out)
    assert len(rows) == 20 and "Traceback" not in stderr
    died = [r for r in rows if r["error"].startswith("the worker died")]
    retried = [r for r in rows if r["attempts"] != 1]
    if retries:
        assert not died and len(retried) == 1, rows
        assert retried[0]["attempts"] == 2 and retried[0]["status"] == "ok"
        assert_same_results(out, local_run, rows)
    else:
        assert not retried and len(died) == 1, rows
        assert died[0]["error"] == "the worker died on each of 1 attempts (killed by SIGKILL)" and died[0]["status"] == "failed"
        assert sum(r["status"] == "failed" for r in rows) == 3
        # ... and --resume runs it again (a worker's death is no property of the task).
        run = run_cli([manifest, "--out", out, "--workers", 2, "--resume"])
        assert "(19 done before, skipped)" in run.stdout, run.stdout + run.stderr
        assert_same_results(out, local_run, summary(out))


def test_a_task_table_in_csv(tmp_path):
    (tmp_path / "cell.toml").write_text(small_problem())
    (tmp_path / "picks.csv").write_text("id,template,start,goal\n"
                                        "a,cell.toml,-1.3962634015954636 -0.7853981633974483 -0.7853981633974483,1.39 0.78 0.78\n"
                                        "b,cell.toml,-1.3 -0.7 -0.7,1.3 0.7 0.7\n")
    (tmp_path / "manifest.toml").write_text('task_table = "picks.csv"\n[[task]]\nid = "c"\nproblem = "cell.toml"\n')
    tasks = batch.load_manifest(tmp_path / "manifest.toml")
    assert [(t.id, t.start) for t in tasks] == [("c", None), ("a", (-1.3962634015954636, -0.7853981633974483, -0.7853981633974483)),
                                                ("b", (-1.3, -0.7, -0.7))]
    assert tasks[0].content_hash != tasks[1].content_hash  # the same problem apart from the goal
    with batch.LocalPool(1) as pool:
        result = batch.run_batch(tasks, tmp_path / "out", pool)
        assert [r["status"] for r in result.rows] == ["ok"] * 3 and result.ran == ["c", "a", "b"]
        (worker,) = {r["worker"] for r in result.rows}
        again = batch.run_batch(tasks[:1], tmp_path / "again", pool)  # the same worker serves the next batch
        assert again.rows[0]["worker"] == worker
        assert results_without_times(tmp_path / "again", "c") == results_without_times(tmp_path / "out", "c")
        # --figures: the task's figures, viewer and report, drawn by the worker; the batch report links to it.
        figures = batch.run_batch(tasks[:1], tmp_path / "figures", pool, figures=True)
    folder = tmp_path / "figures" / "tasks" / "c"
    assert figures.rows[0]["status"] == "ok"
    assert {"report.html", "viewer.html", "fig3_paths.png", "fig6_dynamics.svg"} <= {p.name for p in folder.iterdir()}
    assert '<a href="tasks/c/report.html">c</a>' in (tmp_path / "figures" / "report.html").read_text()


# ---------------------------------------------------------------------------------------------
# A task whose search fails, or that raises: recorded, and the batch goes on


def write_failing_manifest(folder: Path) -> Path:
    """3 tasks; the middle one (the paper's example, automatic search, no budget to converge)
    finds no path."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "cell.toml").write_text(small_problem())
    (folder / "stuck.toml").write_text(paper_without_budget(automatic=True))
    manifest = folder / "manifest.toml"
    manifest.write_text("".join(f'[[task]]\nid = "{i}"\nproblem = "{f}"\n' for i, f in (("first", "cell.toml"), ("stuck", "stuck.toml"),
                                                                                       ("last", "cell.toml"))))
    return manifest


def assert_failing_batch_saved(out: Path, run: subprocess.CompletedProcess) -> None:
    """Every task saved; the middle one not converged with its reason, and counted."""
    assert run.returncode == 1 and "Traceback" not in run.stderr, run.stderr
    assert "3 tasks: 2 ok, 1 not converged, 0 failed, 0 errors" in run.stdout, run.stdout
    rows = summary(out)
    assert [(r["id"], r["status"]) for r in rows] == [("first", "ok"), ("stuck", "not_converged"), ("last", "ok")]
    stuck = rows[1]
    assert stuck["error"].startswith("no path found: best candidate 'failed candidate', ") and "\n" not in stuck["error"]
    assert "; worst: link3 / obstacle 'obstacle " in stuck["error"] and " mm deep at t = " in stuck["error"] and stuck["best"] == "failed candidate" and stuck["converged"] is False
    for task_id in ("first", "stuck", "last"):
        assert (out / "tasks" / task_id / "results.json").is_file() and (out / "tasks" / task_id / "task.json").is_file()
    kept = json.loads((out / "tasks" / "stuck" / "results.json").read_text())
    assert kept["best"] is None and kept["least_violating"] == 0 and kept["paths"][0]["violations"]
    assert "2 ok, 1 not converged, 0 failed, 0 errors" in (out / "report.html").read_text()


def test_a_task_that_finds_no_path_is_recorded_and_the_batch_goes_on(tmp_path):
    manifest = write_failing_manifest(tmp_path / "in")
    out = tmp_path / "out"
    assert_failing_batch_saved(out, run_cli([manifest, "--out", out, "--workers", 2]))


class InProcess:
    """An executor that runs each task in this process (so that a test can make it raise)."""

    name = "in process"

    def run(self, payloads, retries, done):
        for payload in payloads:
            outcome = batch.solve_task(payload)
            outcome["record"]["attempts"] = 1
            done(outcome)


def test_an_unexpected_error_in_a_task_is_recorded_and_the_batch_goes_on(tmp_path, monkeypatch):
    manifest = write_failing_manifest(tmp_path / "in")
    solve = growpath.planner.global_search

    def failing(problem, *args, **kwargs):
        if problem.time == 1.0 and problem.knot_intervals == 12 and problem.automatic is None:  # the two cell.toml tasks
            raise RuntimeError("a bug\nover two lines")
        return solve(problem, *args, **kwargs)

    monkeypatch.setattr(growpath.planner, "global_search", failing)
    result = batch.run_batch(batch.load_manifest(manifest), tmp_path / "out", InProcess())
    assert [r["status"] for r in result.rows] == ["error", "not_converged", "error"]
    assert result.rows[0]["error"] == "RuntimeError: a bug over two lines"
    assert not (tmp_path / "out" / "tasks" / "first" / "results.json").exists()
    assert (tmp_path / "out" / "tasks" / "stuck" / "results.json").is_file()
    assert "0 ok, 1 not converged, 0 failed, 2 errors" in (tmp_path / "out" / "report.html").read_text()


# ---------------------------------------------------------------------------------------------
# Bad input: one line, exit status 2, nothing written


def _manifest(tmp_path, text: str, problem: bool = True) -> Path:
    if problem:
        (tmp_path / "cell.toml").write_text(small_problem())
    file = tmp_path / "m.toml"
    file.write_text(text)
    return file


GOOD_TASK = '[[task]]\nid = "a"\nproblem = "cell.toml"\n'
BAD_MANIFESTS = {
    "unknown manifest key": ('tasks = 3\n' + GOOD_TASK, "m.toml: tasks: unknown key (known: task, task_table) (got 3)"),
    "unknown task key": ('[[task]]\nid = "a"\nproblem = "cell.toml"\nseed = 1\n', "m.toml: task[0].seed: unknown key"),
    "missing problem file": ('[[task]]\nid = "a"\nproblem = "nowhere.toml"\n', "m.toml: task[0].problem: file not found (got 'nowhere.toml')"),
    "duplicate ids": (GOOD_TASK * 2, "m.toml: task[1].id: duplicate task id (also task[0]) (got 'a')"),
    "template without goal": ('[[task]]\nid = "a"\ntemplate = "cell.toml"\nstart = [0.0, 0.0, 0.0]\n', "m.toml: task[0].goal: required with 'template'"),
    "start not numbers": ('[[task]]\nid = "a"\ntemplate = "cell.toml"\nstart = ["x"]\ngoal = [1.0]\n', "m.toml: task[0].start: must be a non-empty list"),
    "id not a folder name": ('[[task]]\nid = "../a"\nproblem = "cell.toml"\n', "m.toml: task[0].id: required: a name"),
    "no tasks": ("", "m.toml: task: the manifest lists no tasks"),
}


@pytest.mark.parametrize("case", sorted(BAD_MANIFESTS))
def test_bad_manifest_gets_one_line_and_status_2(tmp_path, capsys, case):
    text, message = BAD_MANIFESTS[case]
    file = _manifest(tmp_path, text)
    assert main(["batch", str(file), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("growpath: error: ") and message in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("args, message", [
    (["--workers", "0"], "--workers: must be an integer >= 1 (got 0)"),
    (["--retries", "-1"], "--retries: must be an integer >= 0 (got -1)"),
    (["--ray", "auto", "--ray-timeout", "0"], "--ray-timeout: must be a positive number of seconds (got 0.0)"),
])
def test_bad_command_line_gets_one_line_and_status_2(tmp_path, capsys, args, message):
    file = _manifest(tmp_path, GOOD_TASK)
    assert main(["batch", str(file), "--out", str(tmp_path / "out"), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "out").exists()


def test_missing_ray_names_the_extra(tmp_path):
    file = _manifest(tmp_path, GOOD_TASK)
    code = ("import sys; sys.modules['ray'] = None; from growpath.cli import main; "
            f"sys.exit(main(['batch', {str(file)!r}, '--out', {str(tmp_path / 'out')!r}, '--ray', 'auto']))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert run.stderr == "growpath: error: --ray: Ray is not installed (pip install growpath[ray])\n"
    assert not (tmp_path / "out").exists()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_ray_address_that_does_not_answer(tmp_path):
    pytest.importorskip("ray")
    file = _manifest(tmp_path, GOOD_TASK)
    port = _free_port()  # nothing listens there
    began = time.monotonic()
    run = run_cli([file, "--out", tmp_path / "out", "--ray", f"127.0.0.1:{port}", "--ray-timeout", 2])
    assert run.returncode == 2 and time.monotonic() - began < 20
    assert run.stderr == f"growpath: error: --ray: no Ray cluster answers at 127.0.0.1:{port} (waited 2 s)\n"
    assert not (tmp_path / "out").exists()


def test_a_port_that_answers_but_is_no_ray_cluster(tmp_path):
    """ray.init would retry for minutes: the bounded wait covers it too, Ray's own messages kept back."""
    pytest.importorskip("ray")
    file = _manifest(tmp_path, GOOD_TASK)
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(8)
        port = server.getsockname()[1]
        env = {**os.environ, "RAY_AUTH_TOKEN": secrets.token_hex(32)}  # past the token check, to the GCS connection
        run = run_cli([file, "--out", tmp_path / "out", "--ray", f"127.0.0.1:{port}", "--ray-timeout", 3], env=env)
    assert run.returncode == 2
    assert run.stderr == f"growpath: error: --ray: the Ray cluster at 127.0.0.1:{port} does not answer (waited 3 s for ray.init)\n"
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------------------------
# A real local Ray cluster


@pytest.fixture(scope="module")
def ray_cluster():
    """`ray start --head` with 2 CPUs on the loopback interface only (Ray's single-machine mode,
    RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0, keeps every server on 127.0.0.1), a token of its own,
    session files in a folder of its own; always `ray stop --force` at the end. Yields
    (address, environment for the driver)."""
    pytest.importorskip("ray")
    ray_bin = Path(sys.executable).parent / "ray"
    temp_dir = tempfile.mkdtemp(prefix="gp-ray-")
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0",
           "RAY_AUTH_TOKEN": secrets.token_hex(32)}
    port = _free_port()
    try:
        started = subprocess.run([str(ray_bin), "start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}", "--num-cpus=2",
                                  "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={temp_dir}"],
                                 capture_output=True, text=True, env=env, timeout=180)
        assert started.returncode == 0, started.stdout + started.stderr
        yield f"127.0.0.1:{port}", env
    finally:
        subprocess.run([str(ray_bin), "stop", "--force"], capture_output=True, env=env, timeout=120)
        shutil.rmtree(temp_dir, ignore_errors=True)


def test_ray_cluster_with_a_worker_killed_gives_the_local_pools_bits(ray_cluster, manifest, local_run, tmp_path):
    address, env = ray_cluster
    out = tmp_path / "out"
    process = subprocess.Popen(CLI + [str(manifest), "--out", str(out), "--ray", address], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=env)
    _wait_for_tasks(process, out, 3)
    # The Ray workers that ran a task are busy with the next ones: kill them.
    pids = {int(json.loads((out / "tasks" / i / "task.json").read_text())["worker"].rsplit(":", 1)[1]) for i in _task_files(out)}
    for pid in pids:
        os.kill(pid, signal.SIGKILL)
    stdout, stderr = process.communicate(timeout=240)
    assert process.returncode == 1, stderr
    assert "Traceback" not in stderr and "on ray (127.0.0.1" in stderr
    rows = summary(out)
    assert [r["id"] for r in rows] == [r["id"] for r in summary(local_run)]
    assert [r["status"] for r in rows] == [r["status"] for r in summary(local_run)]
    assert any(r["attempts"] == 2 for r in rows), rows  # the killed workers' tasks, run again
    assert all(r["attempts"] <= 2 for r in rows)
    assert_same_results(out, local_run, rows)
    assert {r["error"] for r in rows if r["id"] in BAD_IDS} == {r["error"] for r in summary(local_run) if r["id"] in BAD_IDS}


def test_ray_records_a_task_that_finds_no_path_and_goes_on(ray_cluster, tmp_path):
    address, env = ray_cluster
    manifest = write_failing_manifest(tmp_path / "in")
    out = tmp_path / "out"
    assert_failing_batch_saved(out, run_cli([manifest, "--out", out, "--ray", address], env=env))


def test_ray_ctrl_c_keeps_the_finished_tasks_and_resumes(ray_cluster, manifest, local_run, tmp_path):
    """Ctrl-C (SIGINT to the process group, as a terminal sends it) during a Ray batch: exit 130, one
    message, the finished tasks kept; --resume runs the rest (a force-cancel of the pending Ray tasks
    used to abort the driver in Ray 2.61)."""
    address, env = ray_cluster
    out = tmp_path / "out"
    process = subprocess.Popen(CLI + [str(manifest), "--out", str(out), "--ray", address], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=env, start_new_session=True,
                               preexec_fn=_terminal_ctrl_c)
    _wait_for_tasks(process, out, 4)
    os.killpg(process.pid, signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr and "StackTrace" not in stderr and "--resume" in stderr
    finished = _task_files(out)
    run = run_cli([manifest, "--out", out, "--ray", address, "--resume"], env=env)
    assert run.returncode == 1, run.stderr
    assert f"({len(finished)} done before, skipped)" in run.stdout
    assert_same_results(out, local_run, summary(out))
