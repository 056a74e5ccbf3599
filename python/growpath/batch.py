"""Many plans at once: ``growpath batch MANIFEST --out DIR``.

A manifest (TOML) lists tasks, each one global search (:func:`growpath.global_search`) of a
problem file as it is, or of a *template* problem file whose ``[motion.start]`` and
``[motion.goal]`` positions are replaced::

    [[task]]
    id = "paper"                       # required, unique; letters, digits, '.', '_', '-'
    problem = "park1997.toml"          # a problem file (relative to the manifest), or:
    [[task]]
    id = "pick-1"
    template = "cells/shelf.toml"      # a problem file whose start and goal positions are replaced
    start = [0.0, -0.3, 0.0]           # required with template (one entry per joint)
    goal = [0.9, -0.2, 0.1]            # required with template
    method = "paper"                   # optional, default the problem's optimizer.method

    task_table = "picks.csv"           # optional (a top-level key): more tasks, one per CSV row,
                                       # columns id, problem or template, start, goal, method;
                                       # start and goal as numbers separated by spaces

Paths are relative to the manifest (or the CSV file); the problem files' own relative paths (a
URDF, an SRDF) are relative to the problem file, as for ``growpath solve``. Unknown keys, missing
files, duplicate ids and malformed vectors stop the whole batch with one line naming the file,
field and value (exit status 2, nothing written). A task whose problem is invalid (bad file
contents, infeasible limits, a start the problem rejects) is recorded as failed with its
one-line error, and the others run on.

Executors: a local pool of worker processes (``--workers N``, default all cores; each worker
solves one task at a time on one thread), or a Ray cluster (``--ray auto`` or ``--ray ADDRESS``,
Ray tasks that receive the problem's text; Ray is imported only then; a cluster that does not
answer within ``--ray-timeout`` seconds, default 15, is one line and exit status 2). The problem file's text
and its folder are shipped to the workers, which parse and solve it, so a task gives the same
bits whichever executor runs it. A worker that dies (killed, out of memory) has its task retried
up to ``--retries`` times, then the task is recorded as failed. A task whose search finds no path
never stops the batch: it is recorded as "not_converged" with the reason (its results.json keeps
the search's best candidate and what it violates, growpath.violations); an unexpected error in a
task (any exception, a native panic) is recorded as "error" with its message; the other tasks run
and are saved either way.

Output folder ``DIR``:

    tasks/<id>/results.json            the search (growpath.results) plus "batch": task id and content hash
    tasks/<id>/best_trajectory.csv     if a path converged
    tasks/<id>/task.json               the task's summary row (written last)
    tasks/<id>/report.html, fig*, viewer.html   with --figures
    summary.json, summary.csv          one row per task: id, status ("ok", "not_converged",
                                       "failed": invalid input or the worker died, "error"), error
                                       (the reason), J_d, J_o, converged, certified clearance,
                                       wall time, worker, attempts, content hash
    report.html                        the table and histograms of J_d and of the wall times

Every file is written to a temporary name and renamed. ``--resume`` skips the tasks whose
``task.json`` and ``results.json`` hold the same content hash (of the resolved problem table, its
file's path, the method and the growpath version); a task that failed otherwise than by invalid
input (its worker died, an unexpected error) is run again. Ctrl-C stops the batch, keeps the finished tasks and writes the summary (the
others listed as failed, "interrupted"): ``--resume`` then finishes it.
"""

from __future__ import annotations

import base64
import csv
import dataclasses
import hashlib
import html
import io
import ipaddress
import json
import math
import multiprocessing
import multiprocessing.connection
import os
import re
import secrets
import signal
import socket
import sys
import tempfile
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from growpath._version import __version__
from growpath.problem import METHODS, ProblemError

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as _toml  # type: ignore[no-redef]

__all__ = ["ManifestError", "Task", "load_manifest", "solve_task", "run_batch", "LocalPool", "RayExecutor",
           "SUMMARY_FIELDS", "add_batch_arguments", "run_batch_command"]

EXIT_INPUT_ERROR = 2
EXIT_INTERRUPTED = 130

MANIFEST_KEYS = ("task", "task_table")
TASK_KEYS = ("id", "problem", "template", "start", "goal", "method")
_ID_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]*")

#: The columns of summary.csv (and the keys of each summary.json object).
SUMMARY_FIELDS = ("id", "status", "error", "J_d", "J_o", "converged", "best", "certified", "min_clearance_m",
                  "wall_time_s", "worker", "attempts", "content_hash")


class ManifestError(ProblemError):
    """An invalid manifest or command line: ``"{file}: {field}: {what} (got {value!r})"``, one line."""


# ---------------------------------------------------------------------------------------------
# The manifest


