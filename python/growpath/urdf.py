"""Robots from URDF files: the serial chain from a base link to a tip link as a native model.

    >>> from growpath.urdf import load_urdf
    >>> arm = load_urdf("panda.urdf", base="panda_link0", tip="panda_hand", package_dirs=[share])
    >>> robot = arm.build()                      # growpath._core.Robot
    >>> arm.joint_names, arm.lower, arm.effort   # limits from the file
    >>> arm.max_inflation                        # how far the collision bodies stick out (m)

Parsing is yourdfpy's (element by element, on a tree that lxml parsed strictly and without any
DTD); meshes are read by trimesh. What becomes of the file:

Chain
    The joints on the path base -> tip. ``revolute`` and ``prismatic`` joints keep their limits;
    ``continuous`` is a revolute joint without position limits. ``fixed`` joints on the path are
    folded into the next joint's placement. Any other type on the path (``floating``,
    ``planar``, ...) and mimic joints on the path are refused.
Links rigidly attached
    Each moving link of the native model is a *group*: the child link of a chain joint and every
    link attached below it by a fixed joint, or by a joint that is not on the chain. Such a joint
    is *locked*: at the value ``locked_joints`` gives it (within its limits), by default at
    q = 0, or at the limit nearest to 0 if 0 is outside its limits (the Panda's fingers, when
    the tip is ``panda_hand`` or ``panda_link8``, are closed by default: ``locked_joints =
    {"panda_finger_joint1": 0.04}`` opens them). A locked mimic joint follows its master,
    ``q = multiplier q_master + offset`` (the Panda's ``panda_finger_joint2``); a value given
    for it must be that one (to 1e-12 relative), any other is refused naming both. Masses,
    centres of mass and inertias are merged by the parallel-axis theorem; collision elements are all kept. Links above the base and the
    group of the base itself are fixed to the world; they carry no dynamics, and their
    collision geometry is reported in ``base_bodies`` (not part of the native model: the
    planner takes them as robot bodies, checked against the arm's bodies by
    :meth:`UrdfRobot.collision_pairs`, and problem files check them against the obstacles once,
    see ``growpath.problem.collisions``).
Mimic joints of chain joints: dependent bodies
    A mimic joint off the chain whose master is a chain joint (the Panda's
    ``panda_finger_joint2`` when the tip is ``panda_leftfinger``; the mimicking knuckles of a
    Robotiq-type gripper) moves its child link, and the links fixed or locked below it, as a
    *dependent body* of the native model (``dependents``; native links ``n, n + 1, ...`` after
    the chain's): its joint coordinate is ``multiplier q_master + offset``, its pose, inertia
    (in the RNEA, the master's torque gets ``multiplier`` times the mimic joint's generalized
    force) and collision bodies move with the master. The master's position and velocity
    limits are narrowed so that the mimic joint stays within its own (``lower``/``upper``: a
    mimic whose limits leave the master no value is refused; ``velocity``: the master's is at
    most the mimic's divided by ``|multiplier|``); the mimic's effort limit is not used (it has
    no actuator of its own: its load is part of the master's torque). A dependent body may hang from another one (a Robotiq-type gripper's
    inner finger on its outer knuckle). Refused, one line each: a mimic joint whose master is
    itself a mimic joint of a chain joint (a mimic of a mimic), a floating or planar one, a
    ``locked_joints`` value for such a mimic joint, and a mimic joint on the chain.
Inertials
    ``<inertial><origin xyz rpy>`` places the centre of mass at ``xyz`` and rotates the inertia
    tensor: ``I_link = R(rpy) I R(rpy)^T``. A link without ``<inertial>`` is massless.
Collision geometry -> convex bodies (the native core's polytopes, spheres and cylinders)
    - ``box``: its 8 corners, exact.
    - ``sphere``: an exact sphere (inflation 0).
    - ``cylinder``: an exact cylinder (inflation 0) along the element's z axis.
    - ``mesh`` (any format trimesh reads, with ``scale``): its convex hull, exact if the hull has
      at most ``max_vertices`` vertices (default :data:`DEFAULT_MAX_VERTICES` = 256: every
      collision hull of the Panda and the UR5 of example-robot-data, 72 to 220 vertices, is
      then used exactly; the growth function's cost grows little with the vertex count), else a
      circumscribed polytope of the hull. A closed mesh whose hull is more than
      :data:`growpath.link_cuts.CUT_VOLUME_RATIO` (1.3) times its volume (the UR5's upper arm
      and forearm, 1.46 and 1.55: their hulls reach 37-38 mm outside them) is cut first by two
      planes across its longest principal axis into three pieces, each body the hull of its
      piece (:func:`growpath.link_cuts.cut_pieces`).
    The circumscribed polytope is the intersection of half-spaces ``d . x <= h(d) + 1e-9 m``,
    ``h`` the body's support function, for directions ``d`` chosen greedily: the 14 directions
    of a 14-DOP (axes and cube diagonals) first, then repeatedly the outward direction at the
    polytope vertex farthest from the body, as long as the polytope keeps at most
    ``max_vertices`` vertices. Every plane is a support plane, so the polytope contains the
    body (conservative); its *inflation* is the Hausdorff distance to the body, the largest
    distance of a polytope vertex from the body (computed exactly: point-to-triangle
    distances), reported per body in ``bodies_info`` and as
    ``max_inflation``. A mesh hull is itself an over-approximation of a non-convex mesh; the
    inflation is measured against the hull.
    Each body is a body spec of ``growpath._core`` (a dict: ``{"type": "polytope", "vertices",
    "seed"}``, ``{"type": "sphere", "centre", "radius", "seed"}`` or ``{"type": "cylinder",
    "centre", "axis", "half_length", "radius", "seed"}``, numpy arrays, group frame); a
    polytope's seed point is the mean of its vertices, a sphere's or cylinder's its centre
    (strictly inside).
Files and safety
    The URDF is refused if it holds a DTD (``<!DOCTYPE``, ``<!ENTITY``): entities are never
    expanded. ``package://PKG/rest`` resolves to ``DIR/PKG/rest`` (or ``DIR/rest`` when DIR's
    own name is PKG) for the first of ``package_dirs`` that has it; other paths are relative to
    the URDF's folder (``file://`` allowed). The resolved file (symlinks followed) must lie inside
    that package's folder, or for plain paths inside the URDF's folder or one of the package
    dirs; otherwise it is refused, and so is a missing mesh file, and an XML mesh file (COLLADA)
    with a DTD.

Every problem raises :class:`UrdfError`, one line ``"{file}: {element}: {what}"``.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import os
import re
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from growpath.robot_files import UrdfError, parse_xml as _parse_xml, refuse_dtd as _refuse_dtd
from growpath.link_cuts import cut_pieces
from growpath.circumscribe import PLANE_MARGIN, Hull, circumscribe

__all__ = ["UrdfError", "LockedJointError", "UrdfRobot", "BodyInfo", "load_urdf", "package_data_dir", "SUPPORTED_JOINTS"]

SUPPORTED_JOINTS = ("revolute", "continuous", "prismatic", "fixed")
_KNOWN_JOINTS = SUPPORTED_JOINTS + ("floating", "planar")
#: Vertex budget of a collision polytope: mesh hulls up to this size are used as they are.
DEFAULT_MAX_VERTICES = 256
#: Relative tolerance of a locked mimic joint's given value against the one its master implies.
MIMIC_VALUE_TOLERANCE = 1e-12
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)


class LockedJointError(UrdfError):
    """A bad ``locked_joints`` entry; ``joint`` names the entry."""

    def __init__(self, file: str, joint: str, what: str):
        self.joint = str(joint)
        super().__init__(file, f"locked_joints.{joint}", what)


@dataclass(frozen=True)
class BodyInfo:
    """Where a collision body came from and how much it over-approximates."""

    link: str            #: the URDF link that holds the <collision> element
    element: str         #: e.g. "collision[0] mesh 'link1.stl'"
    kind: str            #: box, sphere, cylinder or mesh
    method: str          #: "exact", "exact sphere", "exact cylinder", "convex hull" or "circumscribed polytope (n planes)"
    vertices: int        #: the polytope's vertex count (0 for a sphere or cylinder)
    inflation: float     #: Hausdorff distance from the body to the primitive / hull (m), 0 if exact


@dataclass(frozen=True)
class CollisionPairs:
    """The robot's own checked pairs (:meth:`UrdfRobot.collision_pairs`): ``self_pairs`` are
    ((group, body), (group, body)) pairs of moving bodies, the first group the lower;
    ``base_allowed`` are the ((group, body), base body index) pairs of a moving body and a body of
    the base group that are *not* checked (every other such pair is)."""

    self_pairs: tuple[tuple[tuple[int, int], tuple[int, int]], ...]
    base_allowed: tuple[tuple[tuple[int, int], int], ...]


@dataclass(frozen=True, eq=False)
class DependentLink:
    """A dependent body: the child group of a mimic joint whose master is a chain joint (see the
    module docstring). ``placement`` (4x4) is the mimic joint's frame in the frame of moving
    group ``parent`` (-1: the base group; ``dof + e``: dependent body ``e``), ``axis`` its unit axis; its coordinate is
    ``multiplier q[master] + offset``. ``mass``, ``com``, ``inertia``, ``bodies``,
    ``bodies_info`` as a chain group's, in its own frame; ``links`` its URDF links, the mimic
    joint's child first."""

    joint: str
    joint_type: str
    parent: int
    master: int
    multiplier: float
    offset: float
    placement: np.ndarray
    axis: np.ndarray
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    bodies: tuple[dict, ...] = field(repr=False)
    bodies_info: tuple[BodyInfo, ...] = field(repr=False)
    links: tuple[str, ...] = ()

    def native(self) -> dict:
        """The dict of ``growpath._core.Robot.serial_chain``'s ``dependents``."""
        return {"name": self.joint, "link": self.links[0] if self.links else self.joint, "joint_type": self.joint_type, "placement": self.placement.tolist(),
                "axis": self.axis.tolist(), "parent": self.parent, "master": self.master,
                "multiplier": self.multiplier, "offset": self.offset, "mass": self.mass,
                "com": self.com.tolist(), "inertia": self.inertia.tolist(),
                "bodies": [native_spec(b) for b in self.bodies]}


