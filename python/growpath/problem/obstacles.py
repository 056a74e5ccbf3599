"""``[[obstacles]]`` of a problem file: the convex obstacle shapes (box, polytope, sphere, capsule,
cylinder), their frames and seed points, read and checked into :class:`Obstacle` (the format and
the obstacle coordinates are in the docstring of :mod:`growpath.problem`); and the check that no
obstacle overlaps a URDF robot's fixed base link. Convexity and "strictly inside" are decided by
the native ``growpath._core`` (imported when first needed).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import json

import numpy as np

from growpath.problem.fields import ArrayEq, FieldReader, as_list, frozen_array

__all__ = ["OBSTACLE_KINDS", "Obstacle", "read_obstacles", "check_base_link_clear"]

#: The obstacle shapes of a problem file, each a key of an ``[[obstacles]]`` table.
OBSTACLE_KINDS = ("box", "polytope", "sphere", "capsule", "cylinder")

#: The keys (all required) of each curved obstacle's table.
#: The keys of an ``[[obstacles]]`` table and of its shape tables.
OBSTACLE_KEYS = ("name", *OBSTACLE_KINDS, "mesh", "seeds", "approximation")
BOX_KEYS = ("centre", "size", "rpy")
POLYTOPE_KEYS = ("vertices",)
APPROXIMATION_KEYS = ("source", "method", "piece", "pieces", "deviation", "outside")
CURVED_KEYS = {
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


@dataclass(frozen=True, eq=False)
class Obstacle(ArrayEq):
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
    #: and how closely (growpath.problem.mesh); None otherwise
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

    def to_dict(self) -> dict[str, Any]:
        """The ``[[obstacles]]`` entry of the file format (plain Python): name, the shape's table
        (base frame) and the seeds; read back by :func:`read_obstacles`."""
        entry: dict[str, Any] = {"name": self.name}
        if self.kind == "box":
            assert self.size is not None and self.rpy is not None
            entry["box"] = {
                "centre": self.pose[:3, 3].tolist(),
                "size": self.size.tolist(),
                "rpy": self.rpy.tolist(),
            }
        elif self.kind == "polytope":
            entry["polytope"] = {"vertices": self.base_vertices.tolist()}
            if self.approximation is not None:
                entry["approximation"] = dict(self.approximation)
        else:
            assert self.parameters is not None
            entry[self.kind] = {k: list(v) if isinstance(v, tuple) else v for k, v in self.parameters.items()}
        entry["seeds"] = self.seeds.tolist()
        return entry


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


def read_obstacles(fields: FieldReader, value: Any, scene: Sequence[tuple[str, dict]] = ()) -> tuple[Obstacle, ...]:
    """The ``[[obstacles]]`` array (a ``mesh`` entry gives one obstacle per convex piece), then
    the obstacles of a ``[scene]`` (``(field, obstacle table)`` pairs): every obstacle checked,
    their names unique."""
    items = fields.array(value, "obstacles", "an array of tables ([[obstacles]])")
    tables: list[tuple[str, Any]] = []
    for i, item in enumerate(items):
        if isinstance(item, Mapping) and "mesh" in item and not any(k in item for k in OBSTACLE_KINDS):
            tables += [(f"obstacles[{i}]", entry) for entry in _mesh_tables(fields, item, i)]
        else:
            tables.append((f"obstacles[{i}]", item))
    tables += list(scene)
    result: list[Obstacle] = []
    names: dict[str, str] = {}
    for i, (field, item) in enumerate(tables):
        obs = _obstacle(fields, item, i, field)
        if obs.name in names:
            raise fields.fail(
                f"{field}.name",
                f"duplicate obstacle name ({names[obs.name]} has it too)",
                obs.name,
            )
        names[obs.name] = field
        result.append(obs)
    return tuple(result)


def problem_folder(fields: FieldReader) -> str:
    """The problem file's folder (the working directory for a problem without a file)."""
    return os.path.dirname(os.path.abspath(fields.file)) if os.path.exists(fields.file) else os.getcwd()