@dataclass(frozen=True)
class Task:
    """One task: the problem file's absolute path and text, the start and goal positions that
    replace the template's (None: a problem file as it is), the method (None: the problem's)."""

    id: str
    source: str
    text: str
    start: tuple[float, ...] | None = None
    goal: tuple[float, ...] | None = None
    method: str | None = None

    def payload(self, figures: bool = False, content_hash: str | None = None) -> dict:
        """What a worker receives: plain data, no file access needed but the problem's own
        relative resources (resolved against the folder of ``source``)."""
        return {**dataclasses.asdict(self), "figures": bool(figures),
                "content_hash": content_hash or self.content_hash}

    @property
    def content_hash(self) -> str:
        """SHA-256 of the resolved problem table (the template's with start and goal replaced),
        the problem file's path, the method and the growpath version."""
        try:
            resolved: Any = resolved_problem_table(dataclasses.asdict(self))
        except ProblemError:
            resolved = self.text  # invalid TOML: the task fails; hash its text
        key = {"problem": resolved, "source": self.source, "method": self.method, "growpath_version": __version__}
        return hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()


def _read_text(path: str, file: str, field: str, value: Any) -> str:
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read()
    except FileNotFoundError:
        raise ManifestError(file, field, "file not found", value) from None
    except IsADirectoryError:
        raise ManifestError(file, field, "is a folder, not a file", value) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ManifestError(file, field, f"cannot read the file: {getattr(exc, 'strerror', None) or exc}", value) from None


def _vector(value: Any, file: str, field: str) -> tuple[float, ...]:
    if not isinstance(value, list) or not value or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value):
        raise ManifestError(file, field, "must be a non-empty list of finite numbers (joint positions)", value)
    return tuple(float(x) for x in value)


def _task(entry: Any, file: str, field: str) -> Task:
    """One ``[[task]]`` table (or CSV row, as a dict) validated into a :class:`Task`."""
    if not isinstance(entry, dict):
        raise ManifestError(file, field, "must be a table", entry)
    for key in entry:
        if key not in TASK_KEYS:
            raise ManifestError(file, f"{field}.{key}", f"unknown key (known: {', '.join(TASK_KEYS)})", entry[key])
    task_id = entry.get("id")
    if not isinstance(task_id, str) or not _ID_PATTERN.fullmatch(task_id):
        raise ManifestError(file, f"{field}.id", "required: a name of letters, digits, '.', '_' and '-' (a folder name)", task_id)
    has_problem, has_template = "problem" in entry, "template" in entry
    if has_problem == has_template:
        raise ManifestError(file, field, "needs exactly one of the keys 'problem' and 'template'", task_id)
    kind = "problem" if has_problem else "template"
    relative = entry[kind]
    if not isinstance(relative, str) or not relative:
        raise ManifestError(file, f"{field}.{kind}", "must be the path of a problem file", relative)
    if has_problem and ("start" in entry or "goal" in entry):
        extra = "start" if "start" in entry else "goal"
        raise ManifestError(file, f"{field}.{extra}", "only with 'template' (a 'problem' file is solved as it is)", entry[extra])
    start = goal = None
    if has_template:
        for key in ("start", "goal"):
            if key not in entry:
                raise ManifestError(file, f"{field}.{key}", "required with 'template'", None)
        start, goal = _vector(entry["start"], file, f"{field}.start"), _vector(entry["goal"], file, f"{field}.goal")
    method = entry.get("method")
    if method is not None and method not in METHODS:
        raise ManifestError(file, f"{field}.method", f"must be one of {', '.join(METHODS)}", method)
    path = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(file)), relative))
    text = _read_text(path, file, f"{field}.{kind}", relative)
    return Task(task_id, path, text, start, goal, method)


def _csv_tasks(file: str, manifest: str) -> list[Task]:
    text = _read_text(file, manifest, "task_table", file)
    rows = list(csv.DictReader(io.StringIO(text)))
    tasks = []
    for n, row in enumerate(rows):
        field = f"row {n + 2}"  # the header is line 1
        if None in row:
            raise ManifestError(file, field, "has more cells than the header", row[None])
        entry = {}
        for key, cell in row.items():
            cell = (cell or "").strip()
            if not cell:
                continue
            if key in ("start", "goal"):
                try:
                    entry[key] = [float(x) for x in cell.replace(",", " ").split()]
                except ValueError:
                    raise ManifestError(file, f"{field}.{key}", "must be numbers separated by spaces", cell) from None
            else:
                entry[key] = cell
        tasks.append(_task(entry, file, field))
    return tasks


def load_manifest(path: str | os.PathLike[str]) -> list[Task]:
    """Reads and validates a manifest; every problem is a :class:`ManifestError` (one line)."""
    file = os.fspath(path)
    text = _read_text(file, file, "<file>", file)
    try:
        data = _toml.loads(text)
    except _toml.TOMLDecodeError as exc:
        raise ManifestError(file, "<file>", f"invalid TOML: {exc}", None) from None
    for key in data:
        if key not in MANIFEST_KEYS:
            raise ManifestError(file, key, f"unknown key (known: {', '.join(MANIFEST_KEYS)})", data[key])
    entries = data.get("task", [])
    if not isinstance(entries, list):
        raise ManifestError(file, "task", "must be an array of tables ([[task]])", entries)
    tasks = [_task(entry, file, f"task[{i}]") for i, entry in enumerate(entries)]
    if "task_table" in data:
        table = data["task_table"]
        if not isinstance(table, str):
            raise ManifestError(file, "task_table", "must be the path of a CSV file", table)
        tasks += _csv_tasks(os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(file)), table)), file)
    if not tasks:
        raise ManifestError(file, "task", "the manifest lists no tasks", None)
    seen: dict[str, int] = {}
    for i, task in enumerate(tasks):
        if task.id in seen:
            raise ManifestError(file, f"task[{i}].id", f"duplicate task id (also task[{seen[task.id]}])", task.id)
        seen[task.id] = i
    return tasks


