"""Problem files: a planning problem as TOML, loaded and validated into frozen dataclasses.

A problem file describes one fixed-time point-to-point motion of a built-in robot amid convex
obstacles, the spline discretisation, the actuator limits that weight the dynamic performance
index J_d, the seed-point candidates of the obstacles and which combinations of them the global
search solves, the optimiser settings, and optionally published numbers to print beside ours.
``examples/park1997.toml`` (the example of section 5 of Park 1997) is a complete instance.

Format
------
Units are SI: metres, radians (metres for prismatic joints), seconds. Per-joint vectors have one
entry per joint of the robot; points have three entries ``[x, y, z]``. Integers are accepted
where a float is expected, booleans never are, and ``nan``/``inf`` are rejected everywhere.
Unknown keys are errors at every level (so a misspelt optional key cannot silently fall back to
its default)::

    [robot]
    builtin = "park3r"                 # a built-in robot (see BUILTIN_ROBOT_DOF), or instead:
    # urdf = "arm/robot.urdf"          # a URDF file, relative to the problem file; with
    # tip = "tool0"                    #   required: the last link of the chain
    # base = "base_link"               #   optional, default the URDF's root link
    # package_dirs = ["arm/share"]     #   optional: folders for package:// paths (relative to the
    #                                  #   problem file); each holds package folders, or is one
    # urdf_package = "example-robot-data"  # optional: the urdf path is inside the data folder
    #                                  #   share/<name> of this installed Python package (which is
    #                                  #   then also the default package dir)
    # max_vertices = 256               #   optional, integer >= 8: vertex budget of each collision
    #                                  #   polytope (see growpath.urdf)
    # srdf = "arm/robot.srdf"          #   optional: an SRDF whose <disable_collisions> pairs are
    #                                  #   not checked for self-collision (relative to the problem
    #                                  #   file, or inside the urdf_package data folder)
    # self_collision = true            # optional boolean: check every non-adjacent link pair (not
    #                                  #   disabled by the SRDF) for self-collision; default true
    #                                  #   for a URDF robot, false for a built-in one (the paper)
    # locked_joints = { panda_finger_joint1 = 0.04 }   # optional: joints off the chain held at
    #                                  #   these values (within their limits); the others at 0,
    #                                  #   or at their limit nearest 0; mimic joints follow their
    #                                  #   master and take no value of their own (growpath.urdf)

    [motion]
    time = 1.0                         # required; T > 0 (s)
    [motion.start]
    position = [-1.3962634015954636, -0.7853981633974483, -0.7853981633974483]  # required (rad, m)
    velocity = [0.0, 0.0, 0.0]         # optional, default zeros (rad/s)
    acceleration = [0.0, 0.0, 0.0]     # optional, default zeros (rad/s^2)
    [motion.goal]
    position = [1.3962634015954636, 0.7853981633974483, 0.7853981633974483]     # same keys

    [path]
    knot_intervals = 20                # required; k, integer >= 3 (the boundary conditions
                                       # eliminate 3 spline coefficients at each end, so k >= 3)
    samples = 100                      # required; l, integer >= 1 (samples t_m = m T / l, m = 0..l)

    [limits]                           # required; actuator maxima tau^c, omega^c, zeta^c:
    torque = [1000.0, 1000.0, 200.0]   #   one positive value per joint (N m or N)
    velocity = [12.0, 12.0, 12.0]      #   (rad/s or m/s)
    jerk = [1000.0, 1000.0, 1000.0]    #   (rad/s^3 or m/s^3)
                                       # a URDF robot may omit torque (default: the joints'
                                       # effort limits) and velocity (their velocity limits)

    [[obstacles]]                      # optional, any number of convex obstacles
    name = "obstacle 1"                # optional, default "obstacle N" (N = 1, 2, ...); unique
    box = { centre = [0.4722, -0.4308, 0.09835], size = [0.3, 0.3, 0.3], rpy = [0.0, 0.0, 0.0] }
    # or instead of box:  polytope = { vertices = [[x, y, z], ...] }   (>= 4, base-frame coordinates)
    #   sphere = { centre = [x, y, z], radius = r }
    #   capsule = { a = [x, y, z], b = [x, y, z], radius = r }     (points within r of the segment, a != b)
    #   cylinder = { centre = [x, y, z], axis = [x, y, z], half_length = h, radius = r }
    #                                  # (axis any non-zero vector; the solid of length 2 h along it)
    #   mesh = { file = "fixture.stl", scale = 1.0, pose = { position = [x, y, z], rpy = [r, p, y] },
    #            threshold = 0.05 }    # a closed triangle mesh (any format trimesh reads) inside the
    #                                  # problem file's folder: its hull if convex, else its CoACD
    #                                  # pieces name, name/1, ... (growpath.mesh_obstacle; no seeds)
    seeds = [[-0.1, -0.1, 0.1], [0.1, 0.1, -0.1]]   # optional, default [[0, 0, 0]]

    [scene]                            # optional: more obstacles from a MoveIt planning scene
    moveit = "cell.scene.yaml"         # moveit_msgs/PlanningScene YAML inside the problem file's
                                       # folder; its objects follow the [[obstacles]], named by
                                       # their ids (growpath.moveit_scene)
    # base_frame = "world"             # optional: a frame_id that means the robot's base frame

    [search]                           # optional
    combinations = "all"               # default: every combination of seeds (Cartesian product of
                                       # the obstacles' seed lists, last obstacle varying fastest);
                                       # or an explicit list of index lists, one seed index per
                                       # obstacle: [[0, 0], [1, 1], [0, 1], [1, 0]]
    labels = ["global", "local (1)", "local (2)", "local (3)"]
                                       # optional, one unique label per combination, only with an
                                       # explicit list; default "combination 1", "combination 2", ...

    [optimizer]                        # optional; every key optional, defaults shown
    method = "fast"                    # "fast" (exact gradient, Brent's line search to 1e-3) or
                                       # "paper" (central finite differences, golden section)
    relative_decrease = 1e-12          # > 0, BFGS stop rule (11): (J^{i-1} - J^i)/J^{i-1} <= this
    obstacle_tolerance = 1e-5          # > 0, penalty loop (12): stop when J_o <= this (m^2)
    penalty_factor = 100.0             # > 1, w_o is multiplied by this after each BFGS run
    initial_penalty_ratio = 100.0      # > 0, initial w_o such that w_o J_o = ratio * J_d
                                       # at the initial guess
    max_bfgs_runs = 8                  # integer >= 1
    max_line_searches = 2000           # integer >= 1, per BFGS run
    threads = 0                        # integer >= 0, 0 = all cores

    [constraints]                      # optional: hard constraints at every sample (the augmented-
                                       # Lagrangian mode; without this section the paper's
                                       # penalty loop runs, unchanged); every key optional
    joint_limits = true                # the robot's joint position limits (URDF / built-in)
    velocity_limits = true             # |qd_i| <= limits.velocity[i]
    torque_limits = true               # |tau_i| <= limits.torque[i]
    clearance = 0.0                    # >= 0 (m): Euclidean distance >= clearance for every
                                       # link body / obstacle and self-collision body pair
    tolerance = 1e-6                   # > 0: feasibility tolerance of the scaled constraints
    refine_samples = 2                 # integer >= 0: re-solves with l doubled (up to this many
                                       # times) when the certificate finds an overlap between samples

    [[reference]]                      # optional: published numbers printed beside ours
    combination = [0, 0]               # required; one of the search combinations, at most one
                                       # reference per combination
    label = "global"                   # optional, default the combination's label
    J_d = 0.214                        # optional, >= 0
    J_o = 1.46e-9                      # optional, >= 0 (m^2)
    bfgs_runs = 2                      # optional, integer >= 1
    line_searches = [86, 68]           # optional, integers >= 0, one per BFGS run

URDF robots
-----------
``growpath.urdf`` reads the chain base -> tip (fixed joints folded in, collision elements turned
into conservative convex polytopes; its docstring has the details). The URDF's position limits
are checked against the start and goal positions like those of ``BUILTIN_ROBOT_JOINT_LIMITS``;
continuous joints have none. Errors in the URDF are reported as ``robot.urdf`` errors whose
message names the URDF file and element. ``Problem.to_dict()`` writes the resolved absolute
paths (and no ``urdf_package``). The base link is fixed: an obstacle that overlaps one of its
collision bodies (growth function sigma* < 1) is an ``obstacles[j]`` error naming the link.

Obstacle coordinates
--------------------
Each obstacle has its own frame, the *obstacle frame*, in which its vertices and seed points are
given; ``Obstacle.pose`` is that frame in the base frame (a 4x4 homogeneous transform).

- box: origin at the box centre, axes rotated by ``rpy`` = (roll, pitch, yaw), fixed-axis
  roll-pitch-yaw, ``R = Rz(yaw) Ry(pitch) Rx(roll)``; ``rpy`` is optional (default zeros). The
  box spans ``-size/2 .. size/2`` along each obstacle axis, and a seed point must lie strictly
  inside: ``|seed_i| < size_i / 2``.
- polytope: the convex hull of the given base-frame vertices; obstacle axes parallel to the base
  axes with the origin at the vertices' centroid (their mean). Seeds must lie strictly inside
  the hull; convexity/degeneracy of the vertex set and the seed points are checked by the native
  ``growpath._core.validate_convex_body``.
- mesh: each piece is a polytope (vertices in the base frame, as for ``polytope``) whose
  ``approximation`` records the mesh, the method, the piece count and the *deviation*: the
  largest distance of a mesh surface point from the pieces. Clearance is certified against the
  pieces; the clearance to the mesh is at least the certified clearance minus the deviation.
  ``to_dict()`` writes the pieces as polytopes with their ``approximation``, and a scene's
  objects inline as obstacles (no ``[scene]``), so a results file does not need the mesh or
  scene files.
- sphere, capsule, cylinder: exact curved bodies (the growth distance uses them as they are;
  only drawings tessellate them); obstacle axes parallel to the base axes with the origin at the
  centre (sphere, cylinder) or the midpoint of ``[a, b]`` (capsule); radii and ``half_length``
  positive. Seeds must lie strictly inside (checked by the native ``growpath._core``).

Seed points are what the global search varies: the growth distance grows each body about its
seed point, so the optimum reached depends on them (section 4 of the paper).

Errors
------
Every problem in a file raises :class:`ProblemError`, a ``ValueError`` whose message is one line
``"{file}: {field}: {what is wrong} (got {value!r})"``, for example
``examples/x.toml: motion.time: must be a positive number (got -1.0)``. ``field`` is a dotted path
with indices, e.g. ``obstacles[1].seeds[0]``; it is ``<file>`` for unreadable files and TOML
syntax errors. A missing key shows ``(got None)``.

API
---
:func:`load_problem` reads a file, :func:`problem_from_dict` validates an already parsed table
(``Problem.to_dict()`` round-trips through it, for storing a problem in a result JSON file), and
:func:`paper_example` loads the packaged copy of ``examples/park1997.toml``. All numpy arrays in
the dataclasses are float64 and read-only.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import itertools
import math
import os
import re
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from growpath.urdf import DEFAULT_MAX_VERTICES

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as _toml  # type: ignore[no-redef]

__all__ = [
    "BUILTIN_ROBOT_DOF",
    "BUILTIN_ROBOT_JOINT_LIMITS",
    "METHODS",
    "OBSTACLE_KINDS",
    "ProblemError",
    "BoundaryState",
    "Obstacle",
    "Limits",
    "OptimizerOptions",
    "Constraints",
    "Reference",
    "Problem",
    "UrdfSource",
    "load_problem",
    "problem_from_dict",
    "paper_example",
]

#: Joint count of each built-in robot (the robots themselves live in the Rust crate; this table
#: keeps problem validation independent of the native build).
BUILTIN_ROBOT_DOF: dict[str, int] = {"park3r": 3}

#: Joint limits of each built-in robot: None (no limits) or a pair (lower, upper) of per-joint
#: sequences; start and goal positions must satisfy lower <= q <= upper.
BUILTIN_ROBOT_JOINT_LIMITS: dict[str, tuple[Sequence[float], Sequence[float]] | None] = {
    "park3r": None
}

#: The optimiser methods.
METHODS = ("fast", "paper")

_OPTIMIZER_DEFAULTS: dict[str, Any] = {
    "method": "fast",
    "relative_decrease": 1e-12,
    "obstacle_tolerance": 1e-5,
    "penalty_factor": 100.0,
    "initial_penalty_ratio": 100.0,
    "max_bfgs_runs": 8,
    "max_line_searches": 2000,
    "threads": 0,
}

_PAPER_EXAMPLE = "park1997.toml"

#: The obstacle shapes of a problem file, each a key of an ``[[obstacles]]`` table.
OBSTACLE_KINDS = ("box", "polytope", "sphere", "capsule", "cylinder")

#: The keys (all required) of each curved obstacle's table.
_CURVED_KEYS = {
    "sphere": ("centre", "radius"),
    "capsule": ("a", "b", "radius"),
    "cylinder": ("centre", "axis", "half_length", "radius"),
}

#: What "strictly inside" means for each curved obstacle (formatted with its parameters).
_CURVED_INSIDE = {
    "sphere": "distance from the centre < {radius:g}",
    "capsule": "distance from the segment [a, b] < {radius:g}",
    "cylinder": "|s| < {half_length:g} along the axis and distance from the axis < {radius:g}",
}


# --------------------------------------------------------------------------------------------
# Errors


class ProblemError(ValueError):
    """An invalid problem: ``"{file}: {field}: {what} (got {value!r})"``, always one line."""

    def __init__(self, file: str, field: str, what: str, value: Any = None):
        self.file = str(file)
        self.field = str(field)
        self.what = _one_line(str(what))
        self.value = value
        super().__init__(f"{self.file}: {self.field}: {self.what} (got {_one_line(repr(value))})")


def _one_line(text: str) -> str:
    return " ".join(text.split())


# --------------------------------------------------------------------------------------------
# Dataclasses


def _frozen_array(values: Any, shape: tuple[int | None, ...] | None = None) -> np.ndarray:
    arr = np.array(values, dtype=np.float64)
    if shape is not None:
        assert arr.ndim == len(shape) and all(
            s is None or s == n for s, n in zip(shape, arr.shape)
        ), (arr.shape, shape)
    arr.setflags(write=False)
    return arr


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.shape == b.shape
            and bool(np.array_equal(a, b))
        )
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        return _dataclass_eq(a, b)
    return type(a) is type(b) and a == b


def _dataclass_eq(a: Any, b: Any) -> bool:
    if type(a) is not type(b):
        return False
    return all(
        _same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a)
    )


class _ArrayEq:
    """Field-wise equality that compares numpy arrays by value (dataclass eq cannot)."""

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return _dataclass_eq(self, other)

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class BoundaryState(_ArrayEq):
    """Joint position, velocity and acceleration at t = 0 or t = T, each of shape (dof,)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