@dataclass(frozen=True, eq=False)
class UrdfRobot:
    """A serial chain read from a URDF, in the arrays of ``growpath._core.Robot.serial_chain``.

    ``placements[i]`` (4x4) is joint i's frame in the frame of moving group i-1 (the base link
    for i = 0), ``axes[i]`` its unit axis in its own frame; ``lower``/``upper`` (inf for
    continuous joints), ``velocity`` and ``effort`` (nan where the file gives none) its limits.
    ``masses``, ``coms``, ``inertias`` are the merged mass properties of each moving group in
    its frame, ``bodies[i]`` its collision bodies as body spec dicts (see the module docstring) and
    ``bodies_info[i]`` what they came from. ``locked_joints`` are the joints off the chain,
    held at ``locked_positions``. ``link_frames`` holds, for every link below the base, its
    group (-1: the base group; ``dof + d``: dependent body ``d``) and its pose in that group's
    frame. ``dependents`` are the bodies that follow chain joints (mimic joints, native links
    ``dof, dof + 1, ...``). Gravity is in the base frame.
    """

    file: str
    name: str
    base: str
    tip: str
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    placements: np.ndarray
    axes: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    masses: np.ndarray
    coms: np.ndarray
    inertias: np.ndarray
    bodies: tuple[tuple[dict, ...], ...] = field(repr=False)
    bodies_info: tuple[tuple[BodyInfo, ...], ...] = field(repr=False)
    group_links: tuple[tuple[str, ...], ...]
    locked_joints: tuple[str, ...]
    locked_positions: tuple[float, ...]
    base_bodies: tuple[dict, ...] = field(repr=False)
    gravity: np.ndarray
    max_vertices: int
    base_bodies_info: tuple[BodyInfo, ...] = field(default=(), repr=False)  #: what each base body came from
    link_frames: tuple[tuple[str, int, np.ndarray], ...] = field(default=(), repr=False)  #: (link, group, pose in the group frame)
    dependents: tuple[DependentLink, ...] = ()  #: bodies that follow chain joints (mimic joints)
    root_link: str = ""  #: the URDF's root link (the base itself, or a link above it)
    root_pose: np.ndarray | None = field(default=None, repr=False)  #: its 4x4 pose in the base frame; None across a moving joint
    #: carried objects (:meth:`with_attached`): (native link, 4x4 placement of the holding link's
    #: frame in the native link's, mass, com, inertia) for ``serial_chain``'s payloads
    payloads: tuple = field(default=(), repr=False)
    #: carried objects' names and the links each may touch (its holding link's group included)
    attached_touch: tuple[tuple[str, frozenset], ...] = ()

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    @property
    def link_bodies_info(self) -> tuple[tuple[BodyInfo, ...], ...]:
        """``bodies_info`` of every native link: the chain's, then the dependent bodies'."""
        return tuple(self.bodies_info) + tuple(d.bodies_info for d in self.dependents)

    @property
    def max_inflation(self) -> float:
        """The largest inflation of any collision body of the moving links (m)."""
        return max((b.inflation for link in self.link_bodies_info for b in link), default=0.0)

    def build(self):
        """The native model, ``growpath._core.Robot`` (built once; it is immutable)."""
        if "_native" not in self.__dict__:
            object.__setattr__(self, "_native", self._build())
        return self.__dict__["_native"]

    def _build(self):
        from growpath import _core

        return _core.Robot.serial_chain(
            self.name, list(self.joint_names), list(self.joint_types),
            self.placements.tolist(), self.axes.tolist(), self.lower.tolist(), self.upper.tolist(),
            self.masses.tolist(), self.coms.tolist(), self.inertias.tolist(),
            [[native_spec(b) for b in link] for link in self.bodies],
            self.gravity.tolist(),
            [d.native() for d in self.dependents],
            [(g, placement.tolist(), mass, com.tolist(), inertia.tolist()) for g, placement, mass, com, inertia in self.payloads],
        )

    def with_attached(self, objects) -> "UrdfRobot":
        """This robot carrying ``objects`` (:class:`growpath.problem.attached.AttachedObject`):
        each object's shapes become collision bodies of the moving group that holds its frame link
        (named after the object, in ``link_bodies_info``), its mass properties a payload merged
        into that group's in the native model. The robot itself when there are none."""
        if not objects:
            return self
        frames = {link: (g, pose) for link, g, pose in self.link_frames}
        bodies = [list(b) for b in self.bodies] + [list(d.bodies) for d in self.dependents]
        infos = [list(i) for i in self.bodies_info] + [list(d.bodies_info) for d in self.dependents]
        payloads, touch = list(self.payloads), list(self.attached_touch)
        for obj in objects:
            g, frame = frames[obj.frame]
            for shape, (spec, pose) in zip(obj.shapes, obj.body_specs()):
                bodies[g].append(placed_spec(spec, frame @ pose))
                kind = "mesh piece" if shape.kind == "polytope" else shape.kind
                infos[g].append(BodyInfo(obj.name, f"attached to {obj.frame!r}: {kind} {shape.name!r}", shape.kind,
                                         "exact", len(shape.vertices), 0.0))
            payloads.append((g, np.asarray(frame), float(obj.mass), np.asarray(obj.com), np.asarray(obj.inertia)))
            holding = {link for link, (h, _) in frames.items() if h == g}
            touch.append((obj.name, frozenset(obj.touch_links) | holding))
        n = self.dof
        dependents = tuple(dataclasses.replace(d, bodies=tuple(bodies[n + i]), bodies_info=tuple(infos[n + i]))
                           for i, d in enumerate(self.dependents))
        robot = dataclasses.replace(self, bodies=tuple(tuple(b) for b in bodies[:n]),
                                    bodies_info=tuple(tuple(i) for i in infos[:n]), dependents=dependents,
                                    payloads=tuple(payloads), attached_touch=tuple(touch))
        robot.__dict__.pop("_native", None)
        return robot

    def self_collision_pairs(self, disabled: "set[frozenset[str]] | None" = None) -> list[tuple[int, int]]:
        """The pairs (a, b), a < b, of moving groups that have at least one checked body pair in
        :meth:`collision_pairs` (for counts and messages)."""
        pairs = self.collision_pairs(disabled, srdf=disabled is not None).self_pairs
        return sorted({(a[0], b[0]) for a, b in pairs})

    def collision_pairs(self, disabled: "set[frozenset[str]] | None" = None, srdf: bool = True) -> "CollisionPairs":
        """The robot's self pairs, body by body, with MoveIt's allowed-collision semantics: every
        pair of collision bodies on different rigid parts (a group is one rigid part: its chain
        link and the links fixed to it; the base group is the base link and every link fixed to
        it), the base included, less the pairs whose URDF links ``disabled`` names (the SRDF's
        ``<disable_collisions>``, whatever its reason). Without an SRDF (``srdf`` false), the pairs
        of adjacent groups (a joint between them) are left out too, as the SRDF's "Adjacent"
        entries would. The base group's bodies are the robot bodies ``base_bodies`` (placed after
        the scene's obstacles); its pairs that are left out are returned as allowed contacts."""
        disabled = disabled or set()
        info = self.link_bodies_info
        parent = list(range(-1, self.dof - 1)) + [d.parent for d in self.dependents]

        touch = dict(self.attached_touch)

        def checked(group_a: int, link_a: str, group_b: int, link_b: str) -> bool:
            if frozenset((link_a, link_b)) in disabled:
                return False
            if link_a in touch or link_b in touch:  # a carried object: every link but those it may touch
                return link_b not in touch.get(link_a, ()) and link_a not in touch.get(link_b, ())
            return srdf or not (parent[group_b] == group_a or (group_a >= 0 and parent[group_a] == group_b))

        self_pairs = []
        for a in range(len(info)):
            for b in range(a + 1, len(info)):
                self_pairs += [((a, i), (b, j)) for i, x in enumerate(info[a]) for j, y in enumerate(info[b])
                               if checked(a, x.link, b, y.link)]
        base_allowed = [((g, i), k) for g in range(len(info)) for i, x in enumerate(info[g])
                        for k, y in enumerate(self.base_bodies_info) if not checked(-1, y.link, g, x.link)]
        return CollisionPairs(tuple(self_pairs), tuple(base_allowed))

    def collision_summary(self) -> dict:
        """The collision-geometry conversion as plain data (for result files and the CLI)."""
        return {
            "max_vertices": self.max_vertices,
            "plane_margin": PLANE_MARGIN,
            "max_inflation": self.max_inflation,
            "bodies": [
                {"joint": joint, "link": b.link, "element": b.element, "kind": b.kind,
                 "method": b.method, "vertices": b.vertices, "inflation": b.inflation}
                for joint, link in zip(list(self.joint_names) + [d.joint for d in self.dependents],
                                       self.link_bodies_info) for b in link
            ],
        }


