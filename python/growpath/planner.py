"""The public planning API: solve one seed-point choice, or run the global search over all of them.

    >>> import growpath
    >>> problem = growpath.paper_example()
    >>> result = growpath.global_search(problem)
    >>> result.best.label, round(result.best.J_d, 3)
    ('global', 0.214)

All numerics run in the native core (``growpath._core``); this module turns a validated
:class:`~growpath.problem.Problem` into the core's ``Planner`` and the core's answers into result
objects that carry their own diagnostics, like scipy's ``OptimizeResult``.
"""

from __future__ import annotations

import os as _os
import dataclasses
import time as _time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from growpath import _core
from growpath.problem import Problem, ProblemError
from growpath.violations import least_violating, path_violations

__all__ = ["Trajectory", "BfgsRun", "PathResult", "SearchResult", "InadmissibleProblem", "PathScore", "robot_model", "native_obstacle",
           "build_planner", "check_problem", "choose_ik_branches", "solve_seed", "global_search", "automatic_search", "score"]

#: How the columns of a coefficient matrix map to the paper's B-spline indices.
KNOT_CONVENTION = (
    "uniform quintic B-splines on s in [0, k], s = k t / T; column c of joint i holds C_i,(c-2), the "
    "coefficient of the B-spline centred at s = c - 2 with support (c - 5, c + 1); columns 0-2 and "
    "k+2..k+4 follow from the boundary conditions, columns 3..k+1 are the free coefficients"
)


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Trajectory:
    """A path at the l + 1 samples t_m = m T / l: arrays of shape (l+1,) for ``t`` and (l+1, n)
    for positions ``q``, velocities ``qd``, accelerations ``qdd``, ``jerk`` and torques ``tau``."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    jerk: np.ndarray
    tau: np.ndarray

    @classmethod
    def from_dict(cls, d) -> "Trajectory":
        return cls(**{k: _frozen(d[k]) for k in ("t", "q", "qd", "qdd", "jerk", "tau")})


@dataclass(frozen=True)
class BfgsRun:
    """One BFGS run and its history per line search (the paper's Fig. 4): ``history`` maps "J",
    "J_d", "J_o", "gradient_norm", "decrease", "step", "evaluations" to arrays. ``kind`` is
    "penalty" (a run of the penalty loop (12), ``obstacle_weight`` = w_o) or
    "augmented_lagrangian" (a run of the hard-constraint mode, ``obstacle_weight`` = rho)."""

    obstacle_weight: float
    status: str
    converged: bool
    message: str
    evaluations: int
    history: dict = field(repr=False)
    kind: str = "penalty"

    @property
    def line_searches(self) -> int:
        return len(self.history["J"])

    @classmethod
    def from_dict(cls, d) -> "BfgsRun":
        history = {k: _frozen(v) for k, v in d["history"].items()}
        return cls(float(d["obstacle_weight"]), str(d["status"]), bool(d["converged"]), str(d["message"]), int(d["evaluations"]), history,
                   str(d.get("kind", "penalty")))


@dataclass(frozen=True)
class PathResult:
    """The optimised path of one seed-point combination.

    ``J_d`` and ``J_o`` are the dynamic index and the obstacle term at the solution; ``converged``
    says whether the penalty loop reached ``J_o <= obstacle_tolerance`` with BFGS's stop rule met,
    and ``message`` why it stopped. ``coefficients`` is the n x (k+5) B-spline coefficient matrix
    (see :data:`KNOT_CONVENTION`), ``free`` the n (k-1) free coefficients, joint-major."""

    label: str
    combination: tuple[int, ...]
    seeds: tuple[np.ndarray, ...]
    J_d: float
    J_o: float
    converged: bool
    message: str
    runs: tuple[BfgsRun, ...]
    free: np.ndarray = field(repr=False)
    coefficients: np.ndarray = field(repr=False)
    trajectory: Trajectory = field(repr=False)
    #: hard-constraint report (constrained mode): max_violation per family (scaled), feasible,
    #: min_clearance (smallest Euclidean distance of a body pair at the samples, m), outer_iterations, rho
    constraints: dict | None = None
    #: certified clearance over [0, T] (growpath.certify): certified, min_clearance (m, a lower
    #: bound on the Euclidean distance of every checked body pair at every instant), ...; "parts":
    #: the limits over [0, T] (growpath::search::limits), one dict per part ("part", "held",
    #: "worst" margin, "unit", "instant", "where" (joint), "refinements")
    certificate: dict | None = None
    #: sampling intervals l of the solve (more than the problem's after refinement)
    samples: int | None = None
    #: automatic search: the optimum's class (0 = the class of least J_d) and how it was found
    #: ("seeds: ...", "initial path: joint 3 +", "centre seeds, initial path", "restart ...")
    path_class: int | None = None
    found_by: str | None = None
    #: free boundary postures (growpath.problem.pose_goal): start and goal (the path's joint
    #: vectors at t = 0 and T), pose_errors {"start", "goal": (position m, orientation rad) or
    #: None for a fixed end}, within_tolerance
    postures: dict | None = None
    #: automatic search: the phase that produced it ("centre solve", "refinement", "warm
    #: refinement" from its screened optimum, "polish restart")
    found_in: str | None = None
    #: what the path violates (growpath.violations), for a path that did not converge or whose
    #: clearance is not certified: dicts with "kind", "link" and "other" (URDF link, obstacle or
    #: link), "instant" (s), "depth_mm", ... or "joint", "value", "limit", "excess" for a limit
    violations: tuple[dict, ...] = ()

    @property
    def feasible(self) -> bool | None:
        """Hard constraints met (None in the penalty mode)."""
        return None if self.constraints is None else bool(self.constraints["feasible"])

    @property
    def certified_clearance(self) -> float | None:
        return None if self.certificate is None else float(self.certificate["min_clearance"])

    @property
    def bfgs_runs(self) -> int:
        return len(self.runs)

    @property
    def line_searches(self) -> tuple[int, ...]:
        return tuple(run.line_searches for run in self.runs)


@dataclass(frozen=True)
class SearchResult:
    """All paths of a global search, in the order of the problem's combinations; ``best`` is the
    converged path of least J_d (None if none converged). A search in which none converged keeps
    its best candidate all the same: ``least_violating`` is then the index of the path of least
    violation (growpath.violations.violation_measure), else None."""

    problem: Problem
    method: str
    paths: tuple[PathResult, ...]
    best_index: int | None
    wall_time: float
    #: automatic search only: candidates_screened, full_solves, candidates_left_out, jobs_skipped,
    #: penetrated_obstacles, screen_samples, stopped_by (None, "max_candidates" or "time_budget"),
    #: failures (list of (found_by, phase, J_d, message): candidates that did not converge),
    #: distinct_optima, classes, screened_classes, restarts_screened, phase_seconds ({phase: wall
    #: s}), centre_J_d (the single solve from the centres, None if it failed), and the budgets max_candidates and time_budget (s) it ran with
    automatic: dict | None = None
    least_violating: int | None = None

    @property
    def best(self) -> PathResult | None:
        return None if self.best_index is None else self.paths[self.best_index]

    @property
    def converged(self) -> bool:
        return all(p.converged for p in self.paths)


class InadmissibleProblem(ProblemError):
    """A valid problem that no solve can satisfy or this machine cannot hold (raised by
    :func:`check_problem` before any solve): a start or goal posture in which a checked body pair
    overlaps or lies closer than the clearance margin (``field`` "motion.start" / "motion.goal"),
    or sizes whose buffers exceed the memory available ("path.samples" / "path.knot_intervals")."""


@dataclass(frozen=True)
class PathScore:
    """A given path scored under a problem (:func:`score`): ``J_d`` (eq. (2), trapezoid rule
    (10)), ``J_o`` (the penetration term of (10)) at the problem's samples; ``torque_peak`` (n,)
    the largest |tau_i| over the samples (N m or N), ``torque_ratio`` its largest ratio to the
    problem's torque limit tau^c."""

    J_d: float
    J_o: float
    torque_peak: np.ndarray = field(repr=False)
    torque_ratio: float = 0.0


def score(problem: Problem, path) -> PathScore:
    """The cost of a path (a :class:`PathResult`, or its n x (k+5) coefficient matrix) under
    ``problem``: the same motion (start and goal, T, k) with other obstacles, limits or attached
    objects, e.g. the empty hand's optimum scored with the payload. Raises ValueError when the
    path does not fit the problem (its knot count, start or goal)."""
    coefficients = np.asarray(path.coefficients if isinstance(path, PathResult) else path, dtype=float)
    planner = build_planner(problem)
    if coefficients.shape != (problem.dof, problem.knot_intervals + 5):
        raise ValueError(f"score: the path has {coefficients.shape} coefficients, the problem needs "
                         f"{(problem.dof, problem.knot_intervals + 5)}")
    free = coefficients[:, 3:problem.knot_intervals + 2].reshape(-1)
    if not np.allclose(planner.coefficients(free), coefficients, rtol=0.0, atol=1e-9 * max(1.0, np.abs(coefficients).max())):
        raise ValueError("score: the path does not meet the problem's boundary states (start, goal, T)")
    cost = planner.evaluate(free, 0.0)
    tau = np.abs(np.asarray(planner.sample(free)["tau"]))
    peak = tau.max(axis=0)
    ratio = float(np.max(peak / np.asarray(problem.limits.torque)))
    return PathScore(float(cost["J_d"]), float(cost["J_o"]), _frozen(peak), ratio)


def robot_model(problem: Problem) -> "_core.Robot":
    """The native robot model of a problem: a built-in robot, or the problem's URDF chain."""
    if problem.urdf is not None:
        return problem.arm().build()
    if problem.robot == "park3r":
        return _core.Robot.park3r()
    raise ValueError(f"unknown built-in robot {problem.robot!r}")


def native_obstacle(obstacle, seed) -> tuple:
    """An obstacle as ``growpath._core.Planner`` takes it: (name, body spec, pose, seed)."""
    seed = [float(x) for x in seed]
    return (obstacle.name, obstacle.body_spec(seed), obstacle.pose.tolist(), seed)


def build_planner(problem: Problem, combination: Sequence[int] | None = None, samples: int | None = None) -> "_core.Planner":
    """The native planner of a problem, with the obstacles' seed points of ``combination``
    (default: the first combination), its self-collision pairs and hard constraints, sampled with
    ``samples`` intervals (default the problem's l)."""
    combination = tuple(problem.combinations[0] if combination is None else combination)
    obstacles = [native_obstacle(o, o.seeds[i]) for o, i in zip(problem.obstacles, combination)]
    state = lambda s: (s.position.tolist(), s.velocity.tolist(), s.acceleration.tolist())  # noqa: E731
    c = problem.constraints
    pairs = problem.native_pairs()
    return _core.Planner(
        robot_model(problem), obstacles, state(problem.start), state(problem.goal),
        problem.limits.torque.tolist(), problem.limits.velocity.tolist(), problem.limits.jerk.tolist(),
        problem.time, problem.knot_intervals, problem.samples if samples is None else int(samples),
        constraints=None if c is None else (c.joint_limits, c.velocity_limits, c.torque_limits, c.clearance, c.tolerance),
        free_start=_free_posture(problem.start), free_goal=_free_posture(problem.goal),
        self_body_pairs=list(pairs.self_body_pairs), robot_bodies=list(pairs.robot_bodies), allowed=list(pairs.allowed),
        self_clearance=0.0 if c is None else c.self_clearance,
    )


def _free_posture(state) -> tuple | None:
    """A boundary's free posture as the native planner takes it, or None (a joint vector, or a
    pose with ``free = false``)."""
    return state.pose.native() if state.pose is not None and state.pose.free else None


def at_postures(problem: Problem, solution: dict) -> Problem:
    """The problem whose boundary positions are a solution's (its free postures solved), else
    ``problem`` itself; its poses stay free, with the solved postures as initial values."""
    postures = solution.get("postures")
    if postures is None:
        return problem
    replace = lambda s, q: dataclasses.replace(s, position=_frozen(q))  # noqa: E731
    return dataclasses.replace(problem, start=replace(problem.start, postures["start"]), goal=replace(problem.goal, postures["goal"]))


def body_pair_count(problem: Problem, robot=None) -> int:
    """Checked body pairs: each link body with each obstacle and robot body but the allowed ones,
    and the self body pairs (``Problem.native_pairs``, the native ``PlanningProblem::body_pairs``)."""
    bodies = [len(b) for b in (robot or robot_model(problem)).link_bodies()]
    return problem.native_pairs().count(bodies, len(problem.obstacles))


def _posture_fault(problem: Problem, q) -> tuple[str, float] | None:
    """The worst checked body pair at the posture ``q`` (``Planner.boundary_fault``: in words,
    from "puts ...", and its clearance in m), or None where every pair is free of the margin."""
    at = lambda s: dataclasses.replace(s, position=_frozen(q))  # noqa: E731
    fault = build_planner(dataclasses.replace(problem, start=at(problem.start), goal=at(problem.goal))).boundary_fault()
    if fault is None:
        return None
    _boundary, what, clearance = fault
    return what.replace("the start posture ", "", 1), float(clearance)


def choose_ik_branches(problem: Problem) -> Problem:
    """The problem with each pose boundary at a free IK branch: where the posture the parse chose
    (the IK solution nearest the reference) puts a checked body pair in collision or within the
    margin, the first free one of the pose's branches (``growpath.problem.pose_goal.ik_branches``,
    nearest first; ``PoseGoal.branch`` and ``PoseGoal.skipped`` say which and why). Raises
    :class:`InadmissibleProblem` (one line) when no branch is free, naming the closest pair of the
    best branch (the one whose worst pair is the least deep or the farthest)."""
    if problem.start.pose is None and problem.goal.pose is None:
        return problem  # joint goals: nothing to choose (and no import on the solve's path)
    from growpath.problem.pose_goal import BRANCH_RESTARTS, ik_branches, middle_of_limits

    for end in ("start", "goal"):
        state = getattr(problem, end)
        if state.pose is None or _posture_fault(problem, state.position) is None:
            continue
        arm = problem.urdf.load()
        reference = problem.start.position if end == "goal" and problem.start.pose is None else middle_of_limits(arm)
        branches = ik_branches(state.pose, arm.build(), reference, arm.lower, arm.upper)
        skipped: list[tuple[str, float, int]] = []
        for index, q in enumerate(branches):
            fault = _posture_fault(problem, q)
            if fault is None:
                pose = dataclasses.replace(state.pose, ik_solutions=tuple(_frozen(b) for b in branches), branch=index,
                                           skipped=tuple(f"branch {k + 1} {what}" for what, _, k in skipped))
                problem = dataclasses.replace(problem, **{end: dataclasses.replace(state, position=_frozen(q), pose=pose)})
                break
            skipped.append((fault[0], fault[1], index))
        else:
            what, _clearance, index = max(skipped, key=lambda s: (s[1], -s[2]))
            raise InadmissibleProblem(
                problem.source, f"motion.{end}.pose",
                f"none of the {len(branches)} IK branches of this pose ({BRANCH_RESTARTS} IK restarts) is free of the obstacles and "
                f"the margin; the best, branch {index + 1}, {what}; move the pose or that obstacle, or lower the clearance margin",
                [round(float(x), 6) for x in state.pose.position])
    return problem


def check_problem(problem: Problem, threads: int | None = None, combinations: int | None = None) -> Problem:
    """Raises :class:`InadmissibleProblem` (one line) before any solve when the sizes l, k and the
    body pairs would need more memory than the machine has (``growpath._core.check_memory_fits``,
    estimated before anything is allocated), when the start or goal posture puts a checked body
    pair in collision or closer than the clearance margin (``Planner.check_boundary_postures``:
    the worst pair with its penetration growth distance or distance), or when no IK branch of a
    pose boundary is free (:func:`choose_ik_branches`). Returns the problem to solve: ``problem``
    with each pose boundary at a free IK branch."""
    problem = choose_ik_branches(problem)
    threads = problem.optimizer.threads if threads is None else threads
    combinations = len(problem.combinations) if combinations is None else combinations
    parallel = min(combinations, threads or _os.cpu_count() or 1)
    robot = robot_model(problem)
    refused = _core.check_memory_fits(problem.dof, problem.knot_intervals, problem.samples, body_pair_count(problem, robot),
                                 combinations, parallel, problem.constraints is not None)
    if refused is not None:
        field, what = refused
        value = problem.samples if field == "samples" else problem.knot_intervals
        raise InadmissibleProblem(problem.source, f"path.{field}", what, value)
    planner = build_planner(problem)
    fault = planner.check_boundary_postures()
    if fault is not None:
        from growpath.violations import boundary_fault_text

        boundary = fault["boundary"]
        state = problem.start if boundary == "start" else problem.goal
        raise InadmissibleProblem(problem.source, f"motion.{boundary}.position", boundary_fault_text(problem, robot, planner, fault),
                                  [round(float(x), 6) for x in state.position])
    return problem


def _options(problem: Problem, method: str | None) -> dict:
    o = problem.optimizer
    return dict(
        method=method or o.method, relative_decrease=o.relative_decrease, obstacle_tolerance=o.obstacle_tolerance,
        penalty_factor=o.penalty_factor, initial_penalty_ratio=o.initial_penalty_ratio,
        max_bfgs_runs=o.max_bfgs_runs, max_line_searches=o.max_line_searches,
        constrained_solver=o.constrained_solver,
    )


def _certified(problem: Problem, combination, planner, solution: dict, method: str | None, samples: int):
    """Certifies a solution (for the problem's certified margin); in the constrained mode, where the
    native solve's constraint instants left an overlap between the samples, re-solves a converged
    solution with the sampling doubled (from its own coefficients), up to
    ``constraints.refine_samples`` times. With free boundary postures the path is certified (and
    re-solved) at the postures the solve chose. Returns (planner, solution, certificate, samples)."""
    planner = _planner_at_postures(problem, combination, planner, solution, samples)
    # (the native solve's own certificates where it gives them: the same as certifying again)
    certificate = _certify(problem, planner, solution, solution.get("certificate"))
    limits = solution.get("limits")
    refinements = problem.constraints.refine_samples if problem.constraints is not None else 0
    while certificate["penetration"] is not None and refinements > 0 and solution["converged"]:
        refinements -= 1
        samples *= 2
        planner = build_planner(at_postures(problem, solution), combination, samples=samples)
        solution = planner.solve(start=np.asarray(solution["free"]).tolist(), **_options(problem, method))
        planner = _planner_at_postures(problem, combination, planner, solution, samples)
        certificate = _certify(problem, planner, solution, solution.get("certificate"))
        limits = solution.get("limits")
    from growpath.violations import clearance_parts

    limits = dict(limits if limits is not None else planner.certify_limits(np.asarray(solution["free"])))
    # Every part it covers: the clearance's obstacle and self pairs, then the limits.
    certificate["parts"] = clearance_parts(problem, robot_model(problem), planner, certificate) + list(limits["parts"])
    if problem.constraints is not None and not limits["held"]:
        solution = dict(solution, converged=False)
        solution["message"] = f"{solution['message']}; {_limit_failure(limits)}"
    if problem.constraints is not None and not certificate["certified"]:
        solution = dict(solution)
        solution["converged"] = False
        if certificate["penetration"] or certificate["undecided"]:
            where = certificate["penetration"] or certificate["undecided"]
            what = "overlap" if certificate["penetration"] else "clearance not certified"
            solution["message"] = f"{solution['message']}; {what} between samples at t = {where[0]:.4g} s ({where[1]})"
        else:
            t, pair, clearance, margin = certificate["violation"] or (float("nan"), "?", float("nan"), float("nan"))
            solution["message"] = (f"{solution['message']}; clearance {1e3 * clearance:.3f} mm below the certified margin "
                                   f"{1e3 * margin:.3f} mm at t = {t:.4g} s ({pair})")
    return planner, solution, certificate, samples


def _certify(problem: Problem, planner, solution: dict, native: dict | None = None) -> dict:
    """The clearance certificate of a solution (``native``: the one its solve gave, else
    ``planner.certify``), its pairs named for the user."""
    from growpath.violations import name_certificate_pairs

    certificate = native if native is not None else planner.certify(np.asarray(solution["free"]))
    return name_certificate_pairs(problem, robot_model(problem), planner, dict(certificate))


def _limit_failure(limits: dict) -> str:
    """The deepest limit violation of a limit certificate (``Planner.certify_limits``) in words."""
    if limits["violations"]:
        v = max(limits["violations"], key=lambda v: v["amount"])
        unit = next(p["unit"] for p in limits["parts"] if p["part"] == v["part"])
        return (f"{v['part']} not held between samples: {v['where']} {v['amount']:.3g} {unit} past its "
                f"{v['side']} limit at t = {v['instant']:.4g} s")
    part = next(p for p in limits["parts"] if not p["held"])
    return f"{part['part']} not certified between samples: {part['where']} at t = {part['instant']:.4g} s"


def _planner_at_postures(problem: Problem, combination, planner, solution: dict, samples: int):
    """``planner``, or with free postures the planner of the problem at the solution's postures."""
    if solution.get("postures") is None:
        return planner
    return build_planner(at_postures(problem, solution), combination, samples=samples)


def _path_result(problem: Problem, planner, combination, solution: dict, certificate: dict | None = None,
                 samples: int | None = None) -> PathResult:
    combination = tuple(int(i) for i in combination)
    free = _frozen(solution["free"])
    trajectory = Trajectory.from_dict(planner.sample(free))
    violations = ()
    if not solution["converged"] or (certificate is not None and not certificate["certified"]):
        violations = tuple(path_violations(problem, robot_model(problem), planner, free, certificate, trajectory))
    label = problem.labels[problem.combinations.index(combination)] if combination in problem.combinations else str(combination)
    return PathResult(
        label=label,
        combination=combination,
        seeds=tuple(_frozen(p) for p in problem.seed_points(combination)),
        J_d=float(solution["cost"]["J_d"]),
        J_o=float(solution["cost"]["J_o"]),
        converged=bool(solution["converged"]),
        message=str(solution["message"]),
        runs=tuple(BfgsRun.from_dict(r) for r in solution["runs"]),
        free=free,
        coefficients=_frozen(planner.coefficients(free)),
        trajectory=trajectory,
        constraints=None if solution.get("constraints") is None else _plain(solution["constraints"]),
        certificate=None if certificate is None else _plain(certificate),
        samples=problem.samples if samples is None else int(samples),
        postures=None if solution.get("postures") is None else _plain(solution["postures"]),
        violations=violations,
    )


def _plain(d: dict) -> dict:
    return {k: (_plain(v) if isinstance(v, dict) else list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


def _finish(problem: Problem, combination, planner, solution: dict, method: str | None) -> PathResult:
    planner, solution, certificate, samples = _certified(problem, combination, planner, solution, method, problem.samples)
    return _path_result(problem, planner, combination, solution, certificate, samples)


def solve_seed(problem: Problem, combination: Sequence[int] | None = None, method: str | None = None) -> PathResult:
    """Optimises the path for one choice of seed points (one index per obstacle into its seed
    candidates; default the problem's first combination) from the paper's initial guess."""
    combination = tuple(problem.combinations[0] if combination is None else combination)
    problem = check_problem(problem, threads=1, combinations=1)
    planner = build_planner(problem, combination)
    return _finish(problem, combination, planner, planner.solve(**_options(problem, method)), method)


def _solve_events(on_event, on_solved, what: str):
    """The native search's callback: each finished solve's dict to ``on_event``, its ``what``
    ("index" or "what") to ``on_solved``; None when neither is given."""
    if on_event is None and on_solved is None:
        return None

    def report(event: dict) -> None:
        if on_solved is not None:
            on_solved(event[what])
        if on_event is not None:
            on_event(event)
    return report


def global_search(problem: Problem, method: str | None = None, threads: int | None = None,
                  on_solved: Callable[[int], None] | None = None, on_event: Callable[[dict], None] | None = None) -> SearchResult:
    """Solves every combination of the problem in parallel (``threads``: default the problem's
    setting, 0 = all cores) and ranks the converged paths by J_d. ``on_solved(index)`` is called as
    each combination finishes, ``on_event(event)`` with a dict for progress displays: "phase"
    ("combination"), "index", "batch" (the combinations), "J_d", "converged"; then once
    ``{"phase": "certification"}`` when the native search is done and the paths are certified.
    The result is the same, bit for bit, whatever the thread count and the callbacks.
    Raises :class:`InadmissibleProblem` first where :func:`check_problem` does."""
    if problem.automatic is not None:  # checked there
        return automatic_search(problem, method, threads, on_solved=None if on_solved is None else (lambda _what: on_solved(-1)),
                                on_event=on_event)
    problem = check_problem(problem, threads)
    planner = build_planner(problem)
    seeds = [o.seeds.tolist() for o in problem.obstacles]
    combinations = [list(c) for c in problem.combinations]
    threads = problem.optimizer.threads if threads is None else threads
    began = _time.perf_counter()
    solutions, best = planner.global_search(seeds, combinations, threads=threads, on_solved=_solve_events(on_event, on_solved, "index"),
                                            **_options(problem, method))
    if on_event is not None:
        on_event({"phase": "certification"})
    paths = tuple(
        _finish(problem, c, build_planner(problem, c), s, method) for c, s in zip(problem.combinations, solutions)
    )
    wall = _time.perf_counter() - began
    if problem.constraints is not None:  # certification may have changed which paths converged
        ranked = [i for i, p in enumerate(paths) if p.converged]
        best = min(ranked, key=lambda i: paths[i].J_d) if ranked else None
    return SearchResult(problem, method or problem.optimizer.method, paths, best, wall,
                        least_violating=least_violating(paths) if best is None else None)


def _with_seeds(problem: Problem, seeds) -> Problem:
    """The problem with one seed per obstacle (these points) and the single combination of them."""
    obstacles = tuple(dataclasses.replace(o, seeds=_frozen([list(p)])) for o, p in zip(problem.obstacles, seeds))
    zero = (0,) * len(obstacles)
    return dataclasses.replace(problem, obstacles=obstacles, combinations=(zero,), labels=("combination 1",), automatic=None)


def automatic_search(problem: Problem, method: str | None = None, threads: int | None = None,
                     max_candidates: int | None = None, time_budget: float | None = None,
                     on_solved: Callable[[str], None] | None = None, on_event: Callable[[dict], None] | None = None) -> SearchResult:
    """The automatic global search (``growpath::search::automatic``; the problem's seeds are
    ignored): candidate seed points near the faces and vertices of the obstacles the initial path
    penetrates, bumped initial paths, combinations, classes, restarts. Its ``paths`` are the
    distinct optima by ascending J_d (``path_class``, ``found_by``); ``automatic`` holds the
    counts, the budget that stopped it (if any) and the candidates that did not converge.
    Budgets default to the problem's ``[search]`` (or its defaults). Raises
    :class:`InadmissibleProblem` first where :func:`check_problem` does. ``on_solved(what)`` is
    called with each finished solve in words, ``on_event(event)`` with a dict: "phase"
    ("screening", "centre solve", "refinement", "warm refinement", "restart screening", "polish
    restart"), "what", "batch" (the solves of its batch), "J_d", "converged"; then once
    ``{"phase": "certification"}`` (see :func:`global_search`)."""
    from growpath.problem import AutomaticSearch

    problem = check_problem(problem, threads)
    budgets = problem.automatic or AutomaticSearch()
    max_candidates = budgets.max_candidates if max_candidates is None else max_candidates
    time_budget = budgets.time_budget if time_budget is None else time_budget
    threads = problem.optimizer.threads if threads is None else threads
    began = _time.perf_counter()
    planner = build_planner(problem, (0,) * len(problem.obstacles))
    out = planner.automatic_search(int(max_candidates), float(time_budget), threads=threads,
                                   on_solved=_solve_events(on_event, on_solved, "what"), **_options(problem, method))
    if on_event is not None:
        on_event({"phase": "certification"})
    paths = []
    for optimum, result in zip(out["optima"], _finish_all(problem, out["optima"], method, threads)):
        label = f"class {optimum['class'] + 1}"
        same = sum(1 for p in paths if p.path_class == optimum["class"])
        paths.append(dataclasses.replace(result, label=label if same == 0 else f"{label} ({same + 1})",
                                         path_class=int(optimum["class"]), found_by=str(optimum["origin"]),
                                         found_in=optimum.get("phase")))
    ranked = [i for i, p in enumerate(paths) if p.converged]
    best = min(ranked, key=lambda i: paths[i].J_d) if ranked else None
    info = {k: out[k] for k in ("candidates_screened", "full_solves", "restarts_screened", "candidates_left_out", "jobs_skipped",
                                "penetrated_obstacles", "screen_samples", "screened_classes", "stopped_by", "centre_J_d")}
    info["phase_seconds"] = {name: float(seconds) for name, seconds in out["phase_seconds"]}
    info["failures"] = [list(f) for f in out["failures"]]
    info["max_candidates"] = int(max_candidates)
    info["time_budget"] = float(time_budget)
    info["distinct_optima"] = len(paths)
    info["classes"] = len({p.path_class for p in paths})
    if best is None and out.get("least_violating") is not None:
        paths.append(_failed_candidate(problem, out["least_violating"], method))
    return SearchResult(problem, method or problem.optimizer.method, tuple(paths), best, _time.perf_counter() - began, info,
                        least_violating=least_violating(paths) if best is None else None)


def _finish_all(problem: Problem, optima: list, method: str | None, threads: int) -> list:
    """Each optimum of the native search certified and made a :class:`PathResult` (in order), on
    up to ``threads`` Python threads (0: every core): the certificates run natively with the GIL
    released, so the optima are certified side by side (5-8 ms each, serial before)."""
    def finish(optimum: dict) -> PathResult:
        seeded = _with_seeds(problem, optimum["seeds"])
        zero = seeded.combinations[0]
        return _finish(seeded, zero, build_planner(seeded, zero), optimum, method)

    workers = min(len(optima), threads or _os.cpu_count() or 1)
    if workers <= 1:
        return [finish(optimum) for optimum in optima]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(finish, optima))


def _failed_candidate(problem: Problem, candidate: dict, method: str | None) -> PathResult:
    """The automatic search's failed full solve of least violation, as a path to show."""
    seeded = _with_seeds(problem, candidate["seeds"])
    zero = seeded.combinations[0]
    result = _finish(seeded, zero, build_planner(seeded, zero), candidate, method)
    return dataclasses.replace(result, label="failed candidate", found_by=str(candidate["origin"]),
                               found_in=candidate.get("phase"))