@dataclass(frozen=True, eq=False)
class Obstacle(_ArrayEq):
    """A convex obstacle of ``kind`` "box", "polytope", "sphere", "capsule" or "cylinder".

    ``vertices`` (V, 3) and ``seeds`` (S, 3) are in obstacle coordinates, ``pose`` (4, 4) is the
    obstacle frame in the base frame. ``size`` (3,) is the box's edge lengths (None for other
    kinds), ``rpy`` (3,) its roll-pitch-yaw (None for other kinds). ``base_vertices`` (V, 3)
    are the vertices in the base frame (for a polytope exactly as given in the file). Curved
    obstacles have no vertices (V = 0); ``parameters`` holds their table as in the file (base
    frame; tuples and floats; not to be modified), None for boxes and polytopes. :meth:`body_spec` is the
    exact body for ``growpath._core``.
    """

    name: str
    kind: str
    vertices: np.ndarray
    pose: np.ndarray
    seeds: np.ndarray
    size: np.ndarray | None
    rpy: np.ndarray | None
    base_vertices: np.ndarray
    parameters: dict[str, Any] | None = None
    #: for a polytope standing in for another shape (a mesh piece, a cone): what it approximates
    #: and how closely (growpath.mesh_obstacle); None otherwise
    approximation: dict[str, Any] | None = None

    @property
    def centre(self) -> np.ndarray:
        """The obstacle frame's origin in the base frame (box or sphere or cylinder centre,
        polytope centroid, capsule midpoint)."""
        return self.pose[:3, 3]

    def body_spec(self, seed: Sequence[float] | None = None) -> dict[str, Any]:
        """The exact body as a ``growpath._core`` body spec (a dict) in obstacle coordinates,
        grown about ``seed`` (default the first seed candidate)."""
        seed = [float(x) for x in (self.seeds[0] if seed is None else seed)]
        if self.parameters is None:
            return {"type": "polytope", "vertices": self.vertices.tolist(), "seed": seed}
        local = dict(self.parameters)
        origin = self.centre
        for key in ("centre", "a", "b"):
            if key in local:
                local[key] = (np.asarray(local[key]) - origin).tolist()
        if "axis" in local:
            local["axis"] = list(local["axis"])
        return {"type": self.kind, **local, "seed": seed}

    def seed_in_base(self, index: int) -> np.ndarray:
        """Seed point ``index`` in base-frame coordinates."""
        return self.pose[:3, :3] @ self.seeds[index] + self.pose[:3, 3]