# --------------------------------------------------------------------------------------------
# Loading


def load_urdf(file: str | os.PathLike[str], tip: str, base: str | None = None,
              package_dirs: Sequence[str | os.PathLike[str]] = (),
              gravity: Sequence[float] = DEFAULT_GRAVITY, max_vertices: int = DEFAULT_MAX_VERTICES,
              locked_joints: "Mapping[str, float] | None" = None) -> UrdfRobot:
    """Reads the chain ``base -> tip`` of a URDF (``base`` defaults to the root link), with the
    joints off the chain held at ``locked_joints`` (name -> value; others at their default, see
    the module docstring; a bad entry raises :class:`LockedJointError`).

    Results are cached in memory on the file's path, size and modification time and the
    arguments, and on disk by content (:mod:`growpath.cache`).
    """
    path = os.path.abspath(os.fspath(file))
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise UrdfError(path, "<file>", "file not found") from None
    except OSError as exc:
        raise UrdfError(path, "<file>", f"cannot read file: {exc.strerror or exc}") from None
    dirs = tuple(os.path.abspath(os.fspath(d)) for d in package_dirs)
    if max_vertices < 8:
        raise ValueError("max_vertices must be at least 8")
    locked = tuple(sorted((str(k), float(v)) for k, v in (locked_joints or {}).items()))
    return _load_cached(path, st.st_size, st.st_mtime_ns, str(tip), None if base is None else str(base),
                        dirs, tuple(float(g) for g in gravity), int(max_vertices), locked)


