"""What a path that failed violates, named for the user: each body pair that overlaps or comes
closer than the clearance margin somewhere on [0, T] (named by URDF link and scene object, at
its deepest instant, with its depth), and each joint limit a hard constraint holds and a sample
exceeds; and the measure that picks a failed search's best candidate.

A collision entry comes from the clearance certificate (``_core.Planner.certify``: the least
clearance of each pair in each sampling interval where it is below the margin), grouped by
(kind, link, other) at the deepest instant; its depth is bracketed by the core's signed-distance
bounds (``Planner.signed_distance``, growpath::search::violations): ``depth_mm`` is what the
bodies certainly overlap by (exact for two polytopes), ``depth_max_mm`` what they overlap by at
most. For a margin entry the depth is how far inside the margin the pair comes.
"""

from __future__ import annotations

import math

import numpy as np

#: Violation kinds: two bodies overlap ("obstacle": a link and a scene object, "self": two
#: links), come closer than the margin ("... margin"), or a sample exceeds a joint limit.
COLLISION_KINDS = ("obstacle", "self")
LIMIT_KINDS = ("position limit", "velocity limit", "torque limit")


def violation_measure(path) -> tuple[float, float]:
    """The key that ranks the candidates of a search in which none converged (least first): the
    largest violation of any constraint family, each scaled by its limit or margin (constrained
    mode: the number the solver drives below its tolerance, comparable across families), or J_o
    (the paper's penalty mode: its obstacle term, zero exactly when no pair overlaps at a sample);
    then J_d, as among converged paths. The same as the core's ``PathSolution::violation``, which
    ranks the automatic search's failed full solves."""
    if path.constraints is not None:
        worst = max((v for v in path.constraints["max_violation"].values() if v is not None), default=0.0)
    else:
        worst = path.J_o
    return (float(worst), float(path.J_d))


def least_violating(paths) -> int | None:
    """The index of the path of least :func:`violation_measure` (None for no paths)."""
    return min(range(len(paths)), key=lambda i: violation_measure(paths[i])) if paths else None


def path_violations(problem, robot, planner, free, certificate: dict | None, trajectory) -> list[dict]:
    """Every violation of a path (``robot``: the problem's native robot, ``planner``: the native
    planner the path was certified with): the collisions, then the limits."""
    return collision_violations(problem, robot, planner, free, certificate) + limit_violations(problem, trajectory)


def side_names(problem, robot, planner, pair: int) -> tuple[str, str, str]:
    """(kind "obstacle" or "self", link, other) of body pair ``pair``: each robot body by the URDF
    link that holds its collision element (the native link's name for a built-in robot), the
    other side by the obstacle's name. The one place that names a pair's sides."""
    (link, body), (kind, index, other_body) = planner.pair_sides(pair)
    name = _body_namer(problem, robot)
    if kind == "obstacle" and index < len(problem.obstacles):
        return "obstacle", name(link, body), problem.obstacles[index].name
    if kind == "obstacle":  # one of the robot's fixed bodies, after the scene's obstacles
        return "self", name(link, body), problem.urdf.load().base_bodies_info[index - len(problem.obstacles)].link
    return "self", name(link, body), name(index, other_body)


def _body_namer(problem, robot):
    """(native link, body) -> the name of the link that holds that body."""
    if problem.urdf is not None:
        info = problem.arm().link_bodies_info
        return lambda link, body: info[link][body].link
    names = robot.link_names
    return lambda link, body: names[link]


def collision_violations(problem, robot, planner, free, certificate: dict | None) -> list[dict]:
    """The certificate's violations, one per (kind, link, other) at its deepest instant."""
    if not certificate or not certificate.get("violation_list"):
        return []
    margins = {"obstacle": float(certificate.get("required") or 0.0),
               "self": float(certificate.get("clearance_parts", {}).get("self pairs", {}).get("required") or 0.0)}
    deepest: dict[tuple, tuple] = {}
    for t, pair, clearance in certificate["violation_list"]:
        kind, link, other = side_names(problem, robot, planner, int(pair))
        key = (kind if clearance < 0 else f"{kind} margin", link, other)
        if key not in deepest or clearance < deepest[key][1]:
            deepest[key] = (float(t), float(clearance), int(pair))
    out = []
    for (kind, link, other), (t, _, pair) in deepest.items():
        lower, upper = planner.signed_distance(np.asarray(free, dtype=float), pair, t)
        entry = {"kind": kind, "link": link, "other": other, "instant": t}
        if kind in COLLISION_KINDS:
            entry.update(depth_mm=1e3 * max(-upper, 0.0), depth_max_mm=1e3 * max(-lower, 0.0))
        else:
            required = margins[kind.split()[0]]
            entry.update(depth_mm=1e3 * max(required - upper, 0.0), depth_max_mm=1e3 * max(required - lower, 0.0),
                         margin_mm=1e3 * required)
        out.append(entry)
    return sorted(out, key=lambda v: (-v["depth_mm"], v["kind"], v["link"], v["other"]))


