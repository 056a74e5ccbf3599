"""An independent check of a growpath path, of the robot as MoveIt models it.

The robot's collision model is Pinocchio's, built from the URDF itself (``pin.buildModelsFromUrdf``
with the package dirs): every collision element of every link (the base link and the links fixed
or locked below the chain included) on its real mesh or primitive, every pair of them that
``geom_model.addAllCollisionPairs()`` gives, minus the link pairs the SRDF disables
(``pin.removeCollisionPairs``). Coal computes the distances: robot vs every obstacle of the
problem file (read here with tomllib: boxes, spheres, cylinders) and the self pairs, at 2 kHz on
the path resampled exactly from its B-spline coefficients (``growpath.export.resample``), the
joints off the chain held at their locked values (the problem's ``locked_joints``, else 0 within
the joint's limits; a mimic joint at ``multiplier q_master + offset``, read from the URDF here).
Also checked: the URDF's position and velocity limits, its effort limits against the torques of
``pin.rnea``, and that the path starts and ends at the problem's start and goal. Objects the
robot carries (``[[robot.attached]]``: boxes, spheres, cylinders) are geometry objects on the
joint of their frame link, checked against every obstacle and every element but those on that
joint and their ``touch_links``; their payload is appended to that joint (``appendBodyToJoint``).

Nothing of growpath's collision model is used (not its pair list, not its bodies): that is the
point. The speed-up is exact: per instant, each element's bounding ball gives a lower bound of
every distance (a pair whose bound exceeds the band of interest is not computed), and the convex
hull of a mesh (Coal's, of the mesh's own vertices) gives a lower bound of the mesh's distance
(the mesh is computed only where its hull is closer than required).
"""

from __future__ import annotations

import math
import os
import tomllib
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

#: The rate of the check (Hz).
RATE_HZ = 2000.0
#: How far below the certified clearance margin a Coal distance on the real meshes may be (m).
CLEARANCE_TOLERANCE = 1e-4
#: Relative tolerance of the position, velocity and effort limits.
LIMIT_TOLERANCE = 1e-6
#: How far the path's ends may be from the problem's start and goal (rad or m).
BOUNDARY_TOLERANCE = 1e-9
#: Distances up to this much beyond what is required are computed (for the worst values reported).
BAND = 0.02


# --------------------------------------------------------------------------------------------
# The robot, from the URDF and SRDF alone


def _rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _bounding_ball(geometry) -> tuple[np.ndarray, float]:
    """A ball containing a Coal geometry, in its own frame: (centre, radius)."""
    if isinstance(geometry, coal.Box):
        return np.zeros(3), float(np.linalg.norm(geometry.halfSide))
    if isinstance(geometry, coal.Sphere):
        return np.zeros(3), float(geometry.radius)
    if isinstance(geometry, coal.Cylinder):
        return np.zeros(3), float(math.hypot(geometry.radius, geometry.halfLength))
    if isinstance(geometry, coal.Capsule):
        return np.zeros(3), float(geometry.radius + geometry.halfLength)
    vertices = np.array([geometry.point(i) for i in range(geometry.num_points)])
    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    return centre, float(np.max(np.linalg.norm(vertices - centre, axis=1)))


def _mimic_joints(urdf: str) -> dict[str, tuple[str, float, float]]:
    """URDF mimic joints: name -> (master, multiplier, offset)."""
    out = {}
    for joint in ElementTree.parse(urdf).getroot().findall("joint"):
        mimic = joint.find("mimic")
        if mimic is not None:
            out[joint.get("name")] = (mimic.get("joint"), float(mimic.get("multiplier", 1.0)), float(mimic.get("offset", 0.0)))
    return out


