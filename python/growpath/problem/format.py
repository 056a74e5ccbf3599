"""Reading a problem file: the TOML text into a validated, frozen :class:`Problem` (the format is
the docstring of :mod:`growpath.problem`), with the dataclasses of the sections ``[motion]``,
``[limits]``, ``[optimizer]``, ``[constraints]`` and ``[[reference]]`` and their readers; ``[robot]``
is read by :mod:`growpath.problem.robot` and ``[[obstacles]]`` by :mod:`growpath.problem.obstacles`.
"""

from __future__ import annotations

import dataclasses
import math
import importlib.resources
import itertools
import os
import re
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from growpath.problem.collisions import check_allowed_names, read_allowed_collisions
from growpath.problem.fields import ArrayEq, FieldReader, ProblemError, frozen_array, is_integer
from growpath.problem.obstacles import Obstacle, check_base_link_clear, read_obstacles
from growpath.problem.attached import AttachedObject, read_attached
from growpath.problem.robot import UrdfSource, read_robot

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as _toml  # type: ignore[no-redef]


__all__ = ["METHODS", "BoundaryState", "Limits", "OptimizerOptions", "Constraints", "Reference", "Problem",
           "load_problem", "problem_from_dict", "paper_example"]

#: The optimiser methods.
METHODS = ("fast", "paper")
CONSTRAINED_SOLVERS = ("augmented", "sqp")

_OPTIMIZER_DEFAULTS: dict[str, Any] = {
    "method": "fast",
    "relative_decrease": 1e-12,
    "obstacle_tolerance": 1e-5,
    "penalty_factor": 100.0,
    "initial_penalty_ratio": 100.0,
    "max_bfgs_runs": 8,
    "max_line_searches": 2000,
    "constrained_solver": "sqp",
    "threads": 0,
}

_PAPER_EXAMPLE = "park1997.toml"

# The keys each table of a problem file accepts (docs/problem-file.md lists each of them;
# tests/test_docs.py compares the page with these).
TOP_LEVEL_KEYS = ("robot", "motion", "path", "limits", "obstacles", "scene", "search", "optimizer", "constraints", "reference",
                  "allowed_collisions")
MOTION_KEYS = ("time", "start", "goal")
BOUNDARY_STATE_KEYS = ("position", "pose", "velocity", "acceleration")
PATH_KEYS = ("knot_intervals", "samples")
LIMITS_KEYS = ("torque", "velocity", "jerk")
OPTIMIZER_KEYS = tuple(_OPTIMIZER_DEFAULTS)
REFERENCE_KEYS = ("combination", "label", "J_d", "J_o", "bfgs_runs", "line_searches")


# --------------------------------------------------------------------------------------------
# Dataclasses