def _mesh_tables(fields: FieldReader, value: Mapping, i: int) -> list[dict]:
    """The obstacle tables of one ``mesh = {...}`` entry (growpath.problem.mesh)."""
    from growpath.problem.mesh import mesh_obstacles

    field = f"obstacles[{i}]"
    t = fields.table(value, field, ("name", "mesh"), ("mesh",))
    name = fields.string(t["name"], f"{field}.name") if "name" in t else f"obstacle {i + 1}"
    return mesh_obstacles(fields, t["mesh"], name, field, problem_folder(fields))


def _approximation(fields: FieldReader, value: Any, field: str) -> dict[str, Any]:
    """An obstacle's ``approximation`` table (written by ``to_dict`` for mesh pieces and cones)."""
    t = dict(fields.table(value, field, APPROXIMATION_KEYS))
    for key in ("deviation", "outside"):
        if key in t:
            t[key] = fields.nonnegative(t[key], f"{field}.{key}")
    return t


def _obstacle(fields: FieldReader, value: Any, i: int, field: str | None = None) -> Obstacle:
    field = field or f"obstacles[{i}]"
    t = fields.table(value, field, OBSTACLE_KEYS)
    name = fields.string(t["name"], f"{field}.name") if "name" in t else f"obstacle {i + 1}"
    shapes = (*OBSTACLE_KINDS, "mesh")
    kinds = [k for k in shapes if k in t]
    if len(kinds) != 1:
        listed = ", ".join(repr(k) for k in shapes[:-1]) + f" and {shapes[-1]!r}"
        raise fields.fail(field, f"needs exactly one of the keys {listed}", sorted(kinds))
    approximation = None
    if "approximation" in t:
        if "polytope" not in t:
            raise fields.fail(f"{field}.approximation", "only a polytope can stand in for another shape", t["approximation"])
        approximation = _approximation(fields, t["approximation"], f"{field}.approximation")
    seeds_raw = t.get("seeds", [[0.0, 0.0, 0.0]])
    seeds = fields.points(seeds_raw, f"{field}.seeds", 1, "seed points in obstacle coordinates")
    kind = kinds[0]
    build = {"box": _box_obstacle, "polytope": _polytope_obstacle}.get(kind, _curved_obstacle)
    obstacle = build(fields, kind, t[kind], name, seeds, as_list(seeds_raw), field)
    return obstacle if approximation is None else dataclasses.replace(obstacle, approximation=approximation)


def _box_obstacle(fields: FieldReader, kind, value, name, seeds, seeds_raw, field) -> Obstacle:
    b = fields.table(value, f"{field}.box", BOX_KEYS, ("centre", "size"))
    centre = fields.point(b["centre"], f"{field}.box.centre")
    size = fields.vector(b["size"], f"{field}.box.size", 3, "edge lengths x, y, z", fields.positive)
    rpy = fields.vector(b.get("rpy", [0.0, 0.0, 0.0]), f"{field}.box.rpy", 3, "roll, pitch, yaw")
    half = size / 2.0
    for j, seed in enumerate(seeds):
        if not np.all(np.abs(seed) < half):
            raise fields.fail(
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
        vertices=frozen_array(corners),
        pose=frozen_array(pose),
        seeds=seeds,
        size=size,
        rpy=rpy,
        base_vertices=frozen_array(corners @ pose[:3, :3].T + centre),
    )


def _polytope_obstacle(fields: FieldReader, kind, value, name, seeds, seeds_raw, field) -> Obstacle:
    p = fields.table(value, f"{field}.polytope", POLYTOPE_KEYS, POLYTOPE_KEYS)
    vfield = f"{field}.polytope.vertices"
    base = fields.points(p["vertices"], vfield, 4, "a polytope needs at least 4 vertices")
    centroid = base.mean(axis=0)
    local = base - centroid
    from growpath._core import validate_convex_body as validate  # native, imported lazily

    verts = local.tolist()
    try:
        validate(verts, [0.0, 0.0, 0.0])
    except ValueError as exc:
        raise fields.fail(vfield, f"not a valid convex body: {exc}", p["vertices"]) from None
    for j, seed in enumerate(seeds):
        try:
            validate(verts, seed.tolist())
        except ValueError as exc:
            raise fields.fail(
                f"{field}.seeds[{j}]",
                f"seed point must lie strictly inside the polytope: {exc}",
                seeds_raw[j],
            ) from None
    return Obstacle(
        name=name,
        kind="polytope",
        vertices=frozen_array(local),
        pose=frozen_array(_translation(centroid)),
        seeds=seeds,
        size=None,
        rpy=None,
        base_vertices=base,
    )


