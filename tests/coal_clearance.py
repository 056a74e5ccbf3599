"""An independent check of a solved path's clearance: Coal's Euclidean distance between every
checked body pair of a part (each link body with each obstacle; or the self pairs, the base's
bodies included) on a dense exact resampling of the B-spline path (growpath.export.resample, 2 kHz by
default). Only the link poses come from growpath (``_core.forward_kinematics``); the bodies are
rebuilt as Coal shapes from their specs (polytopes as convex hulls)."""

from __future__ import annotations

import coal
import numpy as np

from growpath import _core
from growpath.export import resample
from growpath.planner import robot_model


def _rotation_z_to(direction):
    z = np.asarray(direction, dtype=float)
    z = z / np.linalg.norm(z)
    u = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    return np.column_stack([u, np.cross(z, u), z])


def coal_shape(spec):
    """(Coal geometry, 4x4 placement in the body's frame, bounding-ball centre, radius) of a body spec."""
    kind = spec["type"]
    place = np.eye(4)
    if kind == "polytope":
        v = np.asarray(spec["vertices"], dtype=float)
        points = coal.StdVec_Vec3s()
        for p in v:
            points.append(p)
        centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
        return coal.Convex.convexHull(points, False, None), place, centre, float(np.max(np.linalg.norm(v - centre, axis=1)))
    if kind == "sphere":
        place[:3, 3] = spec["centre"]
        return coal.Sphere(spec["radius"]), place, np.asarray(spec["centre"], float), float(spec["radius"])
    if kind == "capsule":
        a, b = np.asarray(spec["a"], float), np.asarray(spec["b"], float)
        length = float(np.linalg.norm(b - a))
        place[:3, :3] = _rotation_z_to(b - a)
        place[:3, 3] = 0.5 * (a + b)
        return coal.Capsule(spec["radius"], length), place, 0.5 * (a + b), 0.5 * length + float(spec["radius"])
    if kind == "cylinder":
        place[:3, :3] = _rotation_z_to(spec["axis"])
        place[:3, 3] = spec["centre"]
        h, r = float(spec["half_length"]), float(spec["radius"])
        return coal.Cylinder(r, 2 * h), place, np.asarray(spec["centre"], float), float(np.hypot(h, r))
    raise ValueError(f"unknown body type {kind!r}")


def _transform(pose):
    return coal.Transform3s(np.ascontiguousarray(pose[:3, :3]), np.ascontiguousarray(pose[:3, 3]))


def min_distance(problem, path, rate: float = 2000.0, skip_beyond: float = 0.05, part: str = "obstacles"):
    """(smallest Coal distance over the checked pairs of one part and every instant of a dense
    resampling at ``rate``, its instant, the pair): ``part`` "obstacles" (each link body with each
    obstacle) or "self" (the self body pairs and each link body with the robot's base bodies),
    less the allowed pairs (``Problem.native_pairs``). Pairs whose bounding balls are more than
    ``skip_beyond`` apart at an instant are left out there (their distance exceeds it)."""
    robot = robot_model(problem)
    native = problem.native_pairs()
    links = [[coal_shape(b) for b in bodies] for bodies in robot.link_bodies()]
    obstacles = []
    fixed = [(o.name, o.body_spec(), np.asarray(o.pose)) for o in problem.obstacles]
    fixed += [(name, spec, np.asarray(pose, dtype=float)) for name, spec, pose, _ in native.robot_bodies]
    for name, spec, pose in fixed:
        shape, place, centre, radius = coal_shape(spec)
        obstacles.append((name, shape, pose @ place, pose[:3, :3] @ centre + pose[:3, 3], radius))
    scene = len(problem.obstacles)
    allowed = set(native.allowed)
    wanted = range(scene) if part == "obstacles" else range(scene, len(obstacles))
    pairs = [(i, b, ("obstacle", j)) for i, bodies in enumerate(links) for b in range(len(bodies)) for j in wanted
             if ((i, b), j) not in allowed]
    if part == "self":
        pairs += [(a, b, ("link", c, d)) for (a, b), (c, d) in native.self_body_pairs]
    if not pairs:
        return np.inf, None, None
    sampled = resample(np.asarray(path.coefficients), problem.time, rate)
    # Bounding balls of every pair's two bodies, for a vectorised broad phase per instant.
    ends = [(i, links[i][b], other) for i, b, other in pairs]
    centres = lambda frames, link, centre: frames[link][:3, :3] @ centre + frames[link][:3, 3]  # noqa: E731
    radii = np.array([a[3] + (obstacles[o[1]][4] if o[0] == "obstacle" else links[o[1]][o[2]][3]) for _, a, o in ends])
    best = (np.inf, None, None)
    request = coal.DistanceRequest()
    for t, q in zip(sampled["t"], sampled["q"]):
        frames = [np.asarray(f) for f in _core.forward_kinematics(robot, list(map(float, q)))]
        world_a = np.array([centres(frames, i, a[2]) for i, a, _ in ends])
        world_b = np.array([obstacles[o[1]][3] if o[0] == "obstacle" else centres(frames, o[1], links[o[1]][o[2]][2]) for _, _, o in ends])
        near = np.flatnonzero(np.linalg.norm(world_a - world_b, axis=1) - radii <= skip_beyond)
        for p in near:
            i, (shape_a, place_a, _, _), other = ends[p]
            if other[0] == "obstacle":
                name, shape_b, pose_b, _, _ = obstacles[other[1]]
                label = f"link {i} body {pairs[p][1]} / obstacle {name!r}"
            else:
                shape_b, place_b, _, _ = links[other[1]][other[2]]
                pose_b = frames[other[1]] @ place_b
                label = f"link {i} body {pairs[p][1]} / link {other[1]} body {other[2]}"
            result = coal.DistanceResult()
            coal.distance(shape_a, _transform(frames[i] @ place_a), shape_b, _transform(pose_b), request, result)
            if result.min_distance < best[0]:
                best = (float(result.min_distance), float(t), label)
    return best
