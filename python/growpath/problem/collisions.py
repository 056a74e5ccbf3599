"""The body pairs a problem checks, with MoveIt's allowed-collision semantics.

Every collision body of the robot against every obstacle of the scene, the base link's bodies
included; every pair of the robot's own bodies on different rigid parts (the base group among
them), less the pairs the SRDF disables (``growpath.urdf.UrdfRobot.collision_pairs``); less the
pairs the problem allows to touch (``[allowed_collisions] pairs``, MoveIt's allowed collision
matrix: a base that stands on its table). The base group's bodies go to the native planner as
robot bodies, after the obstacles: fixed like them, but their pairs with the arm are self pairs
(the self margin). A base body and an obstacle are both fixed: their distance is one number,
checked once before any solve (``check_base_link_clear``).

    [allowed_collisions]
    pairs = [["panda_link0", "table"]]   # URDF link and obstacle (or a mesh object's pieces), or two links
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from growpath.problem.fields import FieldReader


@dataclass(frozen=True)
class NativePairs:
    """What ``growpath._core.Planner`` takes: ``self_body_pairs`` ((link, body), (link, body)),
    ``robot_bodies`` (name, body spec, pose, seed) placed after the obstacles, ``allowed``
    ((link, body), obstacle index) pairs left out."""

    self_body_pairs: tuple = ()
    robot_bodies: tuple = ()
    allowed: tuple = ()

    def count(self, link_bodies: Sequence[int], obstacles: int) -> int:
        """How many body pairs the planner checks (``PlanningProblem::body_pairs``)."""
        return sum(link_bodies) * (obstacles + len(self.robot_bodies)) - len(self.allowed) + len(self.self_body_pairs)


#: The keys ``[allowed_collisions]`` accepts.
ALLOWED_COLLISIONS_KEYS = ("pairs",)


def read_allowed_collisions(fields: FieldReader, value: Any) -> tuple[tuple[str, str], ...]:
    """``[allowed_collisions] pairs = [[a, b], ...]``: names only here; :func:`check_allowed_names`
    checks them against the robot's links and the obstacles."""
    t = fields.table(value, "allowed_collisions", ALLOWED_COLLISIONS_KEYS, ("pairs",))
    pairs = []
    for i, pair in enumerate(fields.array(t["pairs"], "allowed_collisions.pairs", "a list of [name, name] pairs")):
        field = f"allowed_collisions.pairs[{i}]"
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise fields.fail(field, "must be a pair [name, name] (a URDF link and an obstacle, or two links)", pair)
        pairs.append((fields.string(pair[0], f"{field}[0]"), fields.string(pair[1], f"{field}[1]")))
    return tuple(pairs)


def obstacle_matches(obstacle_name: str, name: str) -> bool:
    """Whether an allowed-collision name names this obstacle: itself, or the object whose pieces
    are ``name``, ``name/1``, ... (meshes, MoveIt objects of several shapes)."""
    return obstacle_name == name or obstacle_name.startswith(name + "/")


def allows(pairs, link: str, obstacle_name: str) -> bool:
    """Whether the allowed pairs let URDF link ``link`` touch the obstacle ``obstacle_name``."""
    return any((a == link and obstacle_matches(obstacle_name, b)) or (b == link and obstacle_matches(obstacle_name, a))
               for a, b in pairs)


def check_allowed_names(fields: FieldReader, pairs, link_names: Sequence[str], obstacle_names: Sequence[str]) -> None:
    """Each pair of ``[allowed_collisions]`` names a URDF link with collision geometry and an
    obstacle, or two such links (one-line error). (A scene's allowed collision matrix is not
    checked so: MoveIt's lists every link, with geometry or not, and pairs of objects.)"""
    links = set(link_names)
    for i, (a, b) in enumerate(pairs):
        for j, name in enumerate((a, b)):
            if name not in links and not any(obstacle_matches(o, name) for o in obstacle_names):
                raise fields.fail(f"allowed_collisions.pairs[{i}][{j}]",
                                  f"names no link of the robot with collision geometry and no obstacle "
                                  f"(links: {', '.join(sorted(links)) or 'none'})", name)
        if a not in links and b not in links:
            raise fields.fail(f"allowed_collisions.pairs[{i}]", "two obstacles never collide: name a robot link", [a, b])


def native_pairs(problem, obstacle_count: int) -> NativePairs:
    """The pairs of ``problem`` for the native planner: the URDF robot's self pairs and base
    bodies (none without ``self_collision``), the allowed contacts of the arm's bodies with the
    obstacles, and the link pairs the problem allows added to the SRDF's disabled ones."""
    if problem.urdf is None:
        if not problem.self_collision:
            return NativePairs()
        links = [(a, b) for a in range(problem.dof) for b in range(a + 2, problem.dof)]
        return NativePairs(self_body_pairs=tuple(((a, 0), (b, 0)) for a, b in links))
    from growpath.urdf import native_spec, read_srdf_disabled

    arm = problem.arm()
    info = arm.link_bodies_info
    allowed = problem.allowed_collisions
    allowed_links = {frozenset(p) for p in allowed}
    obstacle_allowed = [((g, i), j) for g, bodies in enumerate(info) for i, body in enumerate(bodies)
                        for j, o in enumerate(problem.obstacles) if allows(allowed, body.link, o.name)]
    if not problem.self_collision:
        return NativePairs(allowed=tuple(obstacle_allowed))
    disabled = (read_srdf_disabled(problem.urdf.srdf) if problem.urdf.srdf else set()) | allowed_links
    pairs = arm.collision_pairs(disabled, srdf=problem.urdf.srdf is not None)
    identity = np.eye(4).tolist()
    robot_bodies = tuple((f"robot base link {b.link!r} ({b.element})", spec, identity, _centre(spec))
                         for spec, b in zip((native_spec(s) for s in arm.base_bodies), arm.base_bodies_info))
    base_allowed = tuple((body, obstacle_count + k) for body, k in pairs.base_allowed)
    return NativePairs(self_body_pairs=pairs.self_pairs, robot_bodies=robot_bodies,
                       allowed=tuple(obstacle_allowed) + base_allowed)


def _centre(spec: dict) -> list[float]:
    """A point inside a body spec: its vertices' mean, or its centre."""
    if spec["type"] == "polytope":
        return np.mean(np.asarray(spec["vertices"], dtype=float), axis=0).tolist()
    if spec["type"] == "capsule":
        return (0.5 * (np.asarray(spec["a"], float) + np.asarray(spec["b"], float))).tolist()
    return [float(x) for x in spec["centre"]]