class Robot:
    """Pinocchio's model and collision model of a URDF, its SRDF's pairs, the chain's joints."""

    def __init__(self, urdf: str, package_dirs: list[str], srdf: str | None, chain: list[str],
                 locked_joints: dict[str, float] | None = None, attached: list[dict] | None = None):
        self.model, self.geom = pin.buildModelsFromUrdf(urdf, package_dirs, geometry_types=[pin.GeometryType.COLLISION])
        self.geom.addAllCollisionPairs()
        if srdf:
            pin.removeCollisionPairs(self.model, self.geom, srdf)
        # Carried objects after the SRDF's pairs are gone (the SRDF names links, not objects):
        # each shape against every element but those on its joint and its touch links.
        carried = [_attach(self.model, self.geom, table) for table in attached or []]
        objects = self.geom.geometryObjects
        self.link_of = [self.model.frames[g.parentFrame].name for g in objects]
        for name, _, first, count in carried:
            self.link_of[first:first + count] = [name] * count
        for _, touch, first, count in carried:
            for mine in range(first, first + count):
                for other in range(len(objects)):
                    if other == mine or objects[other].parentJoint == objects[mine].parentJoint or self.link_of[other] in touch:
                        continue
                    pair = pin.CollisionPair(min(mine, other), max(mine, other))
                    if not self.geom.existCollisionPair(pair):
                        self.geom.addCollisionPair(pair)
        self.data, self.gdata = self.model.createData(), self.geom.createData()
        self.pairs = [(p.first, p.second) for p in self.geom.collisionPairs]
        self.static = np.array([g.parentJoint == 0 for g in objects])
        self.meshes = [g.geometry for g in objects]  #: the real geometry: meshes (BVH) and primitives
        self.hulls = []  #: the meshes' convex hulls (Coal's, of their vertices); a primitive itself
        for mesh in self.meshes:
            if isinstance(mesh, coal.BVHModelBase):
                mesh.buildConvexHull(False, "Qt")
                self.hulls.append(mesh.convex)
            else:
                self.hulls.append(mesh)
        balls = [_bounding_ball(h) for h in self.hulls]
        self.ball_centres = np.array([c for c, _ in balls])
        self.ball_radii = np.array([r for _, r in balls])
        self.chain = list(chain)
        self.joint_ids = [self.model.getJointId(name) for name in chain]
        for name, jid in zip(chain, self.joint_ids):
            if jid >= self.model.njoints or self.model.joints[jid].nq != 1:
                raise ValueError(f"{urdf}: chain joint {name!r} is not a one-coordinate joint of Pinocchio's model")
        self.iq = np.array([self.model.joints[j].idx_q for j in self.joint_ids])
        self.iv = np.array([self.model.joints[j].idx_v for j in self.joint_ids])
        self.lower = self.model.lowerPositionLimit[self.iq]
        self.upper = self.model.upperPositionLimit[self.iq]
        self.velocity = self.model.velocityLimit[self.iv]
        self.effort = self.model.effortLimit[self.iv]
        self.q_rest = self._locked_configuration(urdf, locked_joints or {})

    def _locked_configuration(self, urdf: str, locked: dict[str, float]) -> np.ndarray:
        """The full configuration with every joint off the chain at its locked value."""
        q = pin.neutral(self.model)
        mimics = _mimic_joints(urdf)
        values = {}
        for jid in range(1, self.model.njoints):
            name = self.model.names[jid]
            if name in self.chain or name in mimics or self.model.joints[jid].nq != 1:
                continue
            i = self.model.joints[jid].idx_q
            values[name] = locked.get(name, float(np.clip(0.0, self.model.lowerPositionLimit[i], self.model.upperPositionLimit[i])))
        for name, (master, multiplier, offset) in mimics.items():
            if name not in self.chain and master in values and self.model.existJointName(name):
                values[name] = multiplier * values[master] + offset
        for name, value in values.items():
            q[self.model.joints[self.model.getJointId(name)].idx_q] = value
        return q

    def configuration(self, chain_q) -> np.ndarray:
        q = self.q_rest.copy()
        q[self.iq] = chain_q
        return q

    def placements(self, chain_q) -> tuple[np.ndarray, np.ndarray]:
        """Every collision element's rotation (m, 3, 3) and position (m, 3) at the chain's ``chain_q``."""
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.gdata, self.configuration(chain_q))
        rotations = np.array([m.rotation for m in self.gdata.oMg])
        positions = np.array([m.translation for m in self.gdata.oMg])
        return rotations, positions

    def pair_name(self, a: int, b: int) -> str:
        return f"{self.link_of[a]}/{self.link_of[b]}"


