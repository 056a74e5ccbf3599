"""The progress of ``growpath solve`` / ``demo`` / ``batch``: one line per phase, in the user's
words, with the time since the command began.

The phases, in order: the robot loaded (its name, joints, collision bodies, checked pairs), the
candidates (automatic search: how many were screened and converged; seeded search: the
problem's combinations), the local solves (n of N, the best J_d so far; on a terminal one line
that updates in place), the certificate of the best path (held or not, the worst clearance in mm
at its instant and pair), the outputs written (their paths), and the answer.

Three modes (:class:`Progress`): ``"text"`` writes the lines on stderr (stdout keeps the table,
the answer); ``"quiet"`` writes nothing (errors still go to stderr, the table still to stdout:
``--quiet`` silences the progress, not the answer); ``"json"`` writes one JSON object per event
on stdout (``{"event": ..., "elapsed_s": ..., ...}``), the last one ``"answer"``, and nothing else
there. The progress only watches: the search's callback (``on_event``) reads each solve's result
after it is computed, so the answer is the same, bit for bit, with or without it.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time
from typing import Any

__all__ = ["MODES", "Progress", "SearchProgress", "TaskProgress", "add_progress_arguments", "progress_mode", "certificate_summary", "robot_summary"]

#: The modes of :class:`Progress`.
MODES = ("text", "quiet", "json")
#: The phase of the automatic search's screening solves (every other phase is a full local solve,
#: but "restart screening", which is neither counted nor shown).
SCREENING = "screening"


def _mm(metres) -> float | None:
    return None if metres is None or not math.isfinite(float(metres)) else round(1e3 * float(metres), 3)


def robot_summary(problem) -> dict:
    """The loaded robot: name, file (URDF, or None for a built-in one), joints, collision bodies,
    checked body pairs (obstacle and self pairs, growpath.problem.collisions)."""
    from growpath.planner import body_pair_count, robot_model

    robot = robot_model(problem)
    if problem.urdf is not None:
        arm = problem.urdf.load()
        name, file, joints = arm.name, arm.file, list(arm.joint_names)
    else:
        name, file, joints = problem.robot, None, [f"joint {i + 1}" for i in range(problem.dof)]
    bodies = sum(len(b) for b in robot.link_bodies())
    return {"name": name, "file": file, "joints": joints, "bodies": bodies, "obstacles": len(problem.obstacles),
            "pairs": body_pair_count(problem, robot)}


def certificate_summary(path) -> dict | None:
    """A path's certificate in the user's units: held (every part), the worst obstacle clearance
    (mm, a lower bound over [0, T]) with its instant (s) and pair (URDF link / obstacle), and the
    parts that did not hold; None for a path without a certificate."""
    cert = path.certificate
    if cert is None:
        return None
    parts = cert.get("parts") or []
    obstacle = next((p for p in parts if p["part"] == "obstacle pairs"), None)
    summary = {"path": path.label, "held": bool(cert.get("certified")) and all(p["held"] for p in parts),
               "worst_clearance_mm": _mm(cert.get("min_clearance")), "instant_s": None, "where": None,
               "failed_parts": [p["part"] for p in parts if not p["held"]]}
    if obstacle is not None:
        summary.update(worst_clearance_mm=_mm(obstacle["worst"]), instant_s=obstacle["instant"], where=obstacle["where"])
    return summary


def add_progress_arguments(parser) -> None:
    """``--quiet`` and ``--json`` (growpath.progress) of solve, demo and batch."""
    voice = parser.add_mutually_exclusive_group()
    voice.add_argument("--quiet", action="store_true", help="no progress lines on stderr (errors and the result table still shown)")
    voice.add_argument("--json", action="store_true", help="JSON lines on stdout, one per phase and a last one with the answer; nothing else there")


def progress_mode(args) -> str:
    """The progress mode of the command line's ``--quiet`` / ``--json``."""
    return "json" if getattr(args, "json", False) else "quiet" if getattr(args, "quiet", False) else "text"