# ---------------------------------------------------------------------------------------------
# One task (runs in a worker)


def resolved_problem_table(payload: dict) -> dict:
    """The task's problem table: its TOML text parsed, with a template's start and goal
    positions replaced (before validation, so that validation checks them)."""
    try:
        data = _toml.loads(payload["text"])
    except _toml.TOMLDecodeError as exc:
        raise ProblemError(payload["source"], "<file>", f"invalid TOML: {exc}", None) from None
    for key in ("start", "goal"):
        if payload.get(key) is not None:
            motion = data.setdefault("motion", {})
            state = motion.setdefault(key, {}) if isinstance(motion, dict) else None
            if isinstance(state, dict):
                state["position"] = list(payload[key])
    return data


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _figure_files(data: dict) -> dict[str, bytes]:
    """The figures, viewer.html and report.html of a results dict, as {file name: bytes}."""
    from growpath.report import write_all

    with tempfile.TemporaryDirectory(prefix="growpath-figures-") as folder:
        write_all(data, folder)
        return {p.name: p.read_bytes() for p in sorted(Path(folder).iterdir()) if p.is_file()}


def _summary_of(search) -> dict:
    """The summary cells of a search: status ("ok", or "not_converged" with the reason), J_d,
    J_o, converged, best (the best path, or the failed search's best candidate), certificate."""
    from growpath.results import failed_label
    from growpath.violations import violation_text

    index = search.best_index if search.best is not None else search.least_violating
    if index is None:  # no candidate solved in full (a time budget spent on the screening)
        return {"status": "not_converged", "error": failed_label(search), "J_d": None, "J_o": None, "converged": False,
                "best": None, "certified": None, "min_clearance_m": None}
    path = search.paths[index]
    certificate = path.certificate or {}
    certified = bool(certificate.get("certified")) if certificate.get("pairs") else None
    reason = ""
    if search.best is None:
        worst = f"; worst: {violation_text(path.violations[0])}" if path.violations else ""
        reason = _one_line(f"{failed_label(search)}{worst}; {path.message}")
    return {"status": "ok" if search.best is not None else "not_converged", "error": reason,
            "J_d": path.J_d, "J_o": path.J_o, "converged": bool(path.converged), "best": path.label,
            "certified": certified, "min_clearance_m": certificate.get("min_clearance") if certified else None}


def solve_task(payload: dict) -> dict:
    """Solves one task (a :meth:`Task.payload`) on one thread: {"record": summary cells,
    "results": the text of results.json (with "batch": id and content hash) or None, "csv": best
    trajectory CSV or None, "figures": {name: bytes}}. The files' text is made here, in the
    worker, so that the parent only writes it. An invalid problem, or any error of the solve,
    gives a failed record with its one-line error."""
    from growpath.planner import global_search
    from growpath.problem import problem_from_dict
    from growpath.results import search_to_dict, trajectory_csv

    began = time.perf_counter()
    record = {"id": payload["id"], "worker": worker_name()}
    results = trajectory = None
    figures: dict[str, bytes] = {}
    try:
        problem = problem_from_dict(resolved_problem_table(payload), source=payload["source"])
        search = global_search(problem, method=payload.get("method"), threads=1)
        data = search_to_dict(search)
        data["batch"] = {"id": payload["id"], "content_hash": payload.get("content_hash")}
        results = json.dumps(data, indent=1)
        trajectory = trajectory_csv(search.best) if search.best is not None else None
        record.update(_summary_of(search))
        if payload.get("figures"):
            figures = _figure_files(data)
    except ProblemError as exc:
        record.update(status="failed", error=_one_line(exc), cause="input")
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as exc:  # noqa: BLE001 - an unexpected error (a native panic too) is recorded, the batch runs on
        results = trajectory = None
        figures = {}
        record.update(status="error", error=_one_line(f"{type(exc).__name__}: {exc}"), cause="error")
    record["wall_time_s"] = time.perf_counter() - began
    return {"record": record, "results": results, "csv": trajectory, "figures": figures}


def _died(payload: dict, what: str, attempts: int) -> dict:
    """The outcome of a task whose worker died on every attempt."""
    record = {"id": payload["id"], "status": "failed", "cause": "worker", "worker": "", "wall_time_s": None,
              "error": f"the worker died on each of {attempts} attempts ({what})"}
    return {"record": record, "results": None, "csv": None, "figures": {}}


# ---------------------------------------------------------------------------------------------
# Executors: run(payloads, retries, done) calls done(outcome) as each task finishes, with
# outcome["record"]["attempts"] set.