@dataclass(frozen=True, eq=False)
class Limits(_ArrayEq):
    """Actuator maxima tau^c, omega^c, zeta^c, each of shape (dof,), all positive."""

    torque: np.ndarray
    velocity: np.ndarray
    jerk: np.ndarray


@dataclass(frozen=True)
class OptimizerOptions:
    """Settings of the penalty loop (12) around BFGS; see the module docstring."""

    method: str = "fast"
    relative_decrease: float = 1e-12
    obstacle_tolerance: float = 1e-5
    penalty_factor: float = 100.0
    initial_penalty_ratio: float = 100.0
    max_bfgs_runs: int = 8
    max_line_searches: int = 2000
    threads: int = 0


@dataclass(frozen=True)
class Constraints:
    """Hard constraints of the augmented-Lagrangian mode; see the module docstring."""

    joint_limits: bool = True
    velocity_limits: bool = True
    torque_limits: bool = True
    clearance: float = 0.0
    tolerance: float = 1e-6
    refine_samples: int = 2


_CONSTRAINT_DEFAULTS = dataclasses.asdict(Constraints())


@dataclass(frozen=True)
class Reference:
    """Published numbers for one combination (None where not given)."""

    combination: tuple[int, ...]
    label: str
    J_d: float | None
    J_o: float | None
    bfgs_runs: int | None
    line_searches: tuple[int, ...] | None