def _attach(model, geom, table: dict) -> tuple[str, set, int, int]:
    """A ``[[robot.attached]]`` table (boxes, spheres, cylinders) on Pinocchio's models: its
    shapes as geometry objects on the joint of its frame link, its payload appended to that joint
    (``appendBodyToJoint``; without ``com``/``inertia``, Coal's volumes and inertias of the shapes
    at uniform density). Returns (name, touch links, first geometry index, shape count)."""
    frame_id = model.getFrameId(table["frame"])
    frame = model.frames[frame_id]
    shapes = []
    for kind in ("box", "sphere", "cylinder"):
        entries = table.get(kind, [])
        for t in [entries] if isinstance(entries, dict) else entries:
            local = np.eye(4)
            if kind == "box":
                shape = coal.Box(*np.asarray(t["size"], dtype=float))
                local[:3, :3] = _rpy(*t.get("rpy", (0.0, 0.0, 0.0)))
            elif kind == "sphere":
                shape = coal.Sphere(t["radius"])
            else:
                shape = coal.Cylinder(t["radius"], 2.0 * t["half_length"])
                local[:3, :3] = _axis_rotation(t["axis"])
            local[:3, 3] = t["centre"]
            shapes.append((shape, pin.SE3(local)))
    if len(shapes) != sum(len([v] if isinstance(v, dict) else v) for k, v in table.items() if k in ("box", "sphere", "cylinder")) \
            or any(k in table for k in ("capsule", "polytope", "mesh")):
        raise ValueError(f"attached object {table['name']!r}: the independent check reads boxes, spheres and cylinders only")
    first = len(geom.geometryObjects)
    for k, (shape, local) in enumerate(shapes):
        geom.addGeometryObject(pin.GeometryObject(f"{table['name']}/{k}", frame.parentJoint, frame_id, frame.placement * local, shape))
    mass = float(table["mass"])
    volumes = [shape.computeVolume() for shape, _ in shapes]
    com = np.asarray(table["com"], dtype=float) if "com" in table else \
        sum(v * local.translation for v, (_, local) in zip(volumes, shapes)) / sum(volumes)
    if "inertia" in table:
        i = np.asarray(table["inertia"], dtype=float)
        inertia = i if i.shape == (3, 3) else np.array([[i[0], i[3], i[4]], [i[3], i[1], i[5]], [i[4], i[5], i[2]]])
    else:
        density, inertia = mass / sum(volumes), np.zeros((3, 3))
        for v, (shape, local) in zip(volumes, shapes):
            d = local.translation - com
            r = local.rotation
            inertia += density * (r @ shape.computeMomentofInertiaRelatedToCOM() @ r.T + v * (d @ d * np.eye(3) - np.outer(d, d)))
    model.appendBodyToJoint(frame.parentJoint, pin.Inertia(mass, com, inertia), frame.placement)
    return table["name"], set(table.get("touch_links", [])), first, len(shapes)


# --------------------------------------------------------------------------------------------
# Obstacles, from the problem file's [[obstacles]] tables


@dataclass
class Obstacle:
    name: str
    geometry: object
    rotation: np.ndarray
    position: np.ndarray
    kind: str
    size: np.ndarray = field(default_factory=lambda: np.zeros(3))  #: box half sizes, or (radius, half length)

    def lower_bounds(self, centres: np.ndarray) -> np.ndarray:
        """The distance of each point of ``centres`` (..., 3) to the obstacle (0 inside)."""
        local = (centres - self.position) @ self.rotation
        if self.kind == "box":
            return np.linalg.norm(np.maximum(np.abs(local) - self.size, 0.0), axis=-1)
        if self.kind == "sphere":
            return np.maximum(np.linalg.norm(local, axis=-1) - self.size[0], 0.0)
        radial = np.maximum(np.hypot(local[..., 0], local[..., 1]) - self.size[0], 0.0)
        return np.hypot(radial, np.maximum(np.abs(local[..., 2]) - self.size[1], 0.0))


def _axis_rotation(axis) -> np.ndarray:
    z = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def obstacles_of(tables: list[dict]) -> list[Obstacle]:
    """The problem file's ``[[obstacles]]`` (box, sphere, cylinder) as Coal shapes."""
    out = []
    for t in tables:
        if "box" in t:
            b = t["box"]
            half = np.asarray(b["size"], dtype=float) / 2.0
            out.append(Obstacle(t["name"], coal.Box(*(2.0 * half)), _rpy(*b.get("rpy", (0.0, 0.0, 0.0))),
                                np.asarray(b["centre"], dtype=float), "box", half))
        elif "sphere" in t:
            s = t["sphere"]
            out.append(Obstacle(t["name"], coal.Sphere(s["radius"]), np.eye(3), np.asarray(s["centre"], dtype=float),
                                "sphere", np.array([s["radius"], 0.0, 0.0])))
        elif "cylinder" in t:
            c = t["cylinder"]
            out.append(Obstacle(t["name"], coal.Cylinder(c["radius"], 2.0 * c["half_length"]), _axis_rotation(c["axis"]),
                                np.asarray(c["centre"], dtype=float), "cylinder", np.array([c["radius"], c["half_length"], 0.0])))
        else:
            raise ValueError(f"obstacle {t.get('name')!r}: the independent check reads boxes, spheres and cylinders only")
    return out


