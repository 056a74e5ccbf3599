"""Tool-pose goals: ``[motion.goal] pose = {...}``, the goal posture free on the pose's manifold.

    [motion.goal]
    pose = { frame = "panda_hand", position = [0.3, 0.5, 0.35], quaternion = [0.0, 1.0, 0.0, 0.0] }
    # or rpy = [roll, pitch, yaw] instead of quaternion = [w, x, y, z];
    # optional: position_tolerance = 1e-6 (m), orientation_tolerance = 1e-6 (rad),
    #           free = true (false: the goal posture stays at the IK solution)

``frame`` is any URDF link below the base that moves with the chain (a chain link, or a link
fixed or locked to one, e.g. ``panda_hand`` or a finger when the tip is ``panda_link8``). The
pose is first reached by the core's damped least squares IK (growpath._core.inverse_kinematics,
``crates/growpath/src/robot/inverse_kinematics.rs``) within the joint limits, from the start
posture (for the goal; from the middle of the limits for ``[motion.start] pose``) and 8
deterministic restarts; the converged solution nearest to that posture becomes the boundary
position. A pose that no start reaches within the tolerances is an error (one line, exit 2).

With ``free = true`` (the default) that IK posture is only the initial value: the posture is a
variable of the optimisation, the frame's pose at t = T (or t = 0) an equality constraint of the
augmented Lagrangian with its exact gradient (``crates/growpath/src/objective/pose_goal.rs``),
so that J_d chooses the posture on the pose's manifold near the IK solution (for the Panda, its
self-motion), within the joint limits and the clearance margin (the samples at t = 0 and T are
the postures). A free pose is a constraint, so a problem without ``[constraints]`` is solved in
the constrained mode with joint limits and clearance 0 only (``Constraints.for_free_postures``),
not in the paper's penalty mode. ``free = false`` keeps the posture at the IK solution (the
first step of issue 14; the comparison in tests/test_pose_goal.py). The path's final posture and
its reached pose error are in the results (``PathResult.postures``, results.json ``postures``).

``Problem.to_dict()`` writes the IK posture as ``position`` beside ``pose``; given both, the
position is the posture (the initial value of a free one) and must put the frame at the pose to
the tolerances (no IK runs), so that a stored problem reads back to the same posture.
"""

from __future__ import annotations

import math

from dataclasses import dataclass, field

import numpy as np

from growpath.problem.fields import ArrayEq, frozen_array


@dataclass(frozen=True, eq=False)
class PoseGoal(ArrayEq):
    """A boundary given as a frame's pose: the request, where the frame sits on the chain, and
    the IK's converged postures (distinct, nearest to the reference posture first)."""

    frame: str
    position: np.ndarray  #: (3,) in the base frame (m)
    rotation: np.ndarray  #: (3, 3)
    position_tolerance: float
    orientation_tolerance: float
    free: bool  #: the posture is a variable of the optimisation (else fixed at the IK solution)
    link: int  #: index of the moving link that carries the frame
    offset: np.ndarray = field(repr=False)  #: (4, 4) the frame's pose in that link's frame
    ik_solutions: tuple[np.ndarray, ...] = field(default=(), repr=False)
    #: Index in ``ik_solutions`` of the posture used (0: the nearest to the reference posture).
    branch: int = 0
    #: Why each branch before ``branch`` was left out (their pair in collision or too close),
    #: when the nearest was not free (``growpath.planner.choose_ik_branches``).
    skipped: tuple[str, ...] = field(default=(), repr=False)

    @property
    def target(self) -> np.ndarray:
        """The requested pose as a 4 x 4 matrix."""
        t = np.eye(4)
        t[:3, :3], t[:3, 3] = self.rotation, self.position
        return t

    def native(self) -> tuple:
        """As ``growpath._core.Planner`` takes a free posture (link, offset, target, tolerances)."""
        return (self.link, self.offset.tolist(), self.target.tolist(), self.position_tolerance, self.orientation_tolerance)

    def to_dict(self) -> dict:
        w, x, y, z = _quaternion(self.rotation)
        return {"frame": self.frame, "position": self.position.tolist(), "quaternion": [w, x, y, z],
                "position_tolerance": self.position_tolerance, "orientation_tolerance": self.orientation_tolerance,
                "free": self.free}


