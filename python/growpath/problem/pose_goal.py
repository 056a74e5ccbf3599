"""Tool-pose goals: ``[motion.goal] pose = {...}`` solved by inverse kinematics to a joint vector.

    [motion.goal]
    pose = { frame = "panda_hand", position = [0.3, 0.5, 0.35], quaternion = [0.0, 1.0, 0.0, 0.0] }
    # or rpy = [roll, pitch, yaw] instead of quaternion = [w, x, y, z];
    # optional: position_tolerance = 1e-6 (m), orientation_tolerance = 1e-6 (rad)

``frame`` is any URDF link below the base that moves with the chain (a chain link, or a link
fixed or locked to one, e.g. ``panda_hand`` or a finger when the tip is ``panda_link8``). The
pose is reached by the core's damped least squares IK (growpath._core.inverse_kinematics,
``crates/growpath/src/robot/inverse_kinematics.rs``) within the joint limits, from the start
posture (for the goal; from the middle of the limits for ``[motion.start] pose``) and 8
deterministic restarts; the converged solution nearest to that posture becomes the boundary
position. A pose that no start reaches within the tolerances is an error (one line, exit 2).

This is a first step: the goal posture is then *fixed* at the IK solution. Letting J_d choose the
posture on the pose's manifold (the pose as a constraint at t = T) is left for later.
``Problem.to_dict()`` writes the solved joint vector as ``position``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["POSE_KEYS", "pose_positions"]

POSE_KEYS = ("frame", "position", "quaternion", "rpy", "position_tolerance", "orientation_tolerance")
#: Restarts besides the first start.
RESTARTS = 8


def _frames(arm) -> dict[str, tuple[int, np.ndarray]]:
    """Each link that moves with the chain: (moving link index, pose in that link's frame)."""
    return {link: (group, np.asarray(pose)) for link, group, pose in arm.link_frames if group >= 0}


def pose_positions(parser, value, field: str, arm, q_start) -> np.ndarray:
    """The joint vector that puts ``value``'s frame at its pose (``parser``: the problem parser)."""
    from growpath import _core
    from growpath.problem.mesh import MeshError, quaternion_matrix
    from growpath.urdf import _rpy

    if arm is None:
        raise parser.fail(field, "pose goals need a URDF robot (a built-in robot has no named frames)", value)
    t = parser.table(value, field, POSE_KEYS, ("frame", "position"))
    frame = parser.string(t["frame"], f"{field}.frame")
    frames = _frames(arm)
    if frame not in frames:
        raise parser.fail(f"{field}.frame", f"not a link that moves with the chain {arm.base!r} -> {arm.tip!r} "
                          f"(links: {', '.join(sorted(frames))})", frame)
    if ("quaternion" in t) == ("rpy" in t):
        raise parser.fail(field, "needs exactly one of quaternion = [w, x, y, z] and rpy = [roll, pitch, yaw]", sorted(t))
    target = np.eye(4)
    target[:3, 3] = parser.point(t["position"], f"{field}.position")
    if "rpy" in t:
        target[:3, :3] = _rpy(*parser.vector(t["rpy"], f"{field}.rpy", 3, "roll, pitch, yaw"))
    else:
        try:
            target[:3, :3] = quaternion_matrix(*parser.vector(t["quaternion"], f"{field}.quaternion", 4, "w, x, y, z"))
        except MeshError as exc:
            raise parser.fail(f"{field}.quaternion", str(exc), t["quaternion"]) from None
    tolerances = [parser.positive(t.get(key, 1e-6), f"{field}.{key}") for key in ("position_tolerance", "orientation_tolerance")]
    link, offset = frames[frame]
    solutions = _core.inverse_kinematics(arm.build(), link, offset.tolist(), target.tolist(), [float(x) for x in q_start],
                                         tolerances[0], tolerances[1], RESTARTS)
    converged = [s for s in solutions if s["converged"]]
    if not converged:
        best = min(solutions, key=lambda s: (s["position_error"], s["orientation_error"]))
        raise parser.fail(field, f"no joint vector within the joint limits reaches this pose of {frame!r} "
                          f"({len(solutions)} IK starts; the closest misses it by {best['position_error']:.3g} m and "
                          f"{best['orientation_error']:.3g} rad)", t["position"])
    start = np.asarray(q_start, dtype=float)
    nearest = min(converged, key=lambda s: (float(np.sum((np.asarray(s["q"]) - start) ** 2)), s["start"]))
    return np.asarray(nearest["q"], dtype=float)


def middle_of_limits(arm) -> np.ndarray:
    """The middle of each joint's limits (0 for an unlimited joint)."""
    lower, upper = np.asarray(arm.lower, dtype=float), np.asarray(arm.upper, dtype=float)
    finite = np.isfinite(lower) & np.isfinite(upper)
    return np.where(finite, (np.where(finite, lower, 0.0) + np.where(finite, upper, 0.0)) / 2.0, 0.0)