# --------------------------------------------------------------------------------------------
# Distances


_REQUEST = coal.DistanceRequest()


def _distance(a, ra, pa, b, rb, pb) -> float:
    result = coal.DistanceResult()
    coal.distance(a, coal.Transform3s(ra, pa), b, coal.Transform3s(rb, pb), _REQUEST, result)
    return float(result.min_distance)


def _exact(robot: Robot, i: int, ri, pi, other, other_hull, ro, po, required: float) -> float:
    """Coal's distance of element ``i`` (at ``ri, pi``) to ``other`` (at ``ro, po``; its convex
    hull ``other_hull``): the hulls' distance, and the real meshes' where the hulls are closer
    than ``required`` or touch (a hull contains its mesh: its distance is a lower bound; Coal
    gives overlapping shapes the distance 0, so at ``required = 0``, the self pairs, a hull
    distance of 0 says nothing of the meshes)."""
    hull = _distance(robot.hulls[i], ri, pi, other_hull, ro, po)
    mesh = robot.meshes[i]
    if hull > required or (mesh is robot.hulls[i] and other is other_hull):
        return hull
    return _distance(mesh, ri, pi, other, ro, po)


@dataclass
class Worst:
    """The smallest value found, its instant and what it belongs to."""

    value: float = math.inf
    t: float | None = None
    what: str = ""

    def update(self, value: float, t: float | None, what: str) -> None:
        if value < self.value:
            self.value, self.t, self.what = float(value), t, what

    def __str__(self) -> str:
        at = f" at t = {self.t:.4f} s" if self.t is not None else ""
        return f"{self.value * 1000:.2f} mm ({self.what}{at})" if math.isfinite(self.value) else "none near"


def _ball_centres(robot: Robot, rotations, positions) -> np.ndarray:
    return np.einsum("...ij,...j->...i", rotations, robot.ball_centres) + positions


def clearances(robot: Robot, obstacles: list[Obstacle], rotations, positions, times, obstacle_required: float,
               self_required: float, band: float = BAND, fixed: bool = True,
               allowed: frozenset = frozenset()) -> tuple[Worst, Worst]:
    """The worst obstacle and self distances over the instants ``times`` (placements (s, m, 3, 3)
    and (s, m, 3)), exact wherever a distance may be below what is required plus ``band``; the
    elements fixed to the world (the base link's) vs the obstacles only with ``fixed``; a (link,
    obstacle) pair in ``allowed`` (the file's [allowed_collisions], :func:`allowed_pairs`) left out."""
    centres = _ball_centres(robot, rotations, positions)  # (s, m, 3)
    worst_obstacle, worst_self = Worst(), Worst()
    for obstacle in obstacles:
        bound = obstacle.lower_bounds(centres) - robot.ball_radii  # (s, m)
        for s, i in zip(*map(np.ndarray.tolist, np.nonzero(bound < obstacle_required + band))):
            if robot.static[i] and (s > 0 or not fixed):
                continue  # a fixed element is where it was at the first instant
            if (robot.link_of[i], obstacle.name) in allowed:
                continue
            d = _exact(robot, i, rotations[s, i], positions[s, i], obstacle.geometry, obstacle.geometry,
                       obstacle.rotation, obstacle.position, obstacle_required)
            worst_obstacle.update(d, None if robot.static[i] else times[s], f"{robot.link_of[i]}/{obstacle.name}")
    if robot.pairs:
        a, b = np.array(robot.pairs).T
        bound = np.linalg.norm(centres[:, a] - centres[:, b], axis=-1) - robot.ball_radii[a] - robot.ball_radii[b]
        for s, k in zip(*map(np.ndarray.tolist, np.nonzero(bound < self_required + band))):
            i, j = robot.pairs[k]
            d = _exact(robot, i, rotations[s, i], positions[s, i], robot.meshes[j], robot.hulls[j],
                       rotations[s, j], positions[s, j], self_required)
            worst_self.update(d, times[s], robot.pair_name(i, j))
    return worst_obstacle, worst_self