def _curved_obstacle(fields: FieldReader, kind, value, name, seeds, seeds_raw, field) -> Obstacle:
    """A sphere, capsule or cylinder: its parameters (base frame), the frame at its centre."""
    f = f"{field}.{kind}"
    keys = CURVED_KEYS[kind]
    t = fields.table(value, f, CURVED_KEYS[kind], keys)
    parameters: dict[str, Any] = {}
    for key in keys:
        if key in ("radius", "half_length"):
            parameters[key] = fields.positive(t[key], f"{f}.{key}")
        else:
            parameters[key] = tuple(fields.point(t[key], f"{f}.{key}").tolist())
    if kind == "cylinder" and not np.linalg.norm(parameters["axis"]) > 0.0:
        raise fields.fail(f"{f}.axis", "must be a non-zero vector", t["axis"])
    if kind == "capsule" and parameters["a"] == parameters["b"]:
        raise fields.fail(f"{f}.b", "must differ from a (a capsule with a == b is a sphere: use sphere)", t["b"])
    origin = (np.add(parameters["a"], parameters["b"]) / 2.0) if kind == "capsule" else np.array(parameters["centre"])
    obstacle = Obstacle(
        name=name,
        kind=kind,
        vertices=frozen_array(np.empty((0, 3))),
        pose=frozen_array(_translation(origin)),
        seeds=seeds,
        size=None,
        rpy=None,
        base_vertices=frozen_array(np.empty((0, 3))),
        parameters=parameters,
    )
    from growpath._core import convex_body_info  # native, imported lazily

    for j, seed in enumerate(seeds):
        try:
            convex_body_info(obstacle.body_spec(seed))
        except ValueError:
            raise fields.fail(
                f"{field}.seeds[{j}]",
                f"seed point must lie strictly inside the {kind}: {_CURVED_INSIDE[kind].format(**parameters)} "
                f"(obstacle coordinates: origin at the {'midpoint of [a, b]' if kind == 'capsule' else 'centre'}, base axes)",
                seeds_raw[j],
            ) from None
    return obstacle


def check_base_link_clear(fields: FieldReader, arm, obstacles: Sequence[Obstacle], margin: float = 0.0,
                          allowed: Sequence[tuple[str, str]] = ()) -> None:
    """The base link is fixed: none of its collision bodies may overlap an obstacle (sigma* < 1)
    or come closer to it than the clearance ``margin``, for no path could move it away; unless
    the pair is allowed to touch (``[allowed_collisions]``: a base that stands on its table)."""
    from growpath._core import distance as gjk_distance, growth_function  # native, imported lazily
    from growpath.problem.collisions import allows
    from growpath.urdf import native_spec

    identity = np.eye(4).tolist()
    for body, info in zip(arm.base_bodies, arm.base_bodies_info, strict=True):
        spec = native_spec(body)
        for j, obs in enumerate(obstacles):
            if allows(allowed, info.link, obs.name):
                continue
            sigma = growth_function(spec, identity, obs.body_spec(), obs.pose.tolist())
            if sigma < 1.0:
                raise fields.fail(
                    f"obstacles[{j}]",
                    f"overlaps the fixed base link {info.link!r} ({info.element}): no path can avoid it; move the "
                    f"obstacle, or if the base stands on it allow the pair: [allowed_collisions] pairs = "
                    f"[[{json.dumps(info.link)}, {json.dumps(obs.name)}]]",
                    obs.name,
                )
            if margin > 0.0:
                _, distance = gjk_distance(spec, identity, obs.body_spec(), obs.pose.tolist())  # the upper bound
                if distance < margin:
                    raise fields.fail(
                        f"obstacles[{j}]",
                        f"is {1e3 * distance:.2f} mm from the fixed base link {info.link!r}, closer than the "
                        f"clearance margin of {1e3 * margin:.2f} mm: no path can hold it (allow the pair: "
                        f"[allowed_collisions] pairs = [[{json.dumps(info.link)}, {json.dumps(obs.name)}]])",
                        obs.name,
                    )