def _worker_loop(connection) -> None:
    """A pool worker: solves the payloads it receives until it receives None. Ctrl-C is the
    parent's to handle (it stops the workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            payload = connection.recv()
        except EOFError:
            return
        if payload is None:
            return
        connection.send(solve_task(payload))


def _exit_text(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


class LocalPool:
    """Worker processes on this machine (started by 'spawn': a fresh interpreter each, no
    inherited state), one task each at a time. The pool knows which task each worker runs, so a
    worker that dies costs an attempt of that task only; a new worker takes its place. Workers
    start with the first run (or :meth:`start`), serve later runs too, and stop with
    :meth:`close` (or at the end of a ``with`` block); after Ctrl-C the pool is closed."""

    name = "local pool"

    def __init__(self, workers: int | None = None):
        self.workers = workers or os.cpu_count() or 1
        self._context = multiprocessing.get_context("spawn")
        self._idle: list = []  # (process, connection) waiting for a payload

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _spawn(self):
        parent, child = self._context.Pipe()
        process = self._context.Process(target=_worker_loop, args=(child,), daemon=True, name="growpath-batch-worker")
        process.start()
        child.close()
        return process, parent

    def start(self, count: int | None = None) -> None:
        """Starts workers up to ``count`` (default: the pool's size)."""
        count = self.workers if count is None else min(count, self.workers)
        while len(self._idle) < count:
            self._idle.append(self._spawn())

    #: Payloads sent to each worker at once (it receives the next one while it solves, so that it
    #: does not wait for the parent to write the last one's files and send it another).
    AHEAD = 2

    def run(self, payloads: Sequence[dict], retries: int, done: Callable[[dict], None]) -> None:
        queue = deque(payloads)
        attempts: dict[str, int] = {}
        self.start(len(queue))
        workers = {connection: (process, deque()) for process, connection in self._idle}  # the payloads sent, in order
        self._idle = []
        try:
            while queue or any(sent for _, sent in workers.values()):
                for connection, (process, sent) in workers.items():
                    # Ahead only while there are more tasks than workers: at the end, each to a worker with none.
                    while queue and len(sent) < (self.AHEAD if len(queue) > len(workers) else 1):
                        payload = queue.popleft()
                        attempts[payload["id"]] = attempts.get(payload["id"], 0) + 1
                        sent.append(payload)
                        try:
                            connection.send(payload)
                        except OSError:
                            break  # the worker has just died: its sentinel says so below
                busy = {c: w for c, w in workers.items() if w[1]}
                sentinels = {process.sentinel: connection for connection, (process, _) in busy.items()}
                for ready in multiprocessing.connection.wait([*busy, *sentinels]):
                    connection = sentinels.get(ready, ready)
                    if connection not in workers:
                        continue  # its exit was handled with its connection
                    process, sent = workers[connection]
                    outcome = None
                    if connection.poll():
                        try:
                            outcome = connection.recv()
                        except (EOFError, OSError):
                            outcome = None
                    if outcome is not None:
                        payload = sent.popleft()
                        outcome["record"]["attempts"] = attempts[payload["id"]]
                        done(outcome)
                        continue
                    if process.is_alive():
                        continue  # a result still on its way
                    # The worker died while solving the first payload sent; the others go back.
                    del workers[connection]
                    process.join()
                    connection.close()
                    payload, waiting = sent[0], list(sent)[1:]
                    for other in reversed(waiting):
                        attempts[other["id"]] -= 1
                        queue.appendleft(other)
                    n = attempts[payload["id"]]
                    if n <= retries:
                        queue.appendleft(payload)
                    else:
                        outcome = _died(payload, _exit_text(process.exitcode), n)
                        outcome["record"]["attempts"] = n
                        done(outcome)
                    if queue:
                        replacement, link = self._spawn()
                        workers[link] = (replacement, deque())
        except BaseException:
            for process, sent in workers.values():
                if sent:
                    process.kill()  # interrupted: its task is not finished
                    process.join()
            self._idle = [(process, c) for c, (process, sent) in workers.items() if not sent and process.is_alive()]
            self.close()
            raise
        self._idle = [(process, c) for c, (process, _) in workers.items()]

    def close(self) -> None:
        """Stops the idle workers (each finishes nothing: it has no task)."""
        idle, self._idle = self._idle, []
        for _, connection in idle:
            try:
                connection.send(None)
            except OSError:
                pass
        for process, connection in idle:
            process.join(timeout=5)
            if process.is_alive():
                process.kill()
                process.join()
            connection.close()


class RayUnavailable(ValueError):
    """Ray is not installed, or the cluster does not answer (one line)."""


#: How long (s) a Ray address may take to accept a connection, and ``ray.init`` to finish then
#: (a port that answers but is no Ray cluster makes Ray retry for minutes); ``--ray-timeout``.
RAY_CONNECT_TIMEOUT_S = 15.0


def _address_answers(address: str, timeout: float) -> bool:
    """Whether ``host:port`` (optionally ``ray://host:port``) accepts a TCP connection within ``timeout`` s."""
    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise RayUnavailable(f"--ray: not an address of the form HOST:PORT or 'auto' (got {address!r})")
    deadline = time.monotonic() + timeout
    while True:
        try:
            with socket.create_connection((host, int(port)), timeout=min(1.0, timeout)):
                return True
        except OSError:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.25)