def base_clearance(robot: Robot, obstacles: list[Obstacle], allowed: frozenset = frozenset()) -> Worst:
    """The worst distance of the elements fixed to the world (the base link's) to the obstacles,
    but the (link, obstacle) pairs in ``allowed``."""
    worst = Worst()
    fixed = [i for i in range(len(robot.meshes)) if robot.static[i]]
    if fixed:
        rotations, positions = robot.placements(robot.q_rest[robot.iq])
        for i in fixed:
            for o in (o for o in obstacles if (robot.link_of[i], o.name) not in allowed):
                worst.update(_exact(robot, i, rotations[i], positions[i], o.geometry, o.geometry, o.rotation, o.position,
                                    math.inf), None, f"{robot.link_of[i]}/{o.name}")
    return worst


def state_clearances(robot: Robot, obstacles: list[Obstacle], chain_q, obstacle_required: float,
                     self_required: float = 0.0) -> tuple[Worst, Worst]:
    """The worst obstacle and self distances at one posture."""
    rotations, positions = robot.placements(chain_q)
    return clearances(robot, obstacles, rotations[None], positions[None], [0.0], obstacle_required, self_required)


# --------------------------------------------------------------------------------------------
# One path


@dataclass
class PathCheck:
    """What the check found on one path: the worst values and every failure, one line each."""

    obstacle: Worst  #: the moving links vs the obstacles
    base: Worst  #: the links fixed to the world (the base link's) vs the obstacles
    self_pairs: Worst
    position: float  #: the largest excess over a position limit (rad or m; <= 0 holds)
    velocity: float  #: the largest |qd| / limit
    torque: float  #: the largest |tau| / effort limit
    start_error: float
    goal_error: float
    samples: int
    failures: list[str]

    @property
    def holds(self) -> bool:
        return not self.failures


def check_path(robot: Robot, obstacles: list[Obstacle], coefficients, time: float, start, goal, margin: float,
               rate: float = RATE_HZ, allowed: frozenset = frozenset()) -> PathCheck:
    """Checks one path (its n x (k+5) B-spline coefficients over ``time``) against the obstacles
    (every distance at least ``margin - CLEARANCE_TOLERANCE``, but the (link, obstacle) pairs in
    ``allowed``), the self pairs (no penetration), the URDF's limits and its ends."""
    from growpath.export import resample

    sampled = resample(np.asarray(coefficients, dtype=float), float(time), rate)
    t, q, qd, qdd = sampled["t"], sampled["q"], sampled["qd"], sampled["qdd"]
    placements = [robot.placements(row) for row in q]
    rotations = np.array([r for r, _ in placements])
    positions = np.array([p for _, p in placements])
    obstacle, self_pairs = clearances(robot, obstacles, rotations, positions, t, margin - CLEARANCE_TOLERANCE, 0.0,
                                      fixed=False, allowed=allowed)
    base = base_clearance(robot, obstacles, allowed)
    failures = []
    for worst in (obstacle, base):
        if worst.value < margin - CLEARANCE_TOLERANCE:
            failures.append(f"obstacle clearance {worst} below the certified {margin * 1000:.2f} mm")
    if self_pairs.value <= 0.0:
        failures.append(f"self-collision {self_pairs}")
    scale = LIMIT_TOLERANCE * np.maximum(1.0, np.maximum(np.abs(robot.lower), np.abs(robot.upper)))
    excess = np.maximum(robot.lower - q, q - robot.upper)  # (s, n)
    position = float(excess.max())
    if np.any(excess > scale):
        s, j = np.unravel_index(np.argmax(excess - scale), excess.shape)
        failures.append(f"{robot.chain[j]} {excess[s, j] * 1000:.3f} mrad past its limit at t = {t[s]:.4f} s")
    velocity = _ratio_check(np.abs(qd), robot.velocity, t, robot.chain, "velocity", failures)
    v = np.zeros(robot.model.nv)
    a = np.zeros(robot.model.nv)
    torques = np.empty_like(q)
    for s in range(len(t)):
        v[robot.iv], a[robot.iv] = qd[s], qdd[s]
        torques[s] = pin.rnea(robot.model, robot.data, robot.configuration(q[s]), v, a)[robot.iv]
    torque = _ratio_check(np.abs(torques), robot.effort, t, robot.chain, "torque", failures)
    start_error = float(np.max(np.abs(q[0] - np.asarray(start))))
    goal_error = float(np.max(np.abs(q[-1] - np.asarray(goal))))
    for end, error in (("start", start_error), ("goal", goal_error)):
        if error > BOUNDARY_TOLERANCE:
            failures.append(f"the path's {end} is {error:.3g} from the problem's")
    return PathCheck(obstacle, base, self_pairs, position, velocity, torque, start_error, goal_error, len(t), failures)