def read_srdf_disabled(file: str | os.PathLike[str]) -> set[frozenset[str]]:
    """The link pairs an SRDF file disables (``<disable_collisions link1= link2=>``), as
    frozensets of the two URDF link names. Parsed like URDFs: XML with a DTD or entity
    declaration is refused and entities are never expanded; errors are :class:`UrdfError`."""
    path = os.path.abspath(os.fspath(file))
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except FileNotFoundError:
        raise UrdfError(path, "<file>", "SRDF file not found") from None
    except OSError as exc:
        raise UrdfError(path, "<file>", f"cannot read SRDF file: {exc.strerror or exc}") from None
    root = _parse_xml(raw, path)
    if root.tag != "robot":
        raise UrdfError(path, f"<{root.tag}>", "an SRDF's root element must be <robot>")
    pairs = set()
    for i, element in enumerate(root.iter("disable_collisions")):
        a, b = element.get("link1"), element.get("link2")
        if not a or not b:
            raise UrdfError(path, f"disable_collisions[{i}]", "needs the attributes link1 and link2")
        pairs.add(frozenset((a, b)))
    return pairs


def package_data_dir(distribution: str) -> str:
    """The data folder ``.../share/<distribution>`` that an installed Python distribution ships
    (``example-robot-data`` puts its robots there); ValueError if it is not installed or has none."""
    from importlib import metadata
    from pathlib import Path

    try:
        dist = metadata.distribution(distribution)
    except metadata.PackageNotFoundError:
        raise ValueError(f"the Python package {distribution!r} is not installed") from None
    for f in dist.files or ():
        parts = f.parts
        for i in range(len(parts) - 2):
            if parts[i] == "share" and parts[i + 1] == distribution:
                return os.path.abspath(str(dist.locate_file(Path(*parts[: i + 2]))))
    raise ValueError(f"the Python package {distribution!r} has no share/{distribution} data folder")


@functools.lru_cache(maxsize=32)
def _load_cached(path, _size, _mtime, tip, base, package_dirs, gravity, max_vertices, locked=()) -> UrdfRobot:
    """The import, from memory within a process and from the cache on disk across processes
    (growpath.cache: keyed by the content of the URDF and of every mesh it reads)."""
    from growpath.cache import cached_import

    def load():
        loader = _Loader(path, package_dirs, max_vertices, dict(locked))
        return loader.load(tip, base, np.array(gravity, dtype=float)), loader.meshes_read

    options = {"tip": tip, "base": base, "package_dirs": list(package_dirs), "gravity": list(gravity),
               "max_vertices": max_vertices, "locked_joints": [list(x) for x in locked]}
    return cached_import(path, options, load, UrdfRobot)




def _rpy(roll, pitch, yaw) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _motion(kind: str, axis: np.ndarray, q: float) -> np.ndarray:
    h = np.eye(4)
    if q == 0.0:
        return h
    if kind == "prismatic":
        h[:3, 3] = axis * q
    else:
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        h[:3, :3] = np.eye(3) + np.sin(q) * k + (1 - np.cos(q)) * k @ k
    return h


def _finite(x) -> bool:
    return x is not None and np.all(np.isfinite(np.asarray(x, dtype=float)))


def placed_spec(spec: dict, pose: np.ndarray) -> dict:
    """A body spec (dict, its own frame) moved by the 4x4 ``pose`` into the frame that holds it."""
    rotation, origin = np.asarray(pose)[:3, :3], np.asarray(pose)[:3, 3]
    point = lambda p: (rotation @ np.asarray(p, dtype=float) + origin).tolist()  # noqa: E731
    out = dict(spec)
    for key in ("centre", "a", "b", "seed"):
        if key in out:
            out[key] = point(out[key])
    if "vertices" in out:
        out["vertices"] = (np.asarray(out["vertices"], dtype=float) @ rotation.T + origin).tolist()
    if "axis" in out:
        out["axis"] = (rotation @ np.asarray(out["axis"], dtype=float)).tolist()
    return out


def native_spec(body: dict) -> dict:
    """A body spec with plain lists, for ``growpath._core``."""
    return {k: (v if k == "type" else np.asarray(v, dtype=float).tolist()) for k, v in body.items()}