def _is_loopback(address: str) -> bool:
    host = address.split("://", 1)[-1].rpartition(":")[0].strip("[]")
    try:
        return host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _connect(ray, where: dict, address: str | None, timeout: float) -> None:
    """``ray.init(**where)`` within ``timeout`` s, Ray's own messages on stderr kept back meanwhile
    (the C++ core writes its retries there). Raises :class:`RayUnavailable`; ``hung`` is set on it if
    the attempt is still running (it cannot be stopped: the caller should exit)."""
    import logging
    import threading

    outcome: dict = {}

    def init():
        try:
            ray.init(**where, logging_level=logging.ERROR, log_to_driver=False, configure_logging=True)
            outcome["ok"] = True
        except BaseException as exc:  # noqa: BLE001 - ConnectionError, RuntimeError, ... from Ray
            outcome["error"] = exc

    sys.stderr.flush()
    saved, quiet = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    os.dup2(quiet, 2)
    try:
        thread = threading.Thread(target=init, name="growpath-ray-connect", daemon=True)
        thread.start()
        thread.join(timeout)
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(quiet)
    if "error" in outcome:
        raise RayUnavailable(f"--ray: cannot connect to the Ray cluster at {address}: {_one_line(outcome['error'])}")
    if "ok" not in outcome:
        error = RayUnavailable(f"--ray: the Ray cluster at {address} does not answer (waited {timeout:g} s for ray.init)")
        error.hung = True
        raise error


class RayExecutor:
    """Ray tasks on a running cluster (``address``: "auto" or HOST:PORT of its head node), one CPU
    each, with the problem's text in the task's arguments. The executor retries a task whose
    worker died itself (Ray's own retries are off), so that attempts are counted the same way as
    in the local pool. growpath must be installed where the cluster's workers run."""

    name = "ray"

    def __init__(self, address: str | None, timeout: float = RAY_CONNECT_TIMEOUT_S, num_cpus: int | None = None):
        """``address`` None starts a local Ray instance of ``num_cpus`` CPUs in this process
        (benchmarks), on the loopback interface only, with a token of its own."""
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        if address is not None and _is_loopback(address):
            # A cluster on this machine's loopback interface: keep Ray from replacing 127.0.0.1 by
            # the machine's address (which such a cluster does not listen on).
            os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
        if address is None:
            os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")  # Ray's single-machine mode: 127.0.0.1
            os.environ.setdefault("RAY_AUTH_TOKEN", secrets.token_hex(32))
        try:
            import ray
        except ImportError:
            raise RayUnavailable("--ray: Ray is not installed (pip install growpath[ray])") from None
        self.ray = ray
        self.address = address
        if address not in (None, "auto") and not _address_answers(address, timeout):
            raise RayUnavailable(f"--ray: no Ray cluster answers at {address} (waited {timeout:g} s)")
        if address is None:
            # In this thread: Ray's servers die with the thread that started them (PR_SET_PDEATHSIG).
            import logging

            ray.init(num_cpus=num_cpus, include_dashboard=False, logging_level=logging.ERROR, log_to_driver=False)
        else:
            _connect(ray, dict(address=address), address, timeout)
        address = address or "local"
        self.name = f"ray ({address}, {int(ray.cluster_resources().get('CPU', 0))} CPUs)"
        self._solve = ray.remote(num_cpus=1, max_retries=0)(solve_task)

    def run(self, payloads: Sequence[dict], retries: int, done: Callable[[dict], None]) -> None:
        ray = self.ray
        attempts: dict[str, int] = {}
        pending: dict = {}

        def submit(payload):
            attempts[payload["id"]] = attempts.get(payload["id"], 0) + 1
            pending[self._solve.remote(payload)] = payload

        for payload in payloads:
            submit(payload)
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                payload = pending.pop(ready[0])
                try:
                    outcome = ray.get(ready[0])
                except ray.exceptions.RayTaskError as exc:  # outside solve_task's own error handling
                    outcome = {"record": {"id": payload["id"], "status": "error", "cause": "error", "worker": "",
                                          "wall_time_s": None, "error": _one_line(exc).split(" Traceback")[0]},
                               "results": None, "csv": None, "figures": {}}
                except ray.exceptions.RayError as exc:  # the worker or its node died
                    if attempts[payload["id"]] <= retries:
                        submit(payload)
                        continue
                    outcome = _died(payload, type(exc).__name__, attempts[payload["id"]])
                outcome["record"]["attempts"] = attempts[payload["id"]]
                done(outcome)
        finally:
            # Unfinished tasks die with this driver (their owner) at close(). No ray.cancel(force=True):
            # racing a task that just finished, it aborts the driver in Ray 2.61 ("Tried to complete
            # task that was not pending").
            pending.clear()

    def close(self) -> None:
        self.ray.shutdown()


# ---------------------------------------------------------------------------------------------
# Output


def _write_atomically(target: Path, content: str | bytes) -> None:
    temporary = target.with_name(f".{target.name}.partial")
    if isinstance(content, bytes):
        temporary.write_bytes(content)
    else:
        temporary.write_text(content, encoding="utf-8")
    os.replace(temporary, target)


