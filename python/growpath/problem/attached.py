"""``[[robot.attached]]``: objects the robot carries, held rigidly by one of its links.

Each object has a ``name``, the URDF link that holds it (``frame``), one or more convex shapes
written as obstacles' shapes are (``box``, ``cylinder``, ``sphere``, ``capsule``, ``polytope``,
``mesh``; each key a table or an array of tables) but in the frame of that link, a ``mass`` (kg,
0 for geometry only) and optionally its centre of mass ``com`` and rotational ``inertia`` about
it (3x3, or ``[ixx, iyy, izz, ixy, ixz, iyz]``), both in the link frame; when absent they are the
shapes' at uniform density (shapes taken as disjoint). ``touch_links`` are the robot's links it
may touch (MoveIt's attached-object semantics): no self pair between the object and them, nor
with the link that holds it.

    [[robot.attached]]
    name = "part"
    frame = "panda_hand"
    box = { centre = [0.0, 0.0, 0.11], size = [0.05, 0.05, 0.08] }
    mass = 2.0
    touch_links = ["panda_leftfinger", "panda_rightfinger"]

The payload joins its link's mass properties in the native model (``RobotModel::append_body``,
as Pinocchio's appendBodyToJoint), so the torques of eq. (1), J_d (2), the torque limits and
the retiming carry it; the shapes become collision bodies of that link, named after the object.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from growpath.problem.fields import ArrayEq, FieldReader, frozen_array

__all__ = ["ATTACHED_KEYS", "ATTACHED_SHAPES", "AttachedObject", "read_attached", "attached_from_tables"]

#: The shape keys of an attached object (each a table or an array of tables, in the link frame).
ATTACHED_SHAPES = ("box", "cylinder", "sphere", "capsule", "polytope", "mesh")
#: The keys of a ``[[robot.attached]]`` table.
ATTACHED_KEYS = ("name", "frame", *ATTACHED_SHAPES, "mass", "com", "inertia", "touch_links")


@dataclass(frozen=True, eq=False)
class AttachedObject(ArrayEq):
    """An object held by URDF link ``frame``: its ``shapes`` (obstacles whose "base frame" is
    the link frame), ``mass`` (kg), ``com`` (3,) and ``inertia`` (3, 3) about it in the link frame,
    ``touch_links``; ``com_given`` / ``inertia_given`` say whether the file gave them."""

    name: str
    frame: str
    shapes: tuple
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    touch_links: tuple[str, ...] = ()
    com_given: bool = False
    inertia_given: bool = False

    def body_specs(self) -> list[tuple[dict, np.ndarray]]:
        """Each shape as (body spec in its own frame, its 4x4 pose in the link frame)."""
        return [(shape.body_spec(), np.asarray(shape.pose)) for shape in self.shapes]

    def to_dict(self) -> dict[str, Any]:
        """The ``[[robot.attached]]`` table (meshes written as their convex pieces)."""
        entry: dict[str, Any] = {"name": self.name, "frame": self.frame}
        for shape in self.shapes:
            table = {k: v for k, v in shape.to_dict().items() if k not in ("name", "seeds", "approximation")}
            for kind, value in table.items():
                entry.setdefault(kind, []).append(value)
        entry["mass"] = self.mass
        if self.com_given:
            entry["com"] = self.com.tolist()
        if self.inertia_given:
            entry["inertia"] = self.inertia.tolist()
        if self.touch_links:
            entry["touch_links"] = list(self.touch_links)
        return entry


def read_attached(fields: FieldReader, value: Any, arm, more: Sequence[tuple[str, Mapping]] = ()) -> tuple[AttachedObject, ...]:
    """``[[robot.attached]]`` of a URDF robot ``arm`` (a :class:`growpath.urdf.UrdfRobot`), then
    the tables ``more`` ((field, table): a MoveIt scene's attached objects): every object checked
    (its frame a moving link, its mass, inertia and touch links), names unique."""
    items = fields.array(value, "robot.attached", "an array of tables ([[robot.attached]])")
    tables = [(f"robot.attached[{i}]", item) for i, item in enumerate(items)] + list(more)
    if tables and arm is None:
        raise fields.fail("robot.attached", "attached objects need a URDF robot (their frame is a URDF link)", value)
    objects: list[AttachedObject] = []
    for field, item in tables:
        obj = _attached(fields, item, field, arm)
        if any(o.name == obj.name for o in objects):
            raise fields.fail(f"{field}.name", "duplicate attached object name", obj.name)
        objects.append(obj)
    return tuple(objects)


def attached_from_tables(problem, tables: Sequence[Mapping]) -> tuple[AttachedObject, ...]:
    """Attached objects from tables as in the file (the API's way to attach), for ``problem``."""
    fields = FieldReader(problem.source)
    arm = problem.urdf.load() if problem.urdf is not None else None
    return read_attached(fields, list(tables), arm)


def _attached(fields: FieldReader, value: Any, field: str, arm) -> AttachedObject:
    from growpath.problem.obstacles import read_obstacles

    t = fields.table(value, field, ATTACHED_KEYS, ("name", "frame", "mass"))
    name = fields.string(t["name"], f"{field}.name")
    frame = fields.string(t["frame"], f"{field}.frame")
    moving = {link: group for link, group, _ in arm.link_frames}
    if frame not in moving:
        raise fields.fail(f"{field}.frame", f"no link of the robot below its base {arm.base!r} (links: "
                          f"{', '.join(sorted(moving))})", frame)
    if moving[frame] < 0:
        raise fields.fail(f"{field}.frame", "is fixed to the base: an object it holds never moves (make it an "
                          "obstacle)", frame)
    tables = []
    for kind in ATTACHED_SHAPES:
        entries = t.get(kind, [])
        entries = [entries] if isinstance(entries, Mapping) else fields.array(entries, f"{field}.{kind}", "a table or an array of tables")
        tables += [(field, {"name": f"{name}/{len(tables) + j}", kind: entry}) for j, entry in enumerate(entries)]
    if not tables:
        raise fields.fail(field, f"needs at least one shape ({', '.join(ATTACHED_SHAPES)})", sorted(t))
    pieces = read_obstacles(fields, [], _expanded(fields, tables))
    shapes = tuple(dataclasses.replace(s, name=name if i == 0 else f"{name}/{i}", approximation=None) for i, s in enumerate(pieces))
    mass = fields.nonnegative(t["mass"], f"{field}.mass")
    volumes = [_mass_properties(s) for s in shapes]
    volume = sum(v for v, _, _ in volumes)
    centroid = sum(v * c for v, c, _ in volumes) / volume
    com = fields.point(t["com"], f"{field}.com") if "com" in t else centroid
    if "inertia" in t:
        inertia = _inertia(fields, t["inertia"], f"{field}.inertia")
    else:
        density = mass / volume
        inertia = np.zeros((3, 3))
        for v, c, unit in volumes:
            d = c - centroid
            inertia += density * (unit + v * (d @ d * np.eye(3) - np.outer(d, d)))
    touch = _touch_links(fields, t.get("touch_links", []), f"{field}.touch_links", arm)
    return AttachedObject(name, frame, shapes, float(mass), frozen_array(com), frozen_array(0.5 * (inertia + inertia.T)),
                          touch, "com" in t, "inertia" in t)


def _expanded(fields: FieldReader, tables: list[tuple[str, dict]]) -> list[tuple[str, dict]]:
    """Obstacle tables of the shapes, a mesh as its convex pieces (growpath.problem.mesh)."""
    from growpath.problem.mesh import mesh_obstacles
    from growpath.problem.obstacles import problem_folder

    out = []
    for field, table in tables:
        if "mesh" in table:
            pieces = mesh_obstacles(fields, table["mesh"], table["name"], field, problem_folder(fields))
            out += [(field, {k: v for k, v in piece.items() if k != "approximation"}) for piece in pieces]
        else:
            out.append((field, table))
    return out


def _inertia(fields: FieldReader, value: Any, field: str) -> np.ndarray:
    """A 3x3 matrix or ``[ixx, iyy, izz, ixy, ixz, iyz]``, symmetric positive definite."""
    if isinstance(value, list) and len(value) == 6 and not any(isinstance(x, list) for x in value):
        ixx, iyy, izz, ixy, ixz, iyz = fields.vector(value, field, 6, "ixx, iyy, izz, ixy, ixz, iyz")
        m = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    else:
        rows = fields.array(value, field, "a 3x3 matrix or [ixx, iyy, izz, ixy, ixz, iyz]")
        if len(rows) != 3:
            raise fields.fail(field, "must be a 3x3 matrix or [ixx, iyy, izz, ixy, ixz, iyz]", value)
        m = np.array([fields.vector(r, f"{field}[{i}]", 3, "a row of 3 numbers") for i, r in enumerate(rows)])
        if not np.allclose(m, m.T, rtol=1e-12, atol=1e-15):
            raise fields.fail(field, "must be symmetric", value)
    if not np.all(np.linalg.eigvalsh(0.5 * (m + m.T)) > 0.0):
        raise fields.fail(field, "must be positive definite (a rigid body's rotational inertia)", value)
    return m


def _touch_links(fields: FieldReader, value: Any, field: str, arm) -> tuple[str, ...]:
    links = {b.link for group in (*arm.link_bodies_info, arm.base_bodies_info) for b in group} | {l for l, _, _ in arm.link_frames}
    out = []
    for i, link in enumerate(fields.array(value, field, "a list of link names")):
        link = fields.string(link, f"{field}[{i}]")
        if link not in links:
            raise fields.fail(f"{field}[{i}]", "no link of the robot", link)
        out.append(link)
    return tuple(out)


def _mass_properties(shape) -> tuple[float, np.ndarray, np.ndarray]:
    """(volume, centroid, rotational inertia about the centroid at unit density), link frame."""
    rotation, centre = shape.pose[:3, :3], shape.pose[:3, 3]
    if shape.kind == "box":
        a, b, c = shape.size
        v = a * b * c
        local = np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * v / 12.0
        return v, centre.copy(), rotation @ local @ rotation.T
    p = shape.parameters
    if shape.kind == "sphere":
        r = p["radius"]
        v = 4.0 / 3.0 * math.pi * r**3
        return v, centre.copy(), np.eye(3) * 0.4 * v * r * r
    if shape.kind in ("cylinder", "capsule"):
        r = p["radius"]
        if shape.kind == "cylinder":
            u, h = np.asarray(p["axis"], float), 2.0 * p["half_length"]
        else:
            u = np.subtract(p["b"], p["a"])
            h = float(np.linalg.norm(u))
        u = u / np.linalg.norm(u)
        vc = math.pi * r * r * h
        axial, across = vc * r * r / 2.0, vc * (3.0 * r * r + h * h) / 12.0
        v = vc
        if shape.kind == "capsule":  # two hemispheres, a sphere's mass, their centroids 3r/8 out
            vs = 4.0 / 3.0 * math.pi * r**3
            axial += 0.4 * vs * r * r
            across += vs * (0.4 * r * r + h * h / 4.0 + 3.0 * h * r / 8.0)
            v += vs
        uu = np.outer(u, u)
        return v, centre.copy(), axial * uu + across * (np.eye(3) - uu)
    import trimesh

    hull = trimesh.convex.convex_hull(np.asarray(shape.base_vertices, dtype=float))
    return float(hull.volume), np.asarray(hull.center_mass, float), np.asarray(hull.moment_inertia, float)