def limit_violations(problem, trajectory) -> list[dict]:
    """Each joint limit that a hard constraint holds and a sample exceeds (beyond the solve's
    tolerance, relative to the limit), at its worst sample: joint, instant, value, limit, excess."""
    c = problem.constraints
    if c is None:
        return []
    t = np.asarray(trajectory.t)
    checks = []
    if c.joint_limits:
        lower, upper = joint_bounds(problem)
        if lower is not None:
            checks += [("position limit", np.asarray(trajectory.q), lower, upper)]
    if c.velocity_limits:
        limit = np.asarray(problem.limits.velocity, dtype=float)
        checks += [("velocity limit", np.asarray(trajectory.qd), -limit, limit)]
    if c.torque_limits:
        limit = np.asarray(problem.limits.torque, dtype=float)
        checks += [("torque limit", np.asarray(trajectory.tau), -limit, limit)]
    names = _joint_names(problem)
    out = []
    for kind, values, lo, hi in checks:
        for j in range(values.shape[1]):
            excess = np.maximum(values[:, j] - hi[j], lo[j] - values[:, j])
            m = int(np.argmax(excess))
            bound = hi[j] if values[m, j] > hi[j] else lo[j]
            if math.isfinite(bound) and excess[m] > c.tolerance * max(1.0, abs(bound)):
                out.append({"kind": kind, "joint": names[j], "instant": float(t[m]), "value": float(values[m, j]),
                            "limit": float(bound), "excess": float(excess[m])})
    return out


def joint_bounds(problem) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The robot's joint position limits (lower, upper), or (None, None) for a robot without."""
    if problem.urdf is not None:
        arm = problem.urdf.load()
        return np.asarray(arm.lower, dtype=float), np.asarray(arm.upper, dtype=float)
    from growpath.problem.robot import BUILTIN_ROBOT_JOINT_LIMITS

    bounds = BUILTIN_ROBOT_JOINT_LIMITS.get(problem.robot)
    return (None, None) if bounds is None else (np.asarray(bounds[0], dtype=float), np.asarray(bounds[1], dtype=float))


def _joint_names(problem) -> list[str]:
    if problem.urdf is not None:
        return list(problem.urdf.load().joint_names)
    return [f"joint {i + 1}" for i in range(problem.dof)]


def violation_text(v: dict) -> str:
    """One violation in words, e.g. "panda_link5 / obstacle 'box1': 12.3 mm deep at t = 0.41 s"."""
    if v["kind"] in LIMIT_KINDS:
        return f"{v['joint']} {v['kind']}: {v['value']:.4g} beyond {v['limit']:.4g} by {v['excess']:.3g} at t = {v['instant']:.4g} s"
    other = f"obstacle {v['other']!r}" if v["kind"].startswith("obstacle") else v["other"]
    how = "deep" if v["kind"] in COLLISION_KINDS else f"inside the {v['margin_mm']:.3g} mm margin"
    return f"{v['link']} / {other}: {v['depth_mm']:.3g} mm {how} at t = {v['instant']:.4g} s"


def clearance_parts(problem, robot, planner, certificate: dict) -> list[dict]:
    """The certificate's clearance parts (obstacle pairs, self pairs) as entries of its
    ``parts``: held, the least certified clearance (m, a lower bound over [0, T]) with its instant
    and its pair ("link / other", named by :func:`side_names`), the margin proven."""
    parts = []
    for name, part in certificate.get("clearance_parts", {}).items():
        if not part["pairs"]:
            continue
        worst = part["worst"]
        held = part["min_clearance"] > 0.0 and part["min_clearance"] >= part["required"] and not certificate.get("undecided")
        parts.append({
            "part": name, "held": bool(held), "pairs": part["pairs"],
            "worst": part["min_clearance"], "unit": "m", "required": part["required"],
            "instant": None if worst is None else worst[0],
            "where": None if worst is None else " / ".join(side_names(problem, robot, planner, int(worst[1]))[1:]),
        })
    return parts


def pair_text(problem, robot, planner, pair: int) -> str:
    """Body pair ``pair`` in the user's words: "panda_hand / obstacle 'wall'" or
    "panda_hand / panda_link3 (self)", by the URDF links that hold the bodies (:func:`side_names`)."""
    kind, link, other = side_names(problem, robot, planner, pair)
    return f"{link} / obstacle {other!r}" if kind == "obstacle" else f"{link} / {other} (self)"


def name_certificate_pairs(problem, robot, planner, certificate: dict) -> dict:
    """The certificate of ``Planner.certify`` with the pairs of "penetration", "undecided" and
    "violation" named by :func:`pair_text` (the native side names only the native link), and
    the pair indices it carried for that dropped."""
    certificate = dict(certificate)
    for key in ("penetration", "undecided", "violation"):
        pair = certificate.pop(f"{key}_pair", None)
        if certificate.get(key) is not None and pair is not None:
            entry = list(certificate[key])
            entry[1] = pair_text(problem, robot, planner, int(pair))
            certificate[key] = tuple(entry)
    return certificate


def boundary_fault_text(problem, robot, planner, fault: dict) -> str:
    """A start or goal posture that no path can have (``Planner.check_boundary_postures``), in
    the user's words: the URDF links and the scene object (:func:`side_names`), mm, and what to
    change."""
    posture = fault["boundary"]
    kind, link, other = side_names(problem, robot, planner, int(fault["pair"]))
    other = f"obstacle {other!r}" if kind == "obstacle" else f"link {other!r}"
    if "depth" in fault and kind == "self":
        return (f"the {posture} posture puts link {link!r} into {other} (self-collision, penetration growth distance "
                f"{1e3 * fault['depth']:.2f} mm): no path can leave or reach it; change motion.{posture}, or allow the "
                f"pair in [allowed_collisions] if they may touch")
    if "depth" in fault:
        return (f"the {posture} posture puts link {link!r} inside {other} (penetration growth distance {1e3 * fault['depth']:.2f} mm): "
                f"no path can leave or reach it; move motion.{posture} clear of it, or move the obstacle")
    which, key = ("self margin", "self_clearance") if kind == "self" else ("clearance margin", "clearance")
    return (f"the {posture} posture puts link {link!r} and {other} {1e3 * fault['distance']:.2f} mm apart, closer than the "
            f"{which} of {1e3 * fault['margin']:.2f} mm: move motion.{posture} away from it, or lower [constraints] {key}")