def task_folder(out: Path, task_id: str) -> Path:
    return out / "tasks" / task_id


def write_outcome(out: Path, outcome: dict, content_hash: str) -> dict:
    """Writes one task's files (results.json with its content hash, the CSV, figures; task.json
    last) and returns its summary row."""
    record = {**outcome["record"], "content_hash": content_hash}
    folder = task_folder(out, record["id"])
    folder.mkdir(parents=True, exist_ok=True)
    if outcome["results"] is not None:
        _write_atomically(folder / "results.json", outcome["results"])
    else:
        (folder / "results.json").unlink(missing_ok=True)  # of an earlier run of other content
    if outcome["csv"] is not None:
        _write_atomically(folder / "best_trajectory.csv", outcome["csv"])
    else:
        (folder / "best_trajectory.csv").unlink(missing_ok=True)
    for name, content in outcome["figures"].items():
        _write_atomically(folder / name, content)
    _write_atomically(folder / "task.json", json.dumps(record, indent=1))
    return record


def finished_record(out: Path, task: Task, content_hash: str) -> dict | None:
    """The summary row of an earlier run of this task with the same content, or None if it must
    run (no output, other content, its worker died, or it failed otherwise than by invalid input)."""
    folder = task_folder(out, task.id)
    try:
        record = json.loads((folder / "task.json").read_text())
        if record.get("content_hash") != content_hash or record.get("cause") in ("worker", "error"):
            return None
        if record["status"] not in ("failed", "error"):
            results = json.loads((folder / "results.json").read_text())
            if results.get("batch", {}).get("content_hash") != content_hash:
                return None
        return record
    except (OSError, ValueError, KeyError, AttributeError):
        return None


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def summary_rows(records: Iterable[dict]) -> list[dict]:
    return [{field: record.get(field) for field in SUMMARY_FIELDS} for record in records]


def write_summary(out: Path, rows: list[dict], about: dict) -> dict[str, Path]:
    """summary.json, summary.csv and report.html."""
    written = {"json": out / "summary.json", "csv": out / "summary.csv", "report": out / "report.html"}
    _write_atomically(written["json"], json.dumps(rows, indent=1))
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(SUMMARY_FIELDS)
    for row in rows:
        writer.writerow([_cell(row[f]) for f in SUMMARY_FIELDS])
    _write_atomically(written["csv"], text.getvalue())
    _write_atomically(written["report"], report_html(rows, about, out))
    return written