class Progress:
    """The phase lines of one command (module docstring): ``mode`` is one of :data:`MODES`."""

    def __init__(self, mode: str = "text", stream=None, out=None):
        if mode not in MODES:
            raise ValueError(f"progress mode must be one of {MODES}, got {mode!r}")
        self.mode = mode
        self.stream = sys.stderr if stream is None else stream
        self.out = sys.stdout if out is None else out
        self.began = time.perf_counter()
        self.lock = threading.Lock()
        self.interactive = mode == "text" and self.stream.isatty()
        self._transient = False

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.began

    def event(self, kind: str, text: str, **fields: Any) -> None:
        """One phase: ``text`` on stderr (text mode), or the fields as a JSON line (json mode)."""
        with self.lock:
            if self.mode == "json":
                record = _finite({"event": kind, "elapsed_s": round(self.elapsed, 3), **fields})
                self.out.write(json.dumps(record, allow_nan=False, default=_plain) + "\n")
                self.out.flush()
            elif self.mode == "text":
                self._clear()
                self.stream.write(f"[{self.elapsed:7.2f} s] {text}\n")
                self.stream.flush()

    def transient(self, text: str) -> None:
        """A line that the next one overwrites (a terminal only; nothing elsewhere)."""
        with self.lock:
            if self.interactive:
                self.stream.write(f"\r\033[K[{self.elapsed:7.2f} s] {text}")
                self.stream.flush()
                self._transient = True

    def _clear(self) -> None:
        if self._transient:
            self.stream.write("\r\033[K")
            self._transient = False

    # ---- the phases ------------------------------------------------------------------------

    def robot(self, problem) -> None:
        r = robot_summary(problem)
        source = f" from {r['file']}" if r["file"] else " (built in)"
        self.event("robot", f"robot {r['name']!r} loaded{source}: {len(r['joints'])} joints, {r['bodies']} collision bodies, "
                   f"{r['obstacles']} obstacles, {r['pairs']} checked body pairs", **r)

    def search(self, problem, method: str) -> "SearchProgress":
        return SearchProgress(self, problem, method)

    def certificate(self, result) -> None:
        path = result.best if result.best is not None else (
            result.paths[result.least_violating] if result.least_violating is not None else None)
        summary = None if path is None else certificate_summary(path)
        if summary is None:
            self.event("certificate", "certificate: none (no path to certify)", method=result.method, certificate=None)
            return
        text = f"certificate of {summary['path']!r}: {'held' if summary['held'] else 'NOT held'}"
        if summary["worst_clearance_mm"] is not None:
            text += f", worst clearance {summary['worst_clearance_mm']:.2f} mm"
            if summary["instant_s"] is not None:
                text += f" at t = {summary['instant_s']:.3f} s ({summary['where']})"
        if summary["failed_parts"]:
            text += "; not held: " + ", ".join(summary["failed_parts"])
        self.event("certificate", text, method=result.method, certificate=summary)

    def outputs(self, paths) -> None:
        paths = [str(p) for p in paths]
        folders: dict[str, list[str]] = {}
        for path in paths:
            folder, _, name = path.rpartition("/")
            folders.setdefault(folder or ".", []).append(name)
        where = "; ".join(f"{folder}/: {', '.join(names)}" for folder, names in folders.items())
        self.event("outputs", f"outputs written ({len(paths)} files) to {where}", paths=paths)

    def answer(self, results, outputs: list[list[str]], status: int) -> None:
        """The last event (json mode only; the text mode's answer is the table on stdout)."""
        if self.mode != "json":
            return
        searches = [_answer_of(r, o) for r, o in zip(results, outputs)]
        fields = dict(searches[0]) if len(searches) == 1 else {"converged": all(s["converged"] for s in searches), "searches": searches}
        self.event("answer", "", exit_status=status, **fields)


def _answer_of(result, outputs: list[str]) -> dict:
    best = result.best
    shown = best if best is not None else (result.paths[result.least_violating] if result.least_violating is not None else None)
    return {"method": result.method, "converged": best is not None, "best": None if best is None else best.label,
            "J_d": None if best is None else float(best.J_d), "wall_time_s": round(result.wall_time, 3),
            "certificate": None if shown is None else certificate_summary(shown), "outputs": list(outputs)}