@dataclass(frozen=True)
class UrdfSource:
    """Where a URDF robot comes from: absolute paths, the chain's end links, the vertex budget."""

    file: str
    package_dirs: tuple[str, ...]
    base: str | None
    tip: str
    max_vertices: int = DEFAULT_MAX_VERTICES
    srdf: str | None = None  #: absolute path of the SRDF, if any
    locked_joints: tuple[tuple[str, float], ...] = ()  #: joints off the chain and their values

    def load(self):
        """The :class:`growpath.urdf.UrdfRobot` (cached)."""
        from growpath.urdf import load_urdf

        return load_urdf(self.file, tip=self.tip, base=self.base, package_dirs=self.package_dirs,
                         max_vertices=self.max_vertices, locked_joints=dict(self.locked_joints))


@dataclass(frozen=True, eq=False)
class Problem(_ArrayEq):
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

    def self_collision_pairs(self) -> list[tuple[int, int]]:
        """Link index pairs (a, b), a < b, checked for self-collision: none unless
        ``self_collision``; else every non-adjacent pair with collision bodies, minus the pairs
        the SRDF disables (``growpath.urdf.UrdfRobot.self_collision_pairs``)."""
        if not self.self_collision:
            return []
        if self.urdf is None:
            return [(a, b) for a in range(self.dof) for b in range(a + 2, self.dof)]
        from growpath.urdf import read_srdf_disabled

        disabled = read_srdf_disabled(self.urdf.srdf) if self.urdf.srdf else set()
        return self.urdf.load().self_collision_pairs(disabled)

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
            return {
                "position": vec(s.position),
                "velocity": vec(s.velocity),
                "acceleration": vec(s.acceleration),
            }

        obstacles = []
        for obs in self.obstacles:
            entry: dict[str, Any] = {"name": obs.name}
            if obs.kind == "box":
                assert obs.size is not None and obs.rpy is not None
                entry["box"] = {
                    "centre": vec(obs.pose[:3, 3]),
                    "size": vec(obs.size),
                    "rpy": vec(obs.rpy),
                }
            elif obs.kind == "polytope":
                entry["polytope"] = {"vertices": vec(obs.base_vertices)}
                if obs.approximation is not None:
                    entry["approximation"] = dict(obs.approximation)
            else:
                assert obs.parameters is not None
                entry[obs.kind] = {k: list(v) if isinstance(v, tuple) else v for k, v in obs.parameters.items()}
            entry["seeds"] = vec(obs.seeds)
            obstacles.append(entry)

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
            "robot": {"builtin": self.robot} if self.urdf is None else {
                key: value for key, value in (
                    ("urdf", self.urdf.file), ("package_dirs", list(self.urdf.package_dirs)),
                    ("base", self.urdf.base), ("tip", self.urdf.tip),
                    ("max_vertices", self.urdf.max_vertices), ("srdf", self.urdf.srdf)) if value is not None},
            "motion": {"time": self.time, "start": state(self.start), "goal": state(self.goal)},
            "path": {"knot_intervals": self.knot_intervals, "samples": self.samples},
            "limits": {
                "torque": vec(self.limits.torque),
                "velocity": vec(self.limits.velocity),
                "jerk": vec(self.limits.jerk),
            },
            "obstacles": obstacles,
            "search": {
                "combinations": [list(c) for c in self.combinations],
                "labels": list(self.labels),
            },
            "optimizer": dataclasses.asdict(self.optimizer),
        }
        if references:
            data["reference"] = references
        if self.urdf is not None and self.urdf.locked_joints:
            data["robot"]["locked_joints"] = dict(self.urdf.locked_joints)
        if self.self_collision != (self.urdf is not None):
            data["robot"]["self_collision"] = self.self_collision
        if self.constraints is not None:
            data["constraints"] = dataclasses.asdict(self.constraints)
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


_MISSING = object()


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(
        x, (bool, np.bool_)
    )


def _is_integer(x: Any) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_))


def _is_list(x: Any) -> bool:
    return isinstance(x, (list, tuple, np.ndarray))


def _as_list(x: Any) -> list:
    return x.tolist() if isinstance(x, np.ndarray) else list(x)


def _translation(origin: np.ndarray) -> np.ndarray:
    """The 4x4 pose of a frame with the base axes at ``origin``."""
    pose = np.eye(4)
    pose[:3, 3] = origin
    return pose


def _rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx


class _Parser:
    def __init__(self, file: str):
        self.file = file

    # ---- primitives ----------------------------------------------------------------------

    def fail(self, field: str, what: str, value: Any = None) -> ProblemError:
        return ProblemError(self.file, field, what, value)

    def table(self, value: Any, field: str, allowed: Sequence[str], required: Sequence[str] = ()):
        where = f"in [{field}]" if field else "at the top level"
        if not isinstance(value, Mapping):
            raise self.fail(field or "<document>", "must be a table", value)
        for key in value:
            if key not in allowed:
                name = f"{field}.{key}" if field else str(key)
                raise self.fail(
                    name,
                    f"unknown key {key!r} {where} (allowed: {', '.join(allowed)})",
                    value[key],
                )
        for key in required:
            if key not in value:
                name = f"{field}.{key}" if field else key
                raise self.fail(name, f"required key {key!r} is missing {where}", None)
        return value

    def number(self, value: Any, field: str) -> float:
        if not _is_number(value):
            raise self.fail(field, "must be a number", value)
        try:
            x = float(value)
        except OverflowError:
            x = math.inf
        if not math.isfinite(x):
            raise self.fail(field, "must be a finite number (nan and inf are not allowed)", value)
        return x

    def positive(self, value: Any, field: str) -> float:
        x = self.number(value, field)
        if x <= 0.0:
            raise self.fail(field, "must be a positive number", value)
        return x

    def nonnegative(self, value: Any, field: str) -> float:
        x = self.number(value, field)
        if x < 0.0:
            raise self.fail(field, "must be a non-negative number", value)
        return x

    def integer(self, value: Any, field: str, minimum: int, why: str = "") -> int:
        why = f" ({why})" if why else ""
        if not _is_integer(value):
            raise self.fail(field, f"must be an integer >= {minimum}{why}", value)
        if value < minimum:
            raise self.fail(field, f"must be an integer >= {minimum}{why}", value)
        return int(value)

    def string(self, value: Any, field: str) -> str:
        if not isinstance(value, str):
            raise self.fail(field, "must be a string", value)
        if not value.strip():
            raise self.fail(field, "must be a non-empty string", value)
        return value

    def array(self, value: Any, field: str, what: str = "a list") -> list:
        if not _is_list(value):
            raise self.fail(field, f"must be {what}", value)
        return _as_list(value)

    def vector(self, value: Any, field: str, n: int, what: str, check=None) -> np.ndarray:
        """A list of n finite numbers; ``what`` says what the entries are (for the length error)."""
        items = self.array(value, field, f"a list of {n} numbers ({what})")
        if len(items) != n:
            raise self.fail(field, f"must have {n} entries ({what}), not {len(items)}", value)
        check = check or self.number
        return _frozen_array([check(x, f"{field}[{i}]") for i, x in enumerate(items)])

    def point(self, value: Any, field: str) -> np.ndarray:
        return self.vector(value, field, 3, "x, y, z")

    def points(self, value: Any, field: str, minimum: int, what: str) -> np.ndarray:
        items = self.array(value, field, f"a list of [x, y, z] points ({what})")
        if len(items) < minimum:
            noun = "point" if minimum == 1 else "points"
            raise self.fail(field, f"must have at least {minimum} {noun} ({what}), not {len(items)}", value)
        return _frozen_array([self.point(p, f"{field}[{i}]") for i, p in enumerate(items)])

    # ---- sections ------------------------------------------------------------------------

    def problem(self, data: Any) -> Problem:
        top = self.table(
            data,
            "",
            ("robot", "motion", "path", "limits", "obstacles", "scene", "search", "optimizer", "constraints", "reference"),
            ("robot", "motion", "path", "limits"),
        )
        robot, dof, bounds, urdf, arm = self.robot(top["robot"])
        self_collision = self.boolean(top["robot"].get("self_collision", urdf is not None), "robot.self_collision")
        constraints = self.constraints(top["constraints"]) if "constraints" in top else None
        time, start, goal = self.motion(top["motion"], robot, dof, bounds, arm)
        k, l = self.path(top["path"])
        limits = self.limits(top["limits"], robot, dof, arm)
        obstacles = self.obstacles(top.get("obstacles", []), self.scene(top["scene"], arm) if "scene" in top else [])
        if arm is not None:
            self.base_link_clear(arm, obstacles)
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
        )

    def boolean(self, value: Any, field: str) -> bool:
        if not isinstance(value, (bool, np.bool_)):
            raise self.fail(field, "must be a boolean (true or false)", value)
        return bool(value)

    def constraints(self, value: Any) -> Constraints:
        t = self.table(value, "constraints", tuple(_CONSTRAINT_DEFAULTS))
        get = lambda key: t.get(key, _CONSTRAINT_DEFAULTS[key])  # noqa: E731
        return Constraints(
            joint_limits=self.boolean(get("joint_limits"), "constraints.joint_limits"),
            velocity_limits=self.boolean(get("velocity_limits"), "constraints.velocity_limits"),
            torque_limits=self.boolean(get("torque_limits"), "constraints.torque_limits"),
            clearance=self.nonnegative(get("clearance"), "constraints.clearance"),
            tolerance=self.positive(get("tolerance"), "constraints.tolerance"),
            refine_samples=self.integer(get("refine_samples"), "constraints.refine_samples", 0,
                                        "re-solves with doubled sampling"),
        )

    def robot(self, value: Any):
        """(name, dof, joint bounds or None, UrdfSource or None, UrdfRobot or None)."""
        if not isinstance(value, Mapping):
            raise self.fail("robot", "must be a table", value)
        if "builtin" in value and "urdf" in value:
            raise self.fail("robot", "needs exactly one of the keys 'builtin' and 'urdf'", sorted(value))
        if "urdf" in value or "urdf_package" in value and "builtin" not in value:
            return self.urdf_robot(value)
        if "builtin" not in value:
            raise self.fail("robot.builtin", "required key 'builtin' is missing in [robot] (or give 'urdf' "
                            "and 'tip' for a URDF robot)", None)
        t = self.table(value, "robot", ("builtin", "self_collision"), ("builtin",))
        name = t["builtin"]
        known = ", ".join(repr(k) for k in BUILTIN_ROBOT_DOF)
        if not isinstance(name, str):
            raise self.fail("robot.builtin", f"must be the name of a built-in robot ({known})", name)
        if name not in BUILTIN_ROBOT_DOF:
            raise self.fail("robot.builtin", f"unknown built-in robot (known: {known})", name)
        return name, BUILTIN_ROBOT_DOF[name], BUILTIN_ROBOT_JOINT_LIMITS.get(name), None, None

    def urdf_robot(self, value: Mapping):
        keys = ("urdf", "tip", "base", "package_dirs", "urdf_package", "max_vertices", "srdf", "self_collision",
                "locked_joints")
        t = self.table(value, "robot", keys, ("urdf", "tip"))
        here = os.path.dirname(os.path.abspath(self.file)) if os.path.exists(self.file) else os.getcwd()
        relative = self.string(t["urdf"], "robot.urdf")
        root, dirs = here, []
        if "urdf_package" in t:
            package = self.string(t["urdf_package"], "robot.urdf_package")
            from growpath.urdf import package_data_dir

            try:
                root = package_data_dir(package)
            except ValueError as exc:
                raise self.fail("robot.urdf_package", str(exc), package) from None
            dirs = [root]
        file = os.path.normpath(os.path.join(root, relative))
        if "package_dirs" in t:
            items = self.array(t["package_dirs"], "robot.package_dirs", "a list of folder paths")
            dirs = [os.path.normpath(os.path.join(here, self.string(d, f"robot.package_dirs[{i}]")))
                    for i, d in enumerate(items)]
        tip = self.string(t["tip"], "robot.tip")
        base = self.string(t["base"], "robot.base") if "base" in t else None
        max_vertices = self.integer(t.get("max_vertices", DEFAULT_MAX_VERTICES), "robot.max_vertices", 8,
                                    "vertex budget of each collision polytope")
        srdf = None
        if "srdf" in t:
            srdf = os.path.normpath(os.path.join(root, self.string(t["srdf"], "robot.srdf")))
            from growpath.urdf import UrdfError as _SrdfError, read_srdf_disabled

            try:
                read_srdf_disabled(srdf)
            except _SrdfError as exc:
                raise self.fail("robot.srdf", str(exc), t["srdf"]) from None
        locked = {}
        raw_locked = t.get("locked_joints", {})
        if not isinstance(raw_locked, Mapping):
            raise self.fail("robot.locked_joints", "must be a table of joint names and values", raw_locked)
        for name, x in raw_locked.items():
            locked[str(name)] = self.number(x, f"robot.locked_joints.{name}")
        source = UrdfSource(file, tuple(dirs), base, tip, max_vertices, srdf, tuple(sorted(locked.items())))
        try:
            from growpath.urdf import UrdfError
        except ImportError as exc:  # pragma: no cover - optional dependencies missing
            raise self.fail("robot.urdf", f"URDF robots need the optional packages yourdfpy, trimesh, lxml "
                            f"and scipy (pip install 'growpath[urdf]'): {exc}", relative) from None
        from growpath.urdf import LockedJointError

        try:
            arm = source.load()
        except LockedJointError as exc:
            raise self.fail(f"robot.locked_joints.{exc.joint}", str(exc), locked.get(exc.joint)) from None
        except UrdfError as exc:
            field = "robot.tip" if "tip link" in exc.what else "robot.base" if "base link" in exc.what else "robot.urdf"
            raise self.fail(field, str(exc), {"robot.tip": tip, "robot.base": base}.get(field, relative)) from None
        except ImportError as exc:  # pragma: no cover - optional dependencies missing
            raise self.fail("robot.urdf", f"URDF robots need the optional packages yourdfpy, trimesh, lxml "
                            f"and scipy (pip install 'growpath[urdf]'): {exc}", relative) from None
        return arm.name, arm.dof, (arm.lower.tolist(), arm.upper.tolist()), source, arm

    def motion(self, value: Any, robot: str, dof: int, bounds=None, arm=None):
        t = self.table(value, "motion", ("time", "start", "goal"), ("time", "start", "goal"))
        time = self.positive(t["time"], "motion.time")
        start = self.state(t["start"], "motion.start", robot, dof, bounds, arm)
        goal = self.state(t["goal"], "motion.goal", robot, dof, bounds, arm, start.position)
        return time, start, goal

    def state(self, value: Any, field: str, robot: str, dof: int, bounds=None, arm=None, near=None) -> BoundaryState:
        """A boundary state; its position is a joint vector, or a tool ``pose`` solved by IK
        (growpath.pose_goal) from ``near`` (default the middle of the joint limits)."""
        t = self.table(value, field, ("position", "pose", "velocity", "acceleration"))
        joints = f"one per joint of {robot}"
        if "position" in t and "pose" in t:
            raise self.fail(field, "give either position (joint values) or pose (a frame's pose), not both", sorted(t))
        if "position" not in t and "pose" not in t:
            raise self.fail(f"{field}.position", f"required key 'position' is missing in [{field}] "
                            "(or give pose = {frame, position, quaternion | rpy})", None)
        if "pose" in t:
            from growpath.pose_goal import middle_of_limits, pose_positions

            start = near if near is not None or arm is None else middle_of_limits(arm)
            position = _frozen_array(pose_positions(self, t["pose"], f"{field}.pose", arm, start))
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
                    raise self.fail(
                        f"{field}.position[{i}]",
                        f"outside the limits [{lo!r}, {hi!r}] of joint {i + 1} of {robot}",
                        float(q),
                    )
        return BoundaryState(position, velocity, acceleration)

    def path(self, value: Any) -> tuple[int, int]:
        t = self.table(value, "path", ("knot_intervals", "samples"), ("knot_intervals", "samples"))
        k = self.integer(
            t["knot_intervals"],
            "path.knot_intervals",
            3,
            "the boundary elimination of 3 spline coefficients at each end needs k >= 3",
        )
        l = self.integer(t["samples"], "path.samples", 1, "the number of sampling intervals l")
        return k, l

    def limits(self, value: Any, robot: str, dof: int, arm=None) -> Limits:
        keys = ("torque", "velocity", "jerk")
        t = self.table(value, "limits", keys, keys if arm is None else ("jerk",))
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
            result.append(_frozen_array(defaults))
        return Limits(*result)

    def obstacles(self, value: Any, scene: Sequence[tuple[str, dict]] = ()) -> tuple[Obstacle, ...]:
        """The [[obstacles]] (a mesh entry gives one obstacle per convex piece), then those of
        the [scene] (``(field, obstacle table)`` pairs)."""
        items = self.array(value, "obstacles", "an array of tables ([[obstacles]])")
        tables: list[tuple[str, Any]] = []
        for i, item in enumerate(items):
            if isinstance(item, Mapping) and "mesh" in item and not any(k in item for k in OBSTACLE_KINDS):
                tables += [(f"obstacles[{i}]", entry) for entry in self.mesh_obstacle(item, i)]
            else:
                tables.append((f"obstacles[{i}]", item))
        tables += list(scene)
        result: list[Obstacle] = []
        names: dict[str, str] = {}
        for i, (field, item) in enumerate(tables):
            obs = self.obstacle(item, i, field)
            if obs.name in names:
                raise self.fail(
                    f"{field}.name",
                    f"duplicate obstacle name ({names[obs.name]} has it too)",
                    obs.name,
                )
            names[obs.name] = field
            result.append(obs)
        return tuple(result)

    def mesh_obstacle(self, value: Mapping, i: int) -> list[dict]:
        """The obstacle tables of one ``mesh = {...}`` entry (growpath.mesh_obstacle)."""
        from growpath.mesh_obstacle import mesh_obstacles

        field = f"obstacles[{i}]"
        t = self.table(value, field, ("name", "mesh"), ("mesh",))
        name = self.string(t["name"], f"{field}.name") if "name" in t else f"obstacle {i + 1}"
        return mesh_obstacles(self, t["mesh"], name, field, self.folder())

    def folder(self) -> str:
        """The problem file's folder (the working directory for a problem without a file)."""
        return os.path.dirname(os.path.abspath(self.file)) if os.path.exists(self.file) else os.getcwd()

    def scene(self, value: Any, arm) -> list[tuple[str, dict]]:
        """The obstacle tables of a MoveIt planning scene (growpath.moveit_scene)."""
        from growpath.moveit_scene import SceneError, scene_obstacles
        from growpath.mesh_obstacle import MeshError, resolve_inside

        t = self.table(value, "scene", ("moveit", "base_frame"), ("moveit",))
        relative = self.string(t["moveit"], "scene.moveit")
        frames = {"": np.eye(4)}
        if arm is not None:
            frames.update({link: np.asarray(pose) for link, group, pose in arm.link_frames if group == -1})
        if "base_frame" in t:
            frames[self.string(t["base_frame"], "scene.base_frame")] = np.eye(4)
        try:
            path = resolve_inside(relative, self.folder())
            tables = scene_obstacles(path, frames)
        except MeshError as exc:
            raise self.fail("scene.moveit", str(exc).replace("mesh file", "scene file"), relative) from None
        except SceneError as exc:
            raise self.fail("scene.moveit", str(exc), relative) from None
        return [(f"scene.moveit object {entry['name']!r}", entry) for entry in tables]

    def obstacle(self, value: Any, i: int, field: str | None = None) -> Obstacle:
        field = field or f"obstacles[{i}]"
        t = self.table(value, field, ("name", *OBSTACLE_KINDS, "mesh", "seeds", "approximation"))
        approximation = None
        if "approximation" in t:
            approximation = dict(self.table(t["approximation"], f"{field}.approximation",
                                            ("source", "method", "piece", "pieces", "deviation", "outside")))
            if "polytope" not in t:
                raise self.fail(f"{field}.approximation", "only a polytope can stand in for another shape", approximation)
            for key in ("deviation", "outside"):
                if key in approximation:
                    approximation[key] = self.nonnegative(approximation[key], f"{field}.approximation.{key}")
        name = self.string(t["name"], f"{field}.name") if "name" in t else f"obstacle {i + 1}"
        shapes = (*OBSTACLE_KINDS, "mesh")
        kinds = [k for k in shapes if k in t]
        if len(kinds) != 1:
            listed = ", ".join(repr(k) for k in shapes[:-1]) + f" and {shapes[-1]!r}"
            raise self.fail(field, f"needs exactly one of the keys {listed}", sorted(kinds))
        seeds_raw = t.get("seeds", [[0.0, 0.0, 0.0]])
        seeds = self.points(seeds_raw, f"{field}.seeds", 1, "seed points in obstacle coordinates")
        kind = kinds[0]
        build = {"box": self.box_obstacle, "polytope": self.polytope_obstacle}.get(kind, self.curved_obstacle)
        obstacle = build(kind, t[kind], name, seeds, _as_list(seeds_raw), field)
        return obstacle if approximation is None else dataclasses.replace(obstacle, approximation=approximation)

    def box_obstacle(self, kind, value, name, seeds, seeds_raw, field) -> Obstacle:
        b = self.table(value, f"{field}.box", ("centre", "size", "rpy"), ("centre", "size"))
        centre = self.point(b["centre"], f"{field}.box.centre")
        size = self.vector(b["size"], f"{field}.box.size", 3, "edge lengths x, y, z", self.positive)
        rpy = self.vector(b.get("rpy", [0.0, 0.0, 0.0]), f"{field}.box.rpy", 3, "roll, pitch, yaw")
        half = size / 2.0
        for j, seed in enumerate(seeds):
            if not np.all(np.abs(seed) < half):
                raise self.fail(
                    f"{field}.seeds[{j}]",
                    "seed point must lie strictly inside the box: |x| < {:g}, |y| < {:g}, "
                    "|z| < {:g} in box coordinates".format(*half),
                    seeds_raw[j],
                )
        pose = np.eye(4)
        pose[:3, :3] = _rotation_rpy(*rpy)
        pose[:3, 3] = centre
        corners = np.array(list(itertools.product((-1.0, 1.0), repeat=3))) * half
        return Obstacle(
            name=name,
            kind="box",
            vertices=_frozen_array(corners),
            pose=_frozen_array(pose),
            seeds=seeds,
            size=size,
            rpy=rpy,
            base_vertices=_frozen_array(corners @ pose[:3, :3].T + centre),
        )

    def polytope_obstacle(self, kind, value, name, seeds, seeds_raw, field) -> Obstacle:
        p = self.table(value, f"{field}.polytope", ("vertices",), ("vertices",))
        vfield = f"{field}.polytope.vertices"
        base = self.points(p["vertices"], vfield, 4, "a polytope needs at least 4 vertices")
        centroid = base.mean(axis=0)
        local = base - centroid
        from growpath._core import validate_convex_body as validate  # native, imported lazily

        verts = local.tolist()
        try:
            validate(verts, [0.0, 0.0, 0.0])
        except ValueError as exc:
            raise self.fail(vfield, f"not a valid convex body: {exc}", p["vertices"]) from None
        for j, seed in enumerate(seeds):
            try:
                validate(verts, seed.tolist())
            except ValueError as exc:
                raise self.fail(
                    f"{field}.seeds[{j}]",
                    f"seed point must lie strictly inside the polytope: {exc}",
                    seeds_raw[j],
                ) from None
        return Obstacle(
            name=name,
            kind="polytope",
            vertices=_frozen_array(local),
            pose=_frozen_array(_translation(centroid)),
            seeds=seeds,
            size=None,
            rpy=None,
            base_vertices=base,
        )

    def curved_obstacle(self, kind, value, name, seeds, seeds_raw, field) -> Obstacle:
        """A sphere, capsule or cylinder: its parameters (base frame), the frame at its centre."""
        f = f"{field}.{kind}"
        keys = _CURVED_KEYS[kind]
        t = self.table(value, f, keys, keys)
        parameters: dict[str, Any] = {}
        for key in keys:
            if key in ("radius", "half_length"):
                parameters[key] = self.positive(t[key], f"{f}.{key}")
            else:
                parameters[key] = tuple(self.point(t[key], f"{f}.{key}").tolist())
        if kind == "cylinder" and not np.linalg.norm(parameters["axis"]) > 0.0:
            raise self.fail(f"{f}.axis", "must be a non-zero vector", t["axis"])
        if kind == "capsule" and parameters["a"] == parameters["b"]:
            raise self.fail(f"{f}.b", "must differ from a (a capsule with a == b is a sphere: use sphere)", t["b"])
        origin = (np.add(parameters["a"], parameters["b"]) / 2.0) if kind == "capsule" else np.array(parameters["centre"])
        obstacle = Obstacle(
            name=name,
            kind=kind,
            vertices=_frozen_array(np.empty((0, 3))),
            pose=_frozen_array(_translation(origin)),
            seeds=seeds,
            size=None,
            rpy=None,
            base_vertices=_frozen_array(np.empty((0, 3))),
            parameters=parameters,
        )
        from growpath._core import convex_body_info  # native, imported lazily

        for j, seed in enumerate(seeds):
            try:
                convex_body_info(obstacle.body_spec(seed))
            except ValueError:
                raise self.fail(
                    f"{field}.seeds[{j}]",
                    f"seed point must lie strictly inside the {kind}: {_CURVED_INSIDE[kind].format(**parameters)} "
                    f"(obstacle coordinates: origin at the {'midpoint of [a, b]' if kind == 'capsule' else 'centre'}, base axes)",
                    seeds_raw[j],
                ) from None
        return obstacle

    def base_link_clear(self, arm, obstacles: Sequence[Obstacle]) -> None:
        """The base link is fixed: none of its collision bodies may overlap an obstacle
        (sigma* < 1), for no path could avoid it."""
        from growpath._core import growth_function  # native, imported lazily
        from growpath.urdf import native_spec

        identity = np.eye(4).tolist()
        for body, info in zip(arm.base_bodies, arm.base_bodies_info, strict=True):
            spec = native_spec(body)
            for j, obs in enumerate(obstacles):
                sigma = growth_function(spec, identity, obs.body_spec(), obs.pose.tolist())
                if sigma < 1.0:
                    raise self.fail(
                        f"obstacles[{j}]",
                        f"overlaps the fixed base link {info.link!r} ({info.element}; sigma* = {sigma:.6g} < 1): "
                        "no path can avoid it",
                        obs.name,
                    )

    def combination(self, value: Any, field: str, obstacles: Sequence[Obstacle]) -> tuple[int, ...]:
        n = len(obstacles)
        items = self.array(value, field, f"a list of {n} seed indices (one per obstacle)")
        if len(items) != n:
            raise self.fail(field, f"must have {n} seed indices (one per obstacle), not {len(items)}", value)
        result = []
        for j, (index, obs) in enumerate(zip(items, obstacles)):
            count = len(obs.seeds)
            if not _is_integer(index):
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

    def search(self, value: Any, obstacles: tuple[Obstacle, ...]):
        t = self.table(value, "search", ("combinations", "labels"))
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
        t = self.table(value, "optimizer", tuple(_OPTIMIZER_DEFAULTS))
        get = lambda key: t.get(key, _OPTIMIZER_DEFAULTS[key])  # noqa: E731
        method = get("method")
        if not isinstance(method, str) or method not in METHODS:
            raise self.fail(
                "optimizer.method", f"must be one of {', '.join(repr(m) for m in METHODS)}", method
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
            threads=self.integer(get("threads"), "optimizer.threads", 0, "0 = all cores"),
        )

    def references(self, value: Any, obstacles, combinations, labels) -> tuple[Reference, ...]:
        items = self.array(value, "reference", "an array of tables ([[reference]])")
        result = []
        seen: dict[tuple[int, ...], int] = {}
        for r, item in enumerate(items):
            field = f"reference[{r}]"
            t = self.table(
                item,
                field,
                ("combination", "label", "J_d", "J_o", "bfgs_runs", "line_searches"),
                ("combination",),
            )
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