def _histograms_png(rows: list[dict]) -> str | None:
    """Histograms of J_d (tasks solved) and of the wall times, as a base64 PNG (None without matplotlib)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.figure import Figure
    except ImportError:
        return None
    figure = Figure(figsize=(10, 3.6), dpi=100)
    left, right = figure.subplots(1, 2)
    j_d = [r["J_d"] for r in rows if r["status"] == "ok" and r["J_d"] is not None]
    times = [r["wall_time_s"] for r in rows if r["wall_time_s"] is not None]
    for axes, values, what, colour in ((left, j_d, "J_d of the best path", "tab:blue"), (right, times, "wall time per task (s)", "tab:orange")):
        if values:
            axes.hist(values, bins=min(30, max(5, len(values) // 2)), color=colour, edgecolor="white")
        axes.set_xlabel(what)
        axes.set_ylabel("tasks")
        axes.set_title(f"{what}: {len(values)} tasks", fontsize=10)
    figure.subplots_adjust(left=0.07, right=0.98, bottom=0.15, top=0.9, wspace=0.25)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return base64.b64encode(buffer.getvalue()).decode()


_STYLE = """
body { font: 14px/1.45 system-ui, sans-serif; color: #222; max-width: 1300px; margin: 20px auto; padding: 0 16px; }
h1 { font-size: 22px; } table { border-collapse: collapse; margin: 8px 0; }
td, th { border: 1px solid #ccc; padding: 3px 8px; text-align: right; font-variant-numeric: tabular-nums; }
th { background: #f0f0f0; } td.l { text-align: left; } tr.failed td { background: #fff0f0; }
tr.not_converged td { background: #fffbe8; } tr.error td { background: #ffe0e0; } img { max-width: 100%; border: 1px solid #ddd; }
"""


#: The statuses of a task: a path found, none found (the search failed: its best candidate kept),
#: invalid input or a worker that died, an unexpected error.
STATUSES = ("ok", "not_converged", "failed", "error")


def status_counts(rows: list[dict]) -> dict[str, int]:
    return {s: sum(r["status"] == s for r in rows) for s in STATUSES}


def counts_text(counts: dict[str, int]) -> str:
    """E.g. "18 ok, 1 not converged, 2 failed, 0 errors"."""
    return (f"{counts['ok']} ok, {counts['not_converged']} not converged, {counts['failed']} failed, "
            f"{counts['error']} error{'' if counts['error'] == 1 else 's'}")


def _number(value, digits=6) -> str:
    return "" if value is None else f"{value:.{digits}g}"


def report_html(rows: list[dict], about: dict, out: Path | None = None) -> str:
    """The batch report: counts, the histograms of J_d and of the wall times, one table row per task."""
    e = lambda x: html.escape(str(x))  # noqa: E731
    counts = status_counts(rows)
    parts = [f"<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>growpath batch</title><style>{_STYLE}</style></head><body>",
             f"<h1>growpath batch: {len(rows)} tasks</h1>",
             f"<p>{counts_text(counts)}; "
             f"{e(about.get('executor', ''))}; {about.get('wall_time_s', 0.0):.1f} s wall; growpath {e(__version__)}.</p>"]
    png = _histograms_png(rows)
    if png:
        parts.append(f'<p><img alt="histograms of J_d and of the wall times" src="data:image/png;base64,{png}"></p>')
    parts.append("<table><tr><th>id</th><th>status</th><th>J<sub>d</sub></th><th>J<sub>o</sub></th><th>converged</th><th>best path</th>"
                 "<th>certified clearance (mm)</th><th>wall (s)</th><th>worker</th><th>attempts</th><th>error</th></tr>")
    for r in rows:
        link = e(r["id"])
        if out is not None and (task_folder(out, r["id"]) / "report.html").exists():
            link = f'<a href="tasks/{e(r["id"])}/report.html">{link}</a>'
        clearance = "" if r["min_clearance_m"] is None else f"{1000 * r['min_clearance_m']:.3f}"
        if r["certified"] is False:
            clearance = "NOT certified"
        converged = "" if r["converged"] is None else ("yes" if r["converged"] else "NO")
        parts.append(f'<tr class="{e(r["status"])}"><td class="l">{link}</td><td class="l">{e(r["status"])}</td><td>{_number(r["J_d"])}</td>'
                     f'<td>{_number(r["J_o"], 3)}</td><td>{converged}</td><td class="l">{e(r["best"] or "")}</td><td>{clearance}</td>'
                     f'<td>{_number(r["wall_time_s"], 3)}</td><td class="l">{e(r["worker"] or "")}</td><td>{e(r["attempts"] or "")}</td>'
                     f'<td class="l">{e(r["error"] or "")}</td></tr>')
    parts.append("</table></body></html>")
    return "\n".join(parts)


class BatchProgress:
    """One line on stderr: a bar, tasks done and failed, elapsed time and ETA."""

    def __init__(self, total: int, skipped: int, stream=sys.stderr):
        self.total, self.skipped, self.stream = total, skipped, stream
        self.done = self.failed = 0
        self.began = time.perf_counter()
        self.interactive = hasattr(stream, "isatty") and stream.isatty()

    def begin(self, total: int, skipped: int) -> None:
        self.total, self.skipped = total, skipped
        self.began = time.perf_counter()

    def __call__(self, record: dict) -> None:
        self.done += 1
        self.failed += record["status"] in ("failed", "error")
        elapsed = time.perf_counter() - self.began
        left = self.total - self.done
        eta = elapsed / self.done * left
        width = 20
        filled = width * self.done // max(self.total, 1)
        text = (f"[{'#' * filled}{'-' * (width - filled)}] {self.done}/{self.total} done, {self.failed} failed"
                + (f", {self.skipped} skipped (resume)" if self.skipped else "")
                + f", {elapsed:.1f} s, ETA {eta:.1f} s: {record['id']} {record['status']}")
        self.stream.write(("\r\033[K" + text) if self.interactive else text + "\n")
        self.stream.flush()

    def finish(self) -> None:
        if self.interactive:
            self.stream.write("\n")
            self.stream.flush()


@dataclass
class BatchResult:
    rows: list[dict]
    written: dict[str, Path]
    ran: list[str]
    skipped: list[str]
    interrupted: bool
    wall_time_s: float


def run_batch(tasks: Sequence[Task], out: str | os.PathLike[str], executor, retries: int = 2, resume: bool = False,
              figures: bool = False, progress: Callable[[dict], None] | None = None, summary: bool = True) -> BatchResult:
    """Runs the tasks not already done (with ``resume``) on ``executor`` (a :class:`LocalPool` or
    :class:`RayExecutor`), writing each task's files as it finishes and (``summary``) the summary
    and report at the end, also after Ctrl-C (KeyboardInterrupt: the unfinished tasks are listed
    as failed, "interrupted", and :class:`BatchInterrupted` is raised)."""
    out = Path(out)
    began = time.perf_counter()
    hashes = {t.id: t.content_hash for t in tasks}
    records: dict[str, dict] = {}
    skipped = []
    if resume:
        for t in tasks:
            record = finished_record(out, t, hashes[t.id])
            if record is not None:
                records[t.id] = record
                skipped.append(t.id)
    todo = [t for t in tasks if t.id not in records]
    if hasattr(progress, "begin"):
        progress.begin(len(todo), len(skipped))
    out.mkdir(parents=True, exist_ok=True)
    ran = []

    def done(outcome: dict) -> None:
        record = write_outcome(out, outcome, hashes[outcome["record"]["id"]])
        records[record["id"]] = record
        ran.append(record["id"])
        if progress is not None:
            progress(record)

    interrupted = False
    try:
        if todo:
            executor.run([t.payload(figures, hashes[t.id]) for t in todo], retries, done)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        rows = summary_rows(records.get(t.id) or {"id": t.id, "status": "failed", "error": "interrupted: not run (run again with --resume)",
                                                   "attempts": 0, "content_hash": hashes[t.id]} for t in tasks)
        wall = time.perf_counter() - began
        written = write_summary(out, rows, {"executor": executor.name, "wall_time_s": wall}) if summary else {}
    result = BatchResult(rows, written, ran, skipped, interrupted, wall)
    if interrupted:
        raise BatchInterrupted(result)
    return result


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C during a batch; ``result`` has what was finished (and written)."""

    def __init__(self, result: BatchResult):
        super().__init__("interrupted")
        self.result = result


# ---------------------------------------------------------------------------------------------
# The command


def add_batch_arguments(parser) -> None:
    parser.add_argument("manifest", help="manifest (TOML): [[task]] tables with id and problem, or template, start and goal")
    parser.add_argument("--out", required=True, help="output folder: tasks/<id>/, summary.json, summary.csv, report.html")
    parser.add_argument("--workers", type=int, help="worker processes of the local pool (default: all cores)")
    parser.add_argument("--ray", metavar="ADDRESS", help="run on a Ray cluster: 'auto' or HOST:PORT of its head node (needs growpath[ray])")
    parser.add_argument("--ray-timeout", type=float, default=RAY_CONNECT_TIMEOUT_S, metavar="S",
                        help=f"how long the Ray cluster may take to answer (default {RAY_CONNECT_TIMEOUT_S:g} s)")
    parser.add_argument("--retries", type=int, default=2, help="attempts after a worker died, per task (default 2)")
    parser.add_argument("--resume", action="store_true", help="skip the tasks already done with the same problem content")
    parser.add_argument("--figures", action="store_true", help="also the figures, viewer.html and report.html of every task")
    from growpath.progress import add_progress_arguments

    add_progress_arguments(parser)


def _fail(text) -> int:
    print(f"growpath: error: {_one_line(text)}", file=sys.stderr)
    return EXIT_INPUT_ERROR


def run_batch_command(args) -> int:
    """``growpath batch``: 0 if every task is ok, 1 if one did not converge, failed or raised, 2
    for bad input (nothing written), 130 after Ctrl-C (finished tasks kept; --resume goes on)."""
    try:
        if args.workers is not None and args.workers < 1:
            raise ManifestError("<command line>", "--workers", "must be an integer >= 1", args.workers)
        if args.workers is not None and args.ray is not None:
            raise ManifestError("<command line>", "--workers", "is for the local pool; Ray uses the cluster's CPUs", args.workers)
        if not args.ray_timeout > 0:
            raise ManifestError("<command line>", "--ray-timeout", "must be a positive number of seconds", args.ray_timeout)
        if args.retries < 0:
            raise ManifestError("<command line>", "--retries", "must be an integer >= 0", args.retries)
        if Path(args.out).exists() and not Path(args.out).is_dir():
            raise ManifestError("<command line>", "--out", "exists and is not a folder", args.out)
        tasks = load_manifest(args.manifest)
    except ProblemError as error:
        return _fail(error)
    try:
        executor = LocalPool(args.workers) if args.ray is None else RayExecutor(args.ray, timeout=args.ray_timeout)
    except RayUnavailable as error:
        status = _fail(error)
        if getattr(error, "hung", False):
            sys.stderr.flush()
            os._exit(status)  # ray.init is still trying in a thread that nothing can stop
        return status
    from growpath.progress import Progress, TaskProgress, progress_mode

    events = Progress(progress_mode(args))
    progress = {"text": BatchProgress(len(tasks), 0), "quiet": None, "json": TaskProgress(events)}[events.mode]
    where = executor.name if args.ray else f"a local pool of {executor.workers} workers"
    events.event("batch", f"batch: {len(tasks)} tasks on {where}", tasks=len(tasks), executor=where)
    try:
        result = run_batch(tasks, args.out, executor, retries=args.retries, resume=args.resume, figures=args.figures,
                           progress=progress)
    except BatchInterrupted as stop:
        if progress is not None:
            progress.finish()
        print(f"interrupted: {len(stop.result.ran)} tasks finished in this run; the summary lists the others as failed; "
              f"run again with --resume to finish", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        executor.close()
    if progress is not None:
        progress.finish()
    counts = status_counts(result.rows)
    status = 0 if counts["ok"] == len(result.rows) else 1
    written = [str(p) for p in result.written.values()]
    events.outputs(written)
    if events.mode == "json":
        events.event("answer", "", exit_status=status, counts=dict(counts), tasks=len(result.rows), skipped=len(result.skipped),
                     wall_time_s=round(result.wall_time_s, 3), outputs=written)
    else:
        print(f"{len(result.rows)} tasks: {counts_text(counts)}"
              + (f" ({len(result.skipped)} done before, skipped)" if result.skipped else "") + f"; {result.wall_time_s:.1f} s")
        print("wrote " + ", ".join(written))
    return status