@dataclass(frozen=True, eq=False)
class BoundaryState(ArrayEq):
    """Joint position, velocity and acceleration at t = 0 or t = T, each of shape (dof,)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    #: the frame's pose this boundary was given as (``position`` is then its IK solution, the
    #: initial value of a free posture; growpath.problem.pose_goal), else None
    pose: Any = None


@dataclass(frozen=True, eq=False)
class Limits(ArrayEq):
    """Actuator maxima tau^c, omega^c, zeta^c, each of shape (dof,), all positive."""

    torque: np.ndarray
    velocity: np.ndarray
    jerk: np.ndarray


@dataclass(frozen=True)
class OptimizerOptions:
    """Settings of the penalty loop (12) around BFGS; see the docstring of :mod:`growpath.problem`."""

    method: str = "fast"
    relative_decrease: float = 1e-12
    obstacle_tolerance: float = 1e-5
    penalty_factor: float = 100.0
    initial_penalty_ratio: float = 100.0
    max_bfgs_runs: int = 8
    max_line_searches: int = 2000
    constrained_solver: str = "sqp"
    threads: int = 0


@dataclass(frozen=True)
class Constraints:
    """Hard constraints of the augmented-Lagrangian mode; see the docstring of :mod:`growpath.problem`."""

    joint_limits: bool = True
    velocity_limits: bool = True
    torque_limits: bool = True
    clearance: float = 0.0
    tolerance: float = 1e-6
    refine_samples: int = 2
    self_clearance: float = 0.0  #: the margin of the robot's own pairs (m; 0: touching is a collision)

    @classmethod
    def for_free_postures(cls) -> "Constraints":
        """What a problem without ``[constraints]`` is solved with when a pose boundary is free
        (the native ``HardConstraints::for_free_postures``): joint limits and clearance 0."""
        return cls(joint_limits=True, velocity_limits=False, torque_limits=False, clearance=0.0)


_CONSTRAINT_DEFAULTS = dataclasses.asdict(Constraints())
CONSTRAINTS_KEYS = tuple(_CONSTRAINT_DEFAULTS)


@dataclass(frozen=True)
class Reference:
    """Published numbers for one combination (None where not given)."""

    combination: tuple[int, ...]
    label: str
    J_d: float | None
    J_o: float | None
    bfgs_runs: int | None
    line_searches: tuple[int, ...] | None


SEARCH_KEYS = ("combinations", "labels", "automatic", "max_candidates", "time_budget")

#: Defaults of the automatic search's budgets (growpath::search::automatic).
AUTOMATIC_MAX_CANDIDATES = 64
AUTOMATIC_TIME_BUDGET = 120.0


@dataclass(frozen=True)
class AutomaticSearch:
    """Budgets of the automatic global search (the default when no obstacle gives seeds and
    ``[search]`` gives no combinations): screened candidates at most, wall time (s)."""

    max_candidates: int = AUTOMATIC_MAX_CANDIDATES
    time_budget: float = AUTOMATIC_TIME_BUDGET


@dataclass(frozen=True, eq=False)
class Problem(ArrayEq):
    """A validated planning problem. ``source`` names where it came from (file path or "<dict>").

    ``combinations[c]`` holds one seed index per obstacle; ``labels[c]`` names it.
    """

    source: str
    robot: str
    time: float
    start: BoundaryState
    goal: BoundaryState
    knot_intervals: int
    samples: int
    limits: Limits
    obstacles: tuple[Obstacle, ...]
    combinations: tuple[tuple[int, ...], ...]
    labels: tuple[str, ...]
    optimizer: OptimizerOptions
    references: tuple[Reference, ...]
    urdf: UrdfSource | None = None  #: set for a URDF robot (``robot`` is then its name)
    self_collision: bool = False  #: check non-adjacent link pairs for self-collision
    constraints: Constraints | None = None  #: hard constraints (None: the paper's penalty mode)
    #: the automatic search's budgets (None: the search solves ``combinations``)
    automatic: AutomaticSearch | None = None
    #: pairs allowed to touch (``[allowed_collisions] pairs``): (URDF link, obstacle) or (link, link)
    allowed_collisions: tuple[tuple[str, str], ...] = ()
    #: objects the robot carries (``[[robot.attached]]``, growpath.problem.attached)
    attached: tuple[AttachedObject, ...] = ()

    def arm(self):
        """The URDF robot carrying the problem's attached objects
        (:meth:`growpath.urdf.UrdfRobot.with_attached`; cached: the problem is immutable)."""
        if "_arm" not in self.__dict__:
            object.__setattr__(self, "_arm", self.urdf.load().with_attached(self.attached))
        return self.__dict__["_arm"]

    def __getstate__(self) -> dict:
        """Pickled without the cached robot (it holds the native model, which does not pickle)."""
        return {k: v for k, v in self.__dict__.items() if k != "_arm"}

    def with_attached(self, *objects) -> "Problem":
        """This problem with the robot carrying ``objects``: tables as in ``[[robot.attached]]``
        (validated: a bad one raises :class:`ProblemError`) or :class:`AttachedObject` values;
        none: the empty hand."""
        from growpath.problem.attached import attached_from_tables

        tables = [o for o in objects if not isinstance(o, AttachedObject)]
        parsed = iter(attached_from_tables(self, tables)) if tables else iter(())
        chosen = tuple(o if isinstance(o, AttachedObject) else next(parsed) for o in objects)
        return dataclasses.replace(self, attached=chosen)

    def native_pairs(self):
        """The checked body pairs as the native planner takes them
        (:func:`growpath.problem.collisions.native_pairs`; cached: the problem is immutable)."""
        if "_native_pairs" not in self.__dict__:
            from growpath.problem.collisions import native_pairs

            object.__setattr__(self, "_native_pairs", native_pairs(self, len(self.obstacles)))
        return self.__dict__["_native_pairs"]

    def self_collision_pairs(self) -> list[tuple[int, int]]:
        """Link index pairs (a, b), a < b, with at least one checked self pair of bodies (the
        base's pairs are not among them: see :meth:`native_pairs`)."""
        return sorted({(a[0], b[0]) for a, b in self.native_pairs().self_body_pairs})

    @property
    def dof(self) -> int:
        """Number of joints n."""
        return int(self.start.position.shape[0])

    def reference_for(self, combination: Sequence[int]) -> Reference | None:
        """The reference entry of ``combination``, or None."""
        combination = tuple(int(i) for i in combination)
        for ref in self.references:
            if ref.combination == combination:
                return ref
        return None

    def seed_points(self, combination: Sequence[int]) -> tuple[np.ndarray, ...]:
        """The chosen seed point of each obstacle (obstacle coordinates) for ``combination``."""
        return tuple(obs.seeds[i] for obs, i in zip(self.obstacles, combination))

    def to_dict(self) -> dict[str, Any]:
        """The problem in the file format, as plain Python (JSON- and TOML-serialisable).

        ``problem_from_dict(p.to_dict(), source=p.source) == p``. Combinations are written as an
        explicit list with their labels.
        """

        def vec(a: np.ndarray) -> list:
            return a.tolist()

        def state(s: BoundaryState) -> dict:
            d = {
                "position": vec(s.position),
                "velocity": vec(s.velocity),
                "acceleration": vec(s.acceleration),
            }
            if s.pose is not None:
                d["pose"] = s.pose.to_dict()
            return d

        references = []
        for ref in self.references:
            r: dict[str, Any] = {"combination": list(ref.combination), "label": ref.label}
            for key in ("J_d", "J_o", "bfgs_runs"):
                if getattr(ref, key) is not None:
                    r[key] = getattr(ref, key)
            if ref.line_searches is not None:
                r["line_searches"] = list(ref.line_searches)
            references.append(r)

        data: dict[str, Any] = {
            "robot": {"builtin": self.robot} if self.urdf is None else self.urdf.to_dict(),
            "motion": {"time": self.time, "start": state(self.start), "goal": state(self.goal)},
            "path": {"knot_intervals": self.knot_intervals, "samples": self.samples},
            "limits": {
                "torque": vec(self.limits.torque),
                "velocity": vec(self.limits.velocity),
                "jerk": vec(self.limits.jerk),
            },
            "obstacles": [obs.to_dict() if self.automatic is None else {k: v for k, v in obs.to_dict().items() if k != "seeds"} for obs in self.obstacles],
            "search": {
                "combinations": [list(c) for c in self.combinations],
                "labels": list(self.labels),
            } if self.automatic is None else {"automatic": True, **dataclasses.asdict(self.automatic)},
            "optimizer": dataclasses.asdict(self.optimizer),
        }
        if references:
            data["reference"] = references
        if self.self_collision != (self.urdf is not None):
            data["robot"]["self_collision"] = self.self_collision
        if self.constraints is not None:
            data["constraints"] = dataclasses.asdict(self.constraints)
        if self.allowed_collisions:
            data["allowed_collisions"] = {"pairs": [list(p) for p in self.allowed_collisions]}
        if self.attached:
            data["robot"]["attached"] = [o.to_dict() for o in self.attached]
        return data


# --------------------------------------------------------------------------------------------
# Loading


def load_problem(path: str | os.PathLike[str]) -> Problem:
    """Read and validate a problem file; every failure is a :class:`ProblemError`."""
    file = os.fspath(path)
    try:
        with open(file, "rb") as fh:
            raw = fh.read()
    except FileNotFoundError:
        raise ProblemError(file, "<file>", "file not found", file) from None
    except OSError as exc:
        raise ProblemError(file, "<file>", f"cannot read file: {exc.strerror or exc}", file) from None
    return _problem_from_bytes(raw, file)


def paper_example() -> Problem:
    """The example of section 5 of the paper (the packaged ``problems/park1997.toml``)."""
    resource = importlib.resources.files("growpath") / "problems" / _PAPER_EXAMPLE
    with importlib.resources.as_file(resource) as path:
        return load_problem(path)


def _problem_from_bytes(raw: bytes, file: str) -> Problem:
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProblemError(file, "<file>", f"not UTF-8 text: {exc}", raw[exc.start : exc.end]) from None
    try:
        data = _toml.loads(text)
    except _toml.TOMLDecodeError as exc:
        message = str(exc)
        line = None
        match = re.search(r"at line (\d+)", message)
        if match:
            lines = text.splitlines()
            number = int(match.group(1))
            if 1 <= number <= len(lines):
                line = lines[number - 1]
        raise ProblemError(file, "<file>", f"invalid TOML: {message}", line) from None
    return problem_from_dict(data, source=file)


def problem_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> Problem:
    """Validate a parsed problem table (the TOML document as a dict) into a :class:`Problem`."""
    return _Parser(str(source)).problem(data)


# --------------------------------------------------------------------------------------------
# Validation


class _Parser(FieldReader):
    """The sections of one problem file, read into a :class:`Problem`."""

    def problem(self, data: Any) -> Problem:
        top = self.table(
            data,
            "",
            TOP_LEVEL_KEYS,
            ("robot", "motion", "path", "limits"),
        )
        robot, dof, bounds, urdf, arm = read_robot(self, top["robot"])
        self_collision = self.boolean(top["robot"].get("self_collision", urdf is not None), "robot.self_collision")
        constraints = self.constraints(top["constraints"]) if "constraints" in top else None
        time, start, goal = self.motion(top["motion"], robot, dof, bounds, arm)
        if constraints is None and any(s.pose is not None and s.pose.free for s in (start, goal)):
            constraints = Constraints.for_free_postures()  # a free pose is a constraint (pose_goal)
        k, l = self.path(top["path"])
        limits = self.limits(top["limits"], robot, dof, arm)
        scene = []
        if "scene" in top:
            from growpath.problem.moveit import scene_tables

            scene = scene_tables(self, top["scene"], arm, urdf.srdf if urdf is not None else None)
        attached = read_attached(self, top["robot"].get("attached", []), arm, self.scene_attached(top, arm))
        obstacles = read_obstacles(self, top.get("obstacles", []), scene)
        allowed = read_allowed_collisions(self, top["allowed_collisions"]) if "allowed_collisions" in top else ()
        from_file = len(allowed)
        if "scene" in top:
            from growpath.problem.moveit import scene_allowed_collisions

            allowed += tuple(p for p in scene_allowed_collisions(self, top["scene"]) if p not in allowed)
        if arm is not None:
            links = sorted({b.link for group in (*arm.link_bodies_info, arm.base_bodies_info) for b in group} | {o.name for o in attached})
            check_allowed_names(self, allowed[:from_file], links, [o.name for o in obstacles])
            margin = 0.0 if constraints is None else constraints.clearance
            check_base_link_clear(self, arm, obstacles, margin, allowed)
        seeds_given = [j for j, o in enumerate(top.get("obstacles", [])) if isinstance(o, dict) and "seeds" in o]
        automatic = self.automatic(top.get("search", {}), seeds_given)
        combinations, labels = self.search(top.get("search", {}), obstacles)
        optimizer = self.optimizer(top.get("optimizer", {}))
        references = self.references(top.get("reference", []), obstacles, combinations, labels)
        return Problem(
            source=self.file,
            robot=robot,
            time=time,
            start=start,
            goal=goal,
            knot_intervals=k,
            samples=l,
            limits=limits,
            obstacles=obstacles,
            combinations=combinations,
            labels=labels,
            optimizer=optimizer,
            references=references,
            urdf=urdf,
            self_collision=self_collision,
            constraints=constraints,
            automatic=automatic,
            allowed_collisions=allowed,
            attached=attached,
        )

    def scene_attached(self, top: Mapping, arm) -> list:
        """The ``[scene]``'s attached objects as (field, table) pairs (growpath.problem.moveit)."""
        if "scene" not in top:
            return []
        from growpath.problem.moveit import scene_attached_tables

        return scene_attached_tables(self, top["scene"], arm)

    def constraints(self, value: Any) -> Constraints:
        t = self.table(value, "constraints", CONSTRAINTS_KEYS)
        get = lambda key: t.get(key, _CONSTRAINT_DEFAULTS[key])  # noqa: E731
        return Constraints(
            joint_limits=self.boolean(get("joint_limits"), "constraints.joint_limits"),
            velocity_limits=self.boolean(get("velocity_limits"), "constraints.velocity_limits"),
            torque_limits=self.boolean(get("torque_limits"), "constraints.torque_limits"),
            clearance=self.nonnegative(get("clearance"), "constraints.clearance"),
            self_clearance=self.nonnegative(get("self_clearance"), "constraints.self_clearance"),
            tolerance=self.positive(get("tolerance"), "constraints.tolerance"),
            refine_samples=self.integer(get("refine_samples"), "constraints.refine_samples", 0,
                                        "re-solves with doubled sampling"),
        )

    def motion(self, value: Any, robot: str, dof: int, bounds=None, arm=None):
        t = self.table(value, "motion", MOTION_KEYS, MOTION_KEYS)
        time = self.positive(t["time"], "motion.time")
        start = self.state(t["start"], "motion.start", robot, dof, bounds, arm)
        goal = self.state(t["goal"], "motion.goal", robot, dof, bounds, arm, start.position)
        return time, start, goal

    def state(self, value: Any, field: str, robot: str, dof: int, bounds=None, arm=None, near=None) -> BoundaryState:
        """A boundary state; its position is a joint vector, or a frame's ``pose`` solved by IK
        (growpath.problem.pose_goal) from ``near`` (default the middle of the joint limits)."""
        t = self.table(value, field, BOUNDARY_STATE_KEYS)
        joints = f"one per joint of {robot}"
        if "position" not in t and "pose" not in t:
            raise self.fail(f"{field}.position", f"required key 'position' is missing in [{field}] "
                            "(or give pose = {frame, position, quaternion | rpy})", None)
        pose = None
        if "pose" in t:
            from growpath.problem.pose_goal import middle_of_limits, pose_positions

            start = near if near is not None or arm is None else middle_of_limits(arm)
            initial = self.vector(t["position"], f"{field}.position", dof, joints) if "position" in t else None
            position, pose = pose_positions(self, t["pose"], f"{field}.pose", arm, start, initial)
            position = frozen_array(position)
        else:
            position = self.vector(t["position"], f"{field}.position", dof, joints)
        zeros = [0.0] * dof
        velocity = self.vector(t.get("velocity", zeros), f"{field}.velocity", dof, joints)
        acceleration = self.vector(t.get("acceleration", zeros), f"{field}.acceleration", dof, joints)
        if bounds is not None:
            lower, upper = bounds
            for i, q in enumerate(position):
                lo, hi = float(lower[i]), float(upper[i])
                if not lo <= q <= hi:
                    name = arm.joint_names[i] if arm is not None else f"joint {i + 1}"
                    degrees = arm is None or arm.joint_types[i] != "prismatic"
                    unit = (lambda x: f"{x:.6g} rad ({math.degrees(x):.1f} deg)") if degrees else (lambda x: f"{x:.6g} m")
                    raise self.fail(
                        f"{field}.position[{i}]",
                        f"{name} of {robot} at {unit(q)} is outside its limits [{unit(lo)}, {unit(hi)}]: give a "
                        f"{field.split('.')[-1]} position within them",
                        float(q),
                    )
        return BoundaryState(position, velocity, acceleration, pose)

    def path(self, value: Any) -> tuple[int, int]:
        t = self.table(value, "path", PATH_KEYS, PATH_KEYS)
        k = self.integer(
            t["knot_intervals"],
            "path.knot_intervals",
            3,
            "the boundary elimination of 3 spline coefficients at each end needs k >= 3",
        )
        l = self.integer(t["samples"], "path.samples", 1, "the number of sampling intervals l")
        return k, l

    def limits(self, value: Any, robot: str, dof: int, arm=None) -> Limits:
        keys = LIMITS_KEYS
        t = self.table(value, "limits", LIMITS_KEYS, keys if arm is None else ("jerk",))
        joints = f"one per joint of {robot}"
        result = []
        for key, urdf_key in zip(keys, ("effort", "velocity", None)):
            if key in t:
                result.append(self.vector(t[key], f"limits.{key}", dof, joints, self.positive))
                continue
            defaults = getattr(arm, urdf_key)
            for i, x in enumerate(defaults):
                if not (np.isfinite(x) and x > 0.0):
                    raise self.fail(
                        f"limits.{key}",
                        f"required key {key!r} is missing in [limits], and the URDF gives no positive "
                        f"{urdf_key} limit for joint {arm.joint_names[i]!r} to default to",
                        None,
                    )
            result.append(frozen_array(defaults))
        return Limits(*result)

    def combination(self, value: Any, field: str, obstacles: Sequence[Obstacle]) -> tuple[int, ...]:
        n = len(obstacles)
        items = self.array(value, field, f"a list of {n} seed indices (one per obstacle)")
        if len(items) != n:
            raise self.fail(field, f"must have {n} seed indices (one per obstacle), not {len(items)}", value)
        result = []
        for j, (index, obs) in enumerate(zip(items, obstacles)):
            count = len(obs.seeds)
            if not is_integer(index):
                raise self.fail(f"{field}[{j}]", f"must be an integer seed index of obstacles[{j}]", index)
            if not 0 <= index < count:
                raise self.fail(
                    f"{field}[{j}]",
                    f"seed index out of range: obstacles[{j}] ({obs.name!r}) has {count} seed(s), "
                    f"indices 0..{count - 1}",
                    index,
                )
            result.append(int(index))
        return tuple(result)

    def automatic(self, value: Any, seeds_given: list[int]) -> AutomaticSearch | None:
        """The automatic search's budgets, or None when the search solves seed combinations."""
        t = self.table(value, "search", SEARCH_KEYS)
        explicit = "combinations" in t or "labels" in t
        wanted = t.get("automatic", not explicit and not seeds_given)
        if not isinstance(wanted, bool):
            raise self.fail("search.automatic", "must be true or false", wanted)
        if wanted and explicit:
            key = "combinations" if "combinations" in t else "labels"
            raise self.fail(f"search.{key}", "contradicts search.automatic = true (the automatic search makes its own seed points)", t[key])
        if wanted and seeds_given:
            raise self.fail(f"obstacles[{seeds_given[0]}].seeds", "contradicts search.automatic = true (the automatic search makes its own seed points)", None)
        if not wanted:
            for key in ("max_candidates", "time_budget"):
                if key in t:
                    raise self.fail(f"search.{key}", "is a budget of the automatic search, which this problem does not run (it gives seeds or combinations)", t[key])
            return None
        max_candidates = self.integer(t.get("max_candidates", AUTOMATIC_MAX_CANDIDATES), "search.max_candidates", 1)
        time_budget = self.positive(t.get("time_budget", AUTOMATIC_TIME_BUDGET), "search.time_budget")
        return AutomaticSearch(max_candidates, time_budget)

    def search(self, value: Any, obstacles: tuple[Obstacle, ...]):
        t = self.table(value, "search", SEARCH_KEYS)
        spec = t.get("combinations", "all")
        if isinstance(spec, str):
            if spec != "all":
                raise self.fail(
                    "search.combinations", 'must be "all" or a list of seed-index lists', spec
                )
            combinations = tuple(itertools.product(*(range(len(o.seeds)) for o in obstacles)))
            if "labels" in t:
                raise self.fail(
                    "search.labels",
                    'labels need an explicit list in search.combinations (not "all")',
                    t["labels"],
                )
            return combinations, tuple(f"combination {c + 1}" for c in range(len(combinations)))

        items = self.array(spec, "search.combinations", '"all" or a list of seed-index lists')
        if not items:
            raise self.fail("search.combinations", "must not be empty", spec)
        seen: dict[tuple[int, ...], int] = {}
        combos = []
        for c, item in enumerate(items):
            combo = self.combination(item, f"search.combinations[{c}]", obstacles)
            if combo in seen:
                raise self.fail(
                    f"search.combinations[{c}]",
                    f"duplicate combination (same as search.combinations[{seen[combo]}])",
                    item,
                )
            seen[combo] = c
            combos.append(combo)
        combinations = tuple(combos)

        if "labels" not in t:
            return combinations, tuple(f"combination {c + 1}" for c in range(len(combinations)))
        raw = t["labels"]
        labels = self.array(raw, "search.labels", "a list of strings (one per combination)")
        if len(labels) != len(combinations):
            raise self.fail(
                "search.labels",
                f"must have one label per combination ({len(combinations)}), not {len(labels)}",
                raw,
            )
        seen_labels: dict[str, int] = {}
        for c, label in enumerate(labels):
            self.string(label, f"search.labels[{c}]")
            if label in seen_labels:
                raise self.fail(
                    f"search.labels[{c}]",
                    f"duplicate label (search.labels[{seen_labels[label]}] has it too)",
                    label,
                )
            seen_labels[label] = c
        return combinations, tuple(labels)

    def optimizer(self, value: Any) -> OptimizerOptions:
        t = self.table(value, "optimizer", OPTIMIZER_KEYS)
        get = lambda key: t.get(key, _OPTIMIZER_DEFAULTS[key])  # noqa: E731
        method = get("method")
        if not isinstance(method, str) or method not in METHODS:
            raise self.fail(
                "optimizer.method", f"must be one of {', '.join(repr(m) for m in METHODS)}", method
            )
        solver = get("constrained_solver")
        if not isinstance(solver, str) or solver not in CONSTRAINED_SOLVERS:
            raise self.fail(
                "optimizer.constrained_solver",
                f"must be one of {', '.join(repr(m) for m in CONSTRAINED_SOLVERS)}",
                solver,
            )
        penalty_factor = self.positive(get("penalty_factor"), "optimizer.penalty_factor")
        if penalty_factor <= 1.0:
            raise self.fail(
                "optimizer.penalty_factor",
                "must be greater than 1 (the penalty weight w_o must grow)",
                get("penalty_factor"),
            )
        return OptimizerOptions(
            method=method,
            relative_decrease=self.positive(get("relative_decrease"), "optimizer.relative_decrease"),
            obstacle_tolerance=self.positive(get("obstacle_tolerance"), "optimizer.obstacle_tolerance"),
            penalty_factor=penalty_factor,
            initial_penalty_ratio=self.positive(
                get("initial_penalty_ratio"), "optimizer.initial_penalty_ratio"
            ),
            max_bfgs_runs=self.integer(get("max_bfgs_runs"), "optimizer.max_bfgs_runs", 1),
            max_line_searches=self.integer(
                get("max_line_searches"), "optimizer.max_line_searches", 1
            ),
            constrained_solver=solver,
            threads=self.integer(get("threads"), "optimizer.threads", 0, "0 = all cores"),
        )

    def references(self, value: Any, obstacles, combinations, labels) -> tuple[Reference, ...]:
        items = self.array(value, "reference", "an array of tables ([[reference]])")
        result = []
        seen: dict[tuple[int, ...], int] = {}
        for r, item in enumerate(items):
            field = f"reference[{r}]"
            t = self.table(item, field, REFERENCE_KEYS, ("combination",))
            combo = self.combination(t["combination"], f"{field}.combination", obstacles)
            if combo not in combinations:
                raise self.fail(
                    f"{field}.combination",
                    "is not one of the combinations in search.combinations",
                    t["combination"],
                )
            if combo in seen:
                raise self.fail(
                    f"{field}.combination",
                    f"duplicate reference for this combination (reference[{seen[combo]}] has it)",
                    t["combination"],
                )
            seen[combo] = r
            label = (
                self.string(t["label"], f"{field}.label")
                if "label" in t
                else labels[combinations.index(combo)]
            )
            j_d = self.nonnegative(t["J_d"], f"{field}.J_d") if "J_d" in t else None
            j_o = self.nonnegative(t["J_o"], f"{field}.J_o") if "J_o" in t else None
            runs = self.integer(t["bfgs_runs"], f"{field}.bfgs_runs", 1) if "bfgs_runs" in t else None
            searches = None
            if "line_searches" in t:
                raw = self.array(t["line_searches"], f"{field}.line_searches", "a list of integers")
                searches = tuple(
                    self.integer(x, f"{field}.line_searches[{i}]", 0) for i, x in enumerate(raw)
                )
                if runs is not None and len(searches) != runs:
                    raise self.fail(
                        f"{field}.line_searches",
                        f"must have one count per BFGS run (bfgs_runs = {runs}), not {len(searches)}",
                        t["line_searches"],
                    )
            result.append(Reference(combo, label, j_d, j_o, runs, searches))
        return tuple(result)