def _finite(value):
    """``value`` as plain JSON types, every NaN or infinity (not valid JSON) as None, in dicts,
    lists, tuples and numpy arrays."""
    if isinstance(value, float):
        return float(value) if math.isfinite(value) else None
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return _finite(value.tolist())
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def _plain(value):
    """JSON for numpy scalars and arrays."""
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON: {type(value).__name__}")


class SearchProgress:
    """The candidates and local-solves lines of one search, fed by the search's ``on_event``
    (one dict per finished solve: "phase", "what", "batch", "J_d", "converged"; see
    ``growpath.planner.global_search``). Called from the solves' threads."""

    def __init__(self, progress: Progress, problem, method: str):
        self.progress, self.method = progress, method
        self.automatic = problem.automatic is not None
        self.lock = threading.Lock()
        self.screened = self.screened_converged = 0
        self.solved = self.solved_converged = 0
        self.totals: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self.best: float | None = None
        self.candidates_shown = self.solves_shown = False
        if not self.automatic:
            n = len(problem.combinations)
            self.totals["combination"] = n
            self.candidates_shown = True
            progress.event("candidates", f"candidates: {n} seed combinations from the problem file ({method})",
                           method=method, automatic=False, candidates=n)
        else:
            a = problem.automatic
            progress.event("search", f"automatic search ({method}): at most {a.max_candidates} candidates, time budget {a.time_budget:g} s",
                           method=method, max_candidates=a.max_candidates, time_budget_s=a.time_budget)

    def __call__(self, event: dict) -> None:
        phase = event.get("phase")
        with self.lock:
            if phase == "certification":
                self._close_solves()
                return
            if phase == SCREENING:
                self.screened += 1
                self.screened_converged += bool(event["converged"])
                self.progress.transient(f"screening candidates: {self.screened} screened ({self.screened_converged} converged)")
                return
            if phase != "centre solve":  # the centre solves with the screening, not after it
                self._close_candidates()
            if phase == "restart screening":
                return
            count = self.counts.get(phase, 0)
            if phase != "combination" and count >= self.totals.get(phase, 0):  # a new batch of this phase
                self.totals[phase] = self.totals.get(phase, 0) + (1 if phase == "centre solve" else int(event["batch"]))
            self.counts[phase] = count + 1
            self.solved += 1
            if event["converged"]:
                self.solved_converged += 1
                if self.best is None or event["J_d"] < self.best:
                    self.best = float(event["J_d"])
            total = sum(self.totals.values())
            self.progress.transient(f"local solves {self.solved}/{total}{self._best_text()}")

    def _best_text(self) -> str:
        return ", none converged yet" if self.best is None else f", best J_d {self.best:.4f}"

    def _close_candidates(self) -> None:
        if self.candidates_shown:
            return
        self.candidates_shown = True
        self.progress.event("candidates", f"candidates: {self.screened} screened, {self.screened_converged} converged ({self.method})",
                            method=self.method, automatic=True, screened=self.screened, converged=self.screened_converged)

    def _close_solves(self) -> None:
        self._close_candidates()
        if self.solves_shown:
            return
        self.solves_shown = True
        total = sum(self.totals.values())
        self.progress.event("local_solves", f"local solves: {self.solved}/{total} done, {self.solved_converged} converged{self._best_text()}",
                            method=self.method, solved=self.solved, planned=total, converged=self.solved_converged, best_J_d=self.best)

    def finish(self) -> None:
        """Closes the lines of a search that ended without the certification event."""
        with self.lock:
            self._close_solves()


class TaskProgress:
    """``growpath batch --json``: one "task" event per finished task (its id, status, J_d, best
    path, wall time, error), fed with the batch's task records (growpath.batch)."""

    def __init__(self, progress: Progress):
        self.progress = progress

    def begin(self, total: int, skipped: int) -> None:
        self.progress.event("tasks", f"{total} tasks to run, {skipped} done before", to_run=total, skipped=skipped)

    def __call__(self, record: dict) -> None:
        fields = {k: record.get(k) for k in ("id", "status", "converged", "J_d", "best", "wall_time_s", "error")}
        self.progress.event("task", f"task {record['id']}: {record['status']}", **fields)

    def finish(self) -> None:
        pass