def _quaternion(rotation: np.ndarray) -> list[float]:
    """[w, x, y, z] of a rotation matrix (Shepperd's method, w >= 0)."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(rotation).as_quat()
    return [float(v) for v in ((w, x, y, z) if w >= 0 else (-w, -x, -y, -z))]

__all__ = ["POSE_KEYS", "PoseGoal", "pose_positions", "ik_branches"]

POSE_KEYS = ("frame", "position", "quaternion", "rpy", "position_tolerance", "orientation_tolerance", "free")
#: Restarts besides the first start.
RESTARTS = 8
#: Restarts of the IK for a pose goal's other branches, when its nearest posture is not free.
BRANCH_RESTARTS = 48
#: IK solutions whose joints all lie within this of each other (rad or m) are one branch.
BRANCH_TOLERANCE = 0.05


def _frames(arm) -> dict[str, tuple[int, np.ndarray]]:
    """Each link that moves with the chain: (moving link index, pose in that link's frame)."""
    return {link: (group, np.asarray(pose)) for link, group, pose in arm.link_frames if 0 <= group < arm.dof}


def pose_positions(parser, value, field: str, arm, q_start, initial=None) -> tuple[np.ndarray, PoseGoal]:
    """The joint vector that puts ``value``'s frame at its pose (``parser``: the problem parser),
    and the :class:`PoseGoal`; ``initial``: a given initial posture (the IK refines it alone)."""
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
    free = parser.boolean(t.get("free", True), f"{field}.free")
    link, offset = frames[frame]
    reference = q_start if initial is None else initial
    solutions = _core.inverse_kinematics(arm.build(), link, offset.tolist(), target.tolist(), [float(x) for x in reference],
                                         tolerances[0], tolerances[1], RESTARTS if initial is None else 0,
                                         500 if initial is None else 0)
    converged = [s for s in solutions if s["converged"]]
    if not converged:
        best = min(solutions, key=lambda s: (s["position_error"], s["orientation_error"]))
        miss = f"{1e3 * best['position_error']:.1f} mm and {math.degrees(best['orientation_error']):.1f} deg"
        if initial is None:
            what = (f"no joint vector within the joint limits reaches this pose of {frame!r} ({len(solutions)} IK starts; "
                    f"the closest misses it by {miss}): move the pose within the arm's reach, or loosen "
                    f"position_tolerance / orientation_tolerance")
        else:
            what = (f"the given position does not put {frame!r} at this pose to the tolerances (it misses it by {miss}): "
                    f"give the position that does, or leave it out to let the IK find one")
        raise parser.fail(field, what, t["position"])
    start = np.asarray(q_start, dtype=float)
    ranked = sorted(converged, key=lambda s: (float(np.sum((np.asarray(s["q"]) - start) ** 2)), s["start"]))
    distinct: list[np.ndarray] = []
    for s in ranked:
        q = np.asarray(s["q"], dtype=float)
        if all(np.max(np.abs(q - other)) > 1e-3 for other in distinct):
            distinct.append(q)
    goal = PoseGoal(frame, frozen_array(target[:3, 3]), frozen_array(target[:3, :3]), tolerances[0], tolerances[1], free,
                    int(link), frozen_array(offset), tuple(frozen_array(q) for q in distinct))
    return np.asarray(ranked[0]["q"], dtype=float), goal


def middle_of_limits(arm) -> np.ndarray:
    """The middle of each joint's limits (0 for an unlimited joint)."""
    lower, upper = np.asarray(arm.lower, dtype=float), np.asarray(arm.upper, dtype=float)
    finite = np.isfinite(lower) & np.isfinite(upper)
    return np.where(finite, (np.where(finite, lower, 0.0) + np.where(finite, upper, 0.0)) / 2.0, 0.0)


def ik_branches(pose: PoseGoal, robot, reference, lower, upper) -> list[np.ndarray]:
    """The distinct IK solutions of ``pose`` within the joint limits ``lower``..``upper``: its
    branches (the elbow, wrist and shoulder sign patterns, and for a redundant arm postures spread
    over its self-motion). First ``pose.ik_solutions`` (the parse's, nearest ``reference``
    first), then those of :data:`BRANCH_RESTARTS` deterministic restarts of the core's IK spread
    over the joint limits, nearest ``reference`` first; a solution within
    :data:`BRANCH_TOLERANCE` of an earlier one (every joint) is that branch."""
    from growpath import _core

    reference = np.asarray(reference, dtype=float)
    solutions = _core.inverse_kinematics(robot, pose.link, pose.offset.tolist(), pose.target.tolist(), reference.tolist(),
                                         pose.position_tolerance, pose.orientation_tolerance, BRANCH_RESTARTS, 500)
    converged = sorted((s for s in solutions if s["converged"]), key=lambda s: (float(np.sum((np.asarray(s["q"]) - reference) ** 2)), s["start"]))
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    branches: list[np.ndarray] = []
    for q in [np.asarray(q, dtype=float) for q in pose.ik_solutions] + [np.asarray(s["q"], dtype=float) for s in converged]:
        within = bool(np.all(q >= lower) and np.all(q <= upper))
        if within and all(np.max(np.abs(q - b)) > BRANCH_TOLERANCE for b in branches):
            branches.append(q)
    return branches