class _Loader:
    def __init__(self, file: str, package_dirs: tuple[str, ...], max_vertices: int, locked: dict | None = None):
        self.file, self.package_dirs, self.max_vertices = file, package_dirs, max_vertices
        self.folder = os.path.dirname(file)
        self.locked_request = dict(locked or {})
        self.meshes_read: list[str] = []  #: the mesh files the import read (the cache's dependencies)

    def fail(self, element: str, what: str) -> UrdfError:
        return UrdfError(self.file, element, what)

    # ---- parsing ---------------------------------------------------------------------------

    def parse(self):
        from yourdfpy import URDF

        try:
            with open(self.file, "rb") as fh:
                raw = fh.read()
        except OSError as exc:
            raise self.fail("<file>", f"cannot read file: {exc.strerror or exc}") from None
        root = _parse_xml(raw, self.file)
        if root.tag != "robot":
            raise self.fail(f"<{root.tag}> (line {root.sourceline})", "the root element must be <robot>")
        self.robot_name = root.get("name") or os.path.splitext(os.path.basename(self.file))[0]
        links, joints, lines = {}, {}, {}
        for kind, parse, table in (("link", URDF._parse_link, links), ("joint", URDF._parse_joint, joints)):
            for el in root.findall(kind):
                name = el.get("name")
                where = f"<{kind} name={name!r}> (line {el.sourceline})" if name else f"<{kind}> (line {el.sourceline})"
                if not name:
                    raise self.fail(where, "missing attribute 'name'")
                if name in table:
                    raise self.fail(where, f"duplicate {kind} name (also at line {lines[kind, name]})")
                try:
                    table[name] = parse(el)
                except Exception as exc:  # yourdfpy raises KeyError/AttributeError/ValueError
                    what = f"missing attribute {exc}" if isinstance(exc, KeyError) else (
                        "missing a required child element" if isinstance(exc, AttributeError) else str(exc))
                    raise self.fail(where, f"cannot parse: {what}") from None
                lines[kind, name] = el.sourceline
        self.lines = lines
        for name, j in joints.items():
            where = self.where("joint", name)
            if j.type not in _KNOWN_JOINTS:
                raise self.fail(where, f"unknown joint type {j.type!r} (URDF types: {', '.join(_KNOWN_JOINTS)})")
            for role in ("parent", "child"):
                link = getattr(j, role)
                if not link:
                    raise self.fail(where, f"<{role}> needs a 'link' attribute")
                if link not in links:
                    raise self.fail(where, f"{role} link {link!r} is not defined")
            if j.origin is not None and not _finite(j.origin):
                raise self.fail(where, "<origin> must hold finite numbers")
        parent_joint = {}
        for name, j in joints.items():
            if j.child in parent_joint:
                raise self.fail(self.where("joint", name), f"link {j.child!r} already has a parent joint "
                                f"({parent_joint[j.child]!r}); a URDF is a tree")
            parent_joint[j.child] = name
        self.links, self.joints, self.parent_joint = links, joints, parent_joint
        self.children: dict[str, list[str]] = {name: [] for name in links}
        for name, j in joints.items():
            self.children[j.parent].append(name)
        roots = [name for name in links if name not in parent_joint]
        if len(roots) != 1:
            raise self.fail("<robot>", f"needs exactly one root link (a link that is no joint's child), found {roots}")
        self.root = roots[0]

    def where(self, kind: str, name: str) -> str:
        return f"<{kind} name={name!r}> (line {self.lines[kind, name]})"

    def axis(self, name: str) -> np.ndarray:
        j = self.joints[name]
        axis = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, dtype=float)
        norm = float(np.linalg.norm(axis)) if _finite(axis) else 0.0
        if not norm > 1e-12:
            raise self.fail(self.where("joint", name), f"<axis> must be a non-zero vector (got {axis.tolist()})")
        return axis / norm

    def origin(self, name: str) -> np.ndarray:
        j = self.joints[name]
        return np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=float)

    # ---- the chain -------------------------------------------------------------------------

    def load(self, tip: str, base: str | None, gravity: np.ndarray) -> UrdfRobot:
        self.parse()
        base = self.root if base is None else base
        for role, link in (("tip", tip), ("base", base)):
            if link not in self.links:
                known = ", ".join(sorted(self.links))
                raise self.fail("<robot>", f"unknown {role} link {link!r} (links: {known})")
        path = []  # joints from base to tip
        link = tip
        while link != base:
            if link not in self.parent_joint:
                raise self.fail("<robot>", f"tip link {tip!r} is not below base link {base!r}")
            path.append(self.parent_joint[link])
            link = self.joints[path[-1]].parent
        path.reverse()
        for name in path:
            j = self.joints[name]
            if j.type not in SUPPORTED_JOINTS:
                raise self.fail(self.where("joint", name), f"joint type {j.type!r} on the chain {base!r} -> {tip!r} "
                                f"is not supported (supported: {', '.join(SUPPORTED_JOINTS)})")
            if j.mimic is not None and j.type != "fixed":
                raise self.fail(self.where("joint", name), "mimic joints on the chain are not supported")
        moving = [name for name in path if self.joints[name].type != "fixed"]
        if not moving:
            raise self.fail("<robot>", f"the chain {base!r} -> {tip!r} has no moving joint")

        # Groups: every link gets (group index, pose in the group frame); -1 = base group,
        # n + d = dependent body d (the child of a mimic joint of a chain joint).
        on_chain = set(moving)
        n = len(moving)
        group_of: dict[str, tuple[int, np.ndarray]] = {base: (-1, np.eye(4))}
        placements = [None] * len(moving)
        locked, locked_at = [], []
        mimics = []  # (joint, parent group, placement, master index, multiplier, offset)
        stack = [base]
        while stack:
            parent = stack.pop()
            g, pose = group_of[parent]
            for jname in self.children[parent]:
                j = self.joints[jname]
                if jname in on_chain:
                    i = moving.index(jname)
                    placements[i] = pose @ self.origin(jname)
                    group_of[j.child] = (i, np.eye(4))
                elif j.type != "fixed" and j.mimic is not None and j.mimic.joint in on_chain:
                    mimic = self.dependent_mimic(jname, g, n, moving)
                    mimics.append((jname, g, pose @ self.origin(jname)) + mimic)
                    group_of[j.child] = (n + len(mimics) - 1, np.eye(4))
                elif j.type == "fixed":
                    group_of[j.child] = (g, pose @ self.origin(jname))
                else:
                    q0 = self.locked_value(jname, on_chain)
                    if j.type in ("floating", "planar"):
                        motion = np.eye(4)
                    else:
                        motion = _motion("prismatic" if j.type == "prismatic" else "revolute", self.axis(jname), q0)
                    group_of[j.child] = (g, pose @ self.origin(jname) @ motion)
                    locked.append(jname)
                    locked_at.append(q0)
                stack.append(j.child)

        self.check_locked_request(on_chain, group_of)
        types, axes, lower, upper, velocity, effort = [], [], [], [], [], []
        for name in moving:
            j = self.joints[name]
            types.append("prismatic" if j.type == "prismatic" else "revolute")
            axes.append(self.axis(name))
            lim = j.limit
            lo = hi = None
            if j.type != "continuous" and lim is not None:
                lo, hi = lim.lower, lim.upper
            lo = -np.inf if lo is None else float(lo)
            hi = np.inf if hi is None else float(hi)
            if j.type != "continuous" and not (lo <= hi) or np.isnan(lo) or np.isnan(hi):
                raise self.fail(self.where("joint", name), f"<limit> lower {lo!r} is above upper {hi!r}")
            lower.append(lo)
            upper.append(hi)
            for target, key in ((velocity, "velocity"), (effort, "effort")):
                value = getattr(lim, key, None) if lim is not None else None
                value = float(value) if value is not None else np.nan
                if not (np.isnan(value) or value >= 0.0):
                    raise self.fail(self.where("joint", name), f"<limit> {key} must be >= 0 (got {value!r})")
                target.append(value)
        for jname, _, _, master, multiplier, offset in mimics:
            lower[master], upper[master] = self.narrowed_limits(jname, moving[master], lower[master], upper[master],
                                                                multiplier, offset)
            velocity[master] = self.narrowed_velocity(jname, velocity[master], multiplier)

        masses, coms, inertias = np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3, 3))
        groups = n + len(mimics)
        members: list[list[tuple[str, np.ndarray]]] = [[] for _ in range(groups + 1)]
        for link, (g, pose) in group_of.items():
            members[g].append((link, pose))
        for g in range(n):
            masses[g], coms[g], inertias[g] = self.merged_inertia(members[g])
        bodies, infos = [], []
        for g in range(-1, groups):
            bs, inf = [], []
            for link, pose in sorted(members[g], key=lambda m: self.lines["link", m[0]]):
                for b, i in self.collision_bodies(link, pose):
                    bs.append(b)
                    inf.append(i)
            if g == -1:
                base_bodies, base_info = tuple(bs), tuple(inf)
            else:
                bodies.append(tuple(bs))
                infos.append(tuple(inf))

        def frozen(a):
            a = np.array(a, dtype=float)
            a.setflags(write=False)
            return a

        def in_file_order(g):
            return tuple(sorted((m[0] for m in members[g]), key=lambda l: self.lines["link", l]))

        dependents = []
        for d, (jname, parent_group, placement, master, multiplier, offset) in enumerate(mimics):
            mass, com, inertia = self.merged_inertia(members[n + d])
            kind = "prismatic" if self.joints[jname].type == "prismatic" else "revolute"
            dependents.append(DependentLink(
                joint=jname, joint_type=kind, parent=parent_group, master=master, multiplier=multiplier,
                offset=offset, placement=frozen(placement), axis=frozen(self.axis(jname)), mass=float(mass),
                com=frozen(com), inertia=frozen(inertia), bodies=bodies[n + d], bodies_info=infos[n + d],
                links=(self.joints[jname].child,) + tuple(l for l in in_file_order(n + d) if l != self.joints[jname].child)))
        bodies, infos = bodies[:n], infos[:n]

        return UrdfRobot(
            file=self.file, name=self.robot_name, base=base, tip=tip, joint_names=tuple(moving),
            joint_types=tuple(types), placements=frozen(placements), axes=frozen(axes),
            lower=frozen(lower), upper=frozen(upper), velocity=frozen(velocity), effort=frozen(effort),
            masses=frozen(masses), coms=frozen(coms), inertias=frozen(inertias), bodies=tuple(bodies),
            bodies_info=tuple(infos),
            group_links=tuple(in_file_order(g) for g in range(n)),
            locked_joints=tuple(locked), locked_positions=tuple(locked_at), base_bodies=base_bodies, gravity=frozen(gravity),
            max_vertices=self.max_vertices, base_bodies_info=base_info,
            link_frames=tuple((link, g, frozen(pose)) for link, (g, pose) in
                              sorted(group_of.items(), key=lambda item: self.lines["link", item[0]])),
            dependents=tuple(dependents), root_link=self.root, root_pose=self.root_pose(base),
        )

    def root_pose(self, base: str) -> np.ndarray | None:
        """The root link's pose in the frame of ``base``: the inverse of the fixed joints' origins
        from the root down to the base (None if a joint between them moves)."""
        pose, link = np.eye(4), base
        while link != self.root:
            joint = self.parent_joint[link]
            if self.joints[joint].type != "fixed":
                return None
            pose = self.origin(joint) @ pose
            link = self.joints[joint].parent
        inverse = np.eye(4)
        inverse[:3, :3], inverse[:3, 3] = pose[:3, :3].T, -pose[:3, :3].T @ pose[:3, 3]
        inverse.setflags(write=False)
        return inverse

    # ---- mimic joints of chain joints ------------------------------------------------------

    def dependent_mimic(self, name: str, parent_group: int, n: int, moving: list) -> tuple[int, float, float]:
        """``(master index, multiplier, offset)`` of a mimic joint whose master is a chain joint,
        which becomes a dependent body (on a chain link, the base, or another dependent body);
        refused as a floating or planar joint, or with a locked value."""
        j = self.joints[name]
        where = self.where("joint", name)
        if name in self.locked_request:
            raise LockedJointError(self.file, name, f"is a mimic joint of the chain joint {j.mimic.joint!r}: it "
                                   f"moves with it (q = multiplier q_{j.mimic.joint} + offset) and takes no value")
        if j.type not in ("revolute", "continuous", "prismatic"):
            raise self.fail(where, f"a {j.type} mimic joint of the chain joint {j.mimic.joint!r} is not supported")
        multiplier = 1.0 if j.mimic.multiplier is None else float(j.mimic.multiplier)
        offset = 0.0 if j.mimic.offset is None else float(j.mimic.offset)
        if not (np.isfinite(multiplier) and np.isfinite(offset)):
            raise self.fail(where, f"<mimic> multiplier and offset must be finite (got {multiplier!r}, {offset!r})")
        return moving.index(j.mimic.joint), multiplier, offset

    def narrowed_limits(self, name: str, master: str, lo: float, hi: float, multiplier: float, offset: float):
        """The master's limits narrowed so that the mimic joint ``name`` stays within its own."""
        mlo, mhi = self.joint_limits(name)
        if multiplier == 0.0:
            if not mlo <= offset <= mhi:
                raise self.fail(self.where("joint", name), f"mimic joint at its offset {offset!r}, outside its "
                                f"limits [{mlo!r}, {mhi!r}]")
            return lo, hi
        a, b = (mlo - offset) / multiplier, (mhi - offset) / multiplier
        if multiplier < 0.0:
            a, b = b, a
        new_lo, new_hi = max(lo, a), min(hi, b)
        if not new_lo <= new_hi:
            raise self.fail(self.where("joint", name), f"mimic joint's limits [{mlo!r}, {mhi!r}] leave its master "
                            f"{master!r} no value within [{lo!r}, {hi!r}]")
        return float(new_lo), float(new_hi)

    def narrowed_velocity(self, name: str, limit: float, multiplier: float) -> float:
        """The master's velocity limit (nan: none) narrowed so that the mimic joint ``name``,
        moving at ``multiplier`` times its speed, stays within its own."""
        lim = self.joints[name].limit
        own = getattr(lim, "velocity", None) if lim is not None else None
        if own is None or multiplier == 0.0:
            return limit
        own = float(own)
        if not own >= 0.0:
            raise self.fail(self.where("joint", name), f"<limit> velocity must be >= 0 (got {own!r})")
        bound = own / abs(multiplier)
        return bound if np.isnan(limit) else min(limit, bound)

    # ---- locked joints ---------------------------------------------------------------------

    def joint_limits(self, name: str) -> tuple[float, float]:
        """A revolute or prismatic joint's position limits (-inf, inf where the file gives none)."""
        j = self.joints[name]
        if j.type not in ("revolute", "prismatic") or j.limit is None:
            return -np.inf, np.inf
        lo = -np.inf if j.limit.lower is None else float(j.limit.lower)
        hi = np.inf if j.limit.upper is None else float(j.limit.upper)
        return lo, hi

    def locked_value(self, name: str, on_chain: set, following: tuple = ()) -> float:
        """The value a joint off the chain is held at: its master's image for a mimic joint,
        else the requested value, else 0 clipped into its limits."""
        j = self.joints[name]
        if j.type in ("floating", "planar"):
            if name in self.locked_request:
                raise LockedJointError(self.file, name, f"is a {j.type} joint: only revolute, continuous and "
                                       "prismatic joints take a locked value")
            return 0.0
        if j.mimic is not None:
            master = j.mimic.joint
            if master not in self.joints:
                raise self.fail(self.where("joint", name), f"<mimic> names an unknown joint {master!r}")
            if master in on_chain:
                raise self.fail(self.where("joint", following[-1]), f"mimic joint follows {name!r}, a mimic joint of "
                                f"the chain joint {master!r}: a mimic of a mimic joint is not supported")
            if master in following:
                raise self.fail(self.where("joint", name), "mimic joints follow each other in a cycle")
            multiplier = 1.0 if j.mimic.multiplier is None else float(j.mimic.multiplier)
            offset = 0.0 if j.mimic.offset is None else float(j.mimic.offset)
            q = multiplier * self.locked_value(master, on_chain, following + (name,)) + offset
            if name in self.locked_request:
                self.check_mimic_request(name, master, q)
            lo, hi = self.joint_limits(name)
            if not lo - 1e-12 <= q <= hi + 1e-12:
                raise LockedJointError(self.file, master, f"puts its mimic joint {name!r} at {q!r}, outside "
                                       f"that joint's limits [{lo!r}, {hi!r}]")
            return float(np.clip(q, lo, hi))
        lo, hi = self.joint_limits(name)
        if name not in self.locked_request:
            return float(np.clip(0.0, lo, hi))
        q = self.locked_request[name]
        if not np.isfinite(q):
            raise LockedJointError(self.file, name, f"must be a finite number (got {q!r})")
        if not lo <= q <= hi:
            raise LockedJointError(self.file, name, f"value {q!r} is outside the joint's limits [{lo!r}, {hi!r}]")
        return q

    def check_mimic_request(self, name: str, master: str, implied: float) -> None:
        """A locked value given for the mimic joint ``name`` must be the one its master implies
        (``multiplier q_master + offset``, to :data:`MIMIC_VALUE_TOLERANCE` relative)."""
        given = self.locked_request[name]
        if not abs(given - implied) <= MIMIC_VALUE_TOLERANCE * max(abs(given), abs(implied)):
            raise LockedJointError(self.file, name, f"is a mimic joint of {master!r}: its value {given!r} is not "
                                   f"the {implied!r} that {master!r} implies (q = multiplier q_{master} + offset); "
                                   f"lock {master!r} instead, or give {implied!r}")

    def check_locked_request(self, on_chain: set, group_of: dict) -> None:
        """Every requested name is a joint off the chain below the base that takes a value."""
        for name in self.locked_request:
            if name not in self.joints:
                known = sorted(n for n, j in self.joints.items() if n not in on_chain and j.type != "fixed")
                raise LockedJointError(self.file, name, f"no such joint in the URDF (joints off the chain: {known})")
            j = self.joints[name]
            if name in on_chain:
                raise LockedJointError(self.file, name, "is a joint of the planned chain; only joints off the "
                                       "chain can be locked")
            if j.type == "fixed":
                raise LockedJointError(self.file, name, "is a fixed joint: it has no value to lock")
            if j.child not in group_of:
                raise LockedJointError(self.file, name, "is not below the base link: its links are not part "
                                       "of the model")

    def merged_inertia(self, members) -> tuple[float, np.ndarray, np.ndarray]:
        parts = []
        for link, pose in members:
            inertial = self.links[link].inertial
            if inertial is None or inertial.mass is None:
                continue
            where = f"{self.where('link', link)} <inertial>"
            mass = float(inertial.mass)
            origin = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin, dtype=float)
            inertia = np.zeros((3, 3)) if inertial.inertia is None else np.asarray(inertial.inertia, dtype=float)
            if not (np.isfinite(mass) and mass >= 0.0):
                raise self.fail(where, f"<mass> must be a finite number >= 0 (got {mass!r})")
            if not (_finite(origin) and _finite(inertia)):
                raise self.fail(where, "<origin> and <inertia> must hold finite numbers")
            x = pose @ origin
            r = x[:3, :3]
            parts.append((mass, x[:3, 3], r @ inertia @ r.T))
        total = sum(p[0] for p in parts)
        if total <= 0.0:
            return 0.0, np.zeros(3), np.zeros((3, 3))
        com = sum(m * c for m, c, _ in parts) / total
        inertia = np.zeros((3, 3))
        for m, c, i in parts:
            d = c - com
            inertia += i + m * (d @ d * np.eye(3) - np.outer(d, d))
        return total, com, 0.5 * (inertia + inertia.T)

    # ---- collision geometry ----------------------------------------------------------------

    def collision_bodies(self, link: str, pose: np.ndarray):
        for c, col in enumerate(self.links[link].collisions):
            geometry = col.geometry
            where = f"{self.where('link', link)} <collision> {c}"
            if geometry is None:
                raise self.fail(where, "<geometry> is missing")
            origin = np.eye(4) if col.origin is None else np.asarray(col.origin, dtype=float)
            if not _finite(origin):
                raise self.fail(where, "<origin> must hold finite numbers")
            x = pose @ origin
            if geometry.box is not None:
                size = np.asarray(geometry.box.size, dtype=float)
                if size.shape != (3,) or not _finite(size) or np.any(size <= 0):
                    raise self.fail(where, f"<box size> must be 3 positive numbers (got {size.tolist()})")
                local = np.array(list(itertools.product((-0.5, 0.5), repeat=3))) * size
                kind, label, method, inflation, planes = "box", "box", "exact", 0.0, None
            elif geometry.sphere is not None:
                r = float(geometry.sphere.radius)
                if not (np.isfinite(r) and r > 0):
                    raise self.fail(where, f"<sphere radius> must be positive (got {r!r})")
                kind, label, method, inflation, planes = "sphere", f"sphere r={r:g}", "exact sphere", 0.0, None
                centre = x[:3, 3].copy()
                spec = {"type": "sphere", "centre": centre, "radius": r, "seed": centre.copy()}
                yield spec, BodyInfo(link, f"collision[{c}] {label}", kind, method, 0, 0.0)
                continue
            elif geometry.cylinder is not None:
                r, length = float(geometry.cylinder.radius), float(geometry.cylinder.length)
                if not (np.isfinite(r) and r > 0 and np.isfinite(length) and length > 0):
                    raise self.fail(where, f"<cylinder> radius and length must be positive (got {r!r}, {length!r})")
                label = f"cylinder r={r:g} l={length:g}"
                centre = x[:3, 3].copy()
                spec = {"type": "cylinder", "centre": centre, "axis": x[:3, 2].copy(), "half_length": length / 2.0,
                        "radius": r, "seed": centre.copy()}
                yield spec, BodyInfo(link, f"collision[{c}] {label}", "cylinder", "exact cylinder", 0, 0.0)
                continue
            elif geometry.mesh is not None:
                pieces = cut_pieces(*self.collision_mesh(geometry.mesh, where))
                name = f"mesh {os.path.basename(geometry.mesh.filename or '')!r}"
                for i, hull in enumerate(pieces):
                    label = name if len(pieces) == 1 else f"{name} piece {i + 1} of {len(pieces)}"
                    if len(hull.vertices) <= self.max_vertices:
                        local, inflation, planes = np.asarray(hull.vertices, dtype=float), 0.0, None
                    else:
                        local, inflation, planes = circumscribe(Hull(hull), self.max_vertices)
                    method = "convex hull" if planes is None else f"circumscribed polytope ({planes} support planes)"
                    vertices = local @ x[:3, :3].T + x[:3, 3]
                    info = BodyInfo(link, f"collision[{c}] {label}", "mesh", method, len(vertices), float(inflation))
                    yield {"type": "polytope", "vertices": vertices, "seed": vertices.mean(axis=0)}, info
                continue
            else:
                raise self.fail(where, "<geometry> needs a box, sphere, cylinder or mesh")
            if planes is not None:
                method = f"circumscribed polytope ({planes} support planes)"
            vertices = local @ x[:3, :3].T + x[:3, 3]
            seed = vertices.mean(axis=0)
            info = BodyInfo(link, f"collision[{c}] {label}", kind, method, len(vertices), float(inflation))
            yield {"type": "polytope", "vertices": vertices, "seed": seed}, info

    def resolve(self, filename: str, where: str) -> str:
        if not filename:
            raise self.fail(where, "<mesh> needs a 'filename' attribute")
        if filename.startswith("package://"):
            rest = filename[len("package://"):]
            package, _, sub = rest.partition("/")
            if not package or not sub:
                raise self.fail(where, f"malformed package URI {filename!r}")
            for d in self.package_dirs:
                for root in ((d,) if os.path.basename(d) == package else ()) + (os.path.join(d, package),):
                    if os.path.isdir(root):
                        return self.inside(os.path.join(root, sub), [root], filename, where)
            raise self.fail(where, f"package {package!r} of {filename!r} is not in the package dirs "
                            f"{list(self.package_dirs)}")
        if filename.startswith("file://"):
            filename = filename[len("file://"):]
        elif re.match(r"^[A-Za-z][A-Za-z0-9+.-]*://", filename):
            raise self.fail(where, f"unsupported URI scheme in {filename!r} (package:// and file:// only)")
        candidate = filename if os.path.isabs(filename) else os.path.join(self.folder, filename)
        return self.inside(candidate, [self.folder, *self.package_dirs], filename, where)

    def inside(self, candidate: str, roots: list[str], filename: str, where: str) -> str:
        real = os.path.realpath(candidate)
        for root in roots:
            root = os.path.realpath(root)
            if os.path.commonpath([real, root]) == root:
                if not os.path.isfile(real):
                    raise self.fail(where, f"mesh file {filename!r} not found (looked for {real})")
                return real
        raise self.fail(where, f"mesh path {filename!r} leaves the robot's folder {roots[0]} (resolves to {real}); refused")

    def collision_mesh(self, mesh, where: str):
        """The collision mesh, scaled (its hull where it has no faces), and its convex hull, checked
        to have volume."""
        import trimesh

        path = self.resolve(mesh.filename, where)
        self.meshes_read.append(path)
        with open(path, "rb") as fh:
            head = fh.read(1 << 20)
        if head.lstrip()[:1] == b"<":  # an XML mesh format (COLLADA, ...): no DTDs there either
            try:
                _refuse_dtd(head, path)
            except UrdfError as exc:
                raise self.fail(where, f"mesh {mesh.filename!r}: {exc.what}") from None
        try:
            loaded = trimesh.load(path, force="mesh", process=True)
        except Exception as exc:
            raise self.fail(where, f"cannot read mesh {mesh.filename!r}: {exc}") from None
        vertices = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=float)
        if vertices.ndim != 2 or len(vertices) < 4 or not np.all(np.isfinite(vertices)):
            raise self.fail(where, f"mesh {mesh.filename!r} has no usable vertices")
        scale = np.ones(3) if mesh.scale is None else np.broadcast_to(np.asarray(mesh.scale, dtype=float), (3,))
        if not _finite(scale) or np.any(scale == 0):
            raise self.fail(where, f"<mesh scale> must be non-zero numbers (got {np.asarray(mesh.scale).tolist()})")
        try:
            hull = trimesh.convex.convex_hull(vertices * scale)
        except Exception as exc:
            raise self.fail(where, f"mesh {mesh.filename!r} has no convex hull with volume: {exc}") from None
        if not hull.volume > 0:
            raise self.fail(where, f"mesh {mesh.filename!r} is flat (its convex hull has no volume)")
        faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))), dtype=int)
        return (trimesh.Trimesh(vertices * scale, faces, process=False) if len(faces) else hull), hull