def _ratio_check(values, limits, t, names, what: str, failures: list[str]) -> float:
    """The largest ``values / limits`` over joints with a positive limit; a failure above 1."""
    ratios = np.where(limits > 0, values / np.where(limits > 0, limits, 1.0), 0.0)
    worst = float(ratios.max()) if ratios.size else 0.0
    if worst > 1.0 + LIMIT_TOLERANCE:
        s, j = np.unravel_index(np.argmax(ratios), ratios.shape)
        failures.append(f"{names[j]} {what} {values[s, j]:.6g} above its limit {limits[j]:.6g} at t = {t[s]:.4f} s")
    return worst


# --------------------------------------------------------------------------------------------
# From files


def package_root(distribution: str) -> str:
    """``.../share/<distribution>`` of an installed distribution (example-robot-data)."""
    from growpath.urdf import package_data_dir

    return package_data_dir(distribution)


def robot_of_problem(problem: dict, folder: str) -> Robot:
    """The :class:`Robot` of a problem file's ``[robot]`` table (``folder``: the file's folder)."""
    r = problem["robot"]
    root = package_root(r["urdf_package"]) if "urdf_package" in r else folder
    urdf = os.path.normpath(os.path.join(root, r["urdf"]))
    dirs = [os.path.dirname(root)] if "urdf_package" in r else [os.path.join(folder, d) for d in r.get("package_dirs", [])]
    srdf = os.path.normpath(os.path.join(root, r["srdf"])) if "srdf" in r else None
    chain = _chain(urdf, r.get("base"), r["tip"])
    return Robot(urdf, dirs, srdf, chain, dict(r.get("locked_joints", {})), r.get("attached", []))


def _chain(urdf: str, base: str | None, tip: str) -> list[str]:
    """The moving joints from ``base`` (default the root) down to ``tip``, from the URDF."""
    joints = {j.find("child").get("link"): (j.get("name"), j.get("type"), j.find("parent").get("link"))
              for j in ElementTree.parse(urdf).getroot().findall("joint")}
    chain, link = [], tip
    while link != base and link in joints:
        name, kind, parent = joints[link]
        if kind != "fixed":
            chain.append(name)
        link = parent
    return chain[::-1]


def allowed_pairs(problem: dict, obstacles: list[Obstacle]) -> frozenset:
    """The (link, obstacle) pairs of the file's ``[allowed_collisions] pairs`` (either order, as
    MoveIt's allowed collision matrix), read from the table itself."""
    names = {o.name for o in obstacles}
    out = set()
    for a, b in problem.get("allowed_collisions", {}).get("pairs", []):
        if b in names and a not in names:
            out.add((a, b))
        elif a in names and b not in names:
            out.add((b, a))
    return frozenset(out)


def load_problem_table(path: str) -> dict:
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def certified_margin(problem: dict, path: dict) -> float:
    """The clearance a path is held to: the problem's margin, or what growpath's certificate
    claims for it if that is less (the check then tests the certificate's claim)."""
    margin = float(problem.get("constraints", {}).get("clearance", 0.0))
    certificate = path.get("certificate") or {}
    claimed = certificate.get("min_clearance") if certificate.get("certified") else None
    return margin if claimed is None else min(margin, float(claimed))


def check_results(problem_file: str, results: dict, robot: Robot | None = None, rate: float = RATE_HZ) -> PathCheck:
    """Checks the best path of a growpath results dict against the problem file it solved, its
    clearance against :func:`certified_margin`."""
    problem = load_problem_table(problem_file)
    robot = robot or robot_of_problem(problem, os.path.dirname(os.path.abspath(problem_file)))
    path = results["paths"][results["best"]]
    motion = problem["motion"]
    margin = certified_margin(problem, path)
    obstacles = obstacles_of(problem.get("obstacles", []))
    return check_path(robot, obstacles, path["coefficients"], motion["time"], motion["start"]["position"],
                      motion["goal"]["position"], margin, rate, allowed_pairs(problem, obstacles))
