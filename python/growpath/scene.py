"""The geometry of a stored search, for the figures and the viewer: obstacles and the robot's
collision bodies (polytopes, spheres, capsules and cylinders; the curved ones tessellated for drawing only,
sigma* always uses the exact body), the link poses at every sample of every path, the tip's
trace and the growth function sigma* of every link/obstacle pair at every sample.

Everything is computed from a results dict (``growpath.load_results``) with the native kinematics
and growth function; nothing is re-solved.

The *tip* of the arm is the centroid of the last link's collision-body vertices (of the drawn
meshes) that lie farthest along that link's x axis (for ``park3r``: the centre of link 3's far end face, (0.5, 0, 0) in the
link frame).

The *clearance* of a link/obstacle pair is ``(sigma* - 1) (d_i + d_j)`` with d the half diameter of
each body: the growth-distance analogue of a distance, positive when the bodies are apart, and
minus the penetration growth distance D^P when they overlap.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from growpath import _core
from growpath.planner import robot_model
from growpath.problem import Problem, problem_from_dict

__all__ = ["Body", "Polytope", "Scene", "cylinder_mesh", "polytope_faces", "round_mesh"]


def polytope_faces(vertices: np.ndarray, seed: np.ndarray) -> list[list[int]]:
    """The faces of the convex polytope with these vertices, each a loop of vertex indices in
    counter-clockwise order seen from outside."""
    vertices = np.asarray(vertices, dtype=float)
    info = _core.convex_body_info(vertices.tolist(), list(map(float, seed)))
    scale = max(1.0, float(np.abs(vertices).max()))
    faces = []
    for normal, offset in zip(info["face_normals"], info["face_offsets"]):
        n = np.asarray(normal, dtype=float)
        on_face = np.flatnonzero(np.abs(vertices @ n - offset) <= 1e-9 * scale)
        centre = vertices[on_face].mean(axis=0)
        u = vertices[on_face[0]] - centre
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
        angles = np.arctan2((vertices[on_face] - centre) @ v, (vertices[on_face] - centre) @ u)
        faces.append([int(i) for i in on_face[np.argsort(angles)]])
    return faces


def round_mesh(a, b, radius: float, segments: int = 16, rings: int = 8) -> tuple[np.ndarray, list[list[int]]]:
    """A drawing mesh of the points within ``radius`` of the segment [a, b] (a capsule; a sphere
    when a == b): vertices (V, 3) on the surface and faces (index loops, counter-clockwise seen
    from outside): ``segments`` around, ``rings`` (even) from pole to pole, the cylinder between
    the two hemispheres as one band of quads. Its vertices lie on the body, so the mesh is
    inscribed (drawing only)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    axis = b - a
    length = float(np.linalg.norm(axis))
    z = axis / length if length > 0 else np.array([0.0, 0.0, 1.0])
    u = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(z, u)
    phi = 2 * np.pi * np.arange(segments) / segments
    circle = np.outer(np.cos(phi), u) + np.outer(np.sin(phi), v)
    vertices = [a - radius * z]
    ring_start = []
    half = rings // 2
    for k in range(1, rings):
        theta = -np.pi / 2 + np.pi * k / rings
        centres = ([a] if k < half else [b]) if k != half else ([a, b] if length > 0 else [a])
        for c in centres:
            ring_start.append(len(vertices))
            vertices.extend(c + radius * (np.cos(theta) * circle + np.sin(theta) * z))
    vertices.append(b + radius * z)
    north = len(vertices) - 1
    faces = [[0, ring_start[0] + (i + 1) % segments, ring_start[0] + i] for i in range(segments)]
    for r0, r1 in zip(ring_start, ring_start[1:]):
        faces += [[r0 + i, r0 + (i + 1) % segments, r1 + (i + 1) % segments, r1 + i] for i in range(segments)]
    last = ring_start[-1]
    faces += [[north, last + i, last + (i + 1) % segments] for i in range(segments)]
    vertices = np.array(vertices)
    # Orient every face outwards (away from the nearest point of the segment).
    for f in faces:
        p = vertices[f]
        n = np.cross(p[1] - p[0], p[2] - p[0])
        c = p.mean(axis=0)
        t = 0.0 if length == 0 else float(np.clip((c - a) @ z / length, 0.0, 1.0))
        if n @ (c - (a + t * axis)) < 0:
            f.reverse()
    return vertices, faces


def cylinder_mesh(centre, axis, half_length: float, radius: float, segments: int = 32) -> tuple[np.ndarray, list[list[int]]]:
    """A drawing mesh of the solid cylinder ``centre + s axis + y`` (``|s| <= half_length``,
    ``y`` orthogonal to ``axis``, ``|y| <= radius``): the prism over the inscribed regular
    ``segments``-gon, faces counter-clockwise seen from outside (drawing only)."""
    c, z = np.asarray(centre, dtype=float), np.asarray(axis, dtype=float)
    z = z / np.linalg.norm(z)
    u = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(z, u)
    phi = 2 * np.pi * np.arange(segments) / segments
    rim = radius * (np.outer(np.cos(phi), u) + np.outer(np.sin(phi), v))
    vertices = np.vstack([c - half_length * z + rim, c + half_length * z + rim])
    n = segments
    faces = [list(range(n - 1, -1, -1)), list(range(n, 2 * n))]
    faces += [[i, (i + 1) % n, n + (i + 1) % n, n + i] for i in range(n)]
    return vertices, faces


@dataclass(frozen=True)
class Body:
    """A convex body in its own frame: ``spec`` the exact body (the dict of
    ``growpath._core.Robot.link_bodies``, accepted by ``growpath._core.growth_function``),
    ``kind`` its type ("polytope", "sphere", "capsule", "cylinder"), ``vertices`` (V, 3) and
    ``faces`` (index loops) what is drawn (the polytope itself, or a tessellation of a curved body),
    ``seed`` (3,), ``half_diameter`` d (of D^P)."""

    name: str
    vertices: np.ndarray
    seed: np.ndarray
    faces: list[list[int]]
    half_diameter: float
    spec: dict | None = None
    kind: str = "polytope"

    @classmethod
    def make(cls, name: str, vertices, seed) -> "Body":
        """A polytope from its vertices and seed."""
        return cls.from_spec(name, {"type": "polytope", "vertices": vertices, "seed": seed})

    @classmethod
    def from_spec(cls, name: str, spec) -> "Body":
        """A body from a body spec: a (vertices, seed) tuple or a dict (see ``growth_function``)."""
        if not isinstance(spec, dict):
            vertices, seed = spec
            spec = {"type": "polytope", "vertices": vertices, "seed": seed}
        spec = {k: (np.asarray(v, dtype=float).tolist() if k != "type" else v) for k, v in spec.items()}
        info = _core.convex_body_info(spec)
        seed = np.asarray(info["seed"], dtype=float)
        spec["seed"] = seed.tolist()
        kind = info["type"]
        if kind == "polytope":
            vertices = np.asarray(spec["vertices"], dtype=float)
            faces = polytope_faces(vertices, seed)
        elif kind == "sphere":
            vertices, faces = round_mesh(spec["centre"], spec["centre"], spec["radius"])
        elif kind == "capsule":
            vertices, faces = round_mesh(spec["a"], spec["b"], spec["radius"])
        elif kind == "cylinder":
            vertices, faces = cylinder_mesh(spec["centre"], spec["axis"], spec["half_length"], spec["radius"])
        else:
            raise ValueError(f"{name}: cannot draw a body of type {kind!r}")
        return cls(name, vertices, seed, faces, float(info["half_diameter"]), spec, kind)

    @property
    def smooth(self) -> bool:
        """Whether the body is curved (its mesh is a tessellation, drawn without facet edges)."""
        return self.kind != "polytope"

    def placed(self, pose: np.ndarray) -> np.ndarray:
        """The vertices in world coordinates under a 4x4 pose."""
        return self.vertices @ pose[:3, :3].T + pose[:3, 3]

    def triangles(self) -> list[list[int]]:
        """The faces as a triangle fan each (for a mesh)."""
        return [[f[0], f[i], f[i + 1]] for f in self.faces for i in range(1, len(f) - 1)]


#: The former name: every body used to be a polytope.
Polytope = Body



def dynamic_integrand(tau, qd, jerk, limits) -> np.ndarray:
    """The paper's F_d = sum_i (tau_i/tau_i^c)^2 + (omega_i/omega_i^c)^2 + (zeta_i/zeta_i^c)^2 per
    sample (rows of the (m, n) arrays), with the problem's ``limits`` as normalisers."""
    return (((np.asarray(tau) / limits.torque) ** 2).sum(1) + ((np.asarray(qd) / limits.velocity) ** 2).sum(1)
            + ((np.asarray(jerk) / limits.jerk) ** 2).sum(1))

class Scene:
    """The geometry of a results dict. ``bodies[b]`` is a robot collision body on link
    ``body_link[b]``; ``obstacles[j]`` an obstacle with its 4x4 pose ``obstacle_poses[j]``."""

    def __init__(self, data: dict):
        self.data = data
        self.problem: Problem = problem_from_dict(data["problem"], source="<results>")
        self.robot = robot_model(self.problem)
        self.bodies: list[Body] = []
        self.body_link: list[int] = []
        carried = self._carried_names()
        for link, bodies in enumerate(self.robot.link_bodies()):
            for b, spec in enumerate(bodies):
                name = carried.get((link, b)) or f"link {link + 1}" + (f".{b + 1}" if len(bodies) > 1 else "")
                self.bodies.append(Body.from_spec(name, spec))
                self.body_link.append(link)
        self.obstacles = [Body.from_spec(o.name, o.body_spec()) for o in self.problem.obstacles]
        self.obstacle_poses = [np.asarray(o.pose, dtype=float) for o in self.problem.obstacles]
        self.paths: list[dict] = data["paths"]
        self.best: int | None = data["best"]
        #: per path, how many optima it stands for where drawn (its class's, in a scene of the
        #: best optimum of each class: :meth:`with_paths`; else 1)
        self.stands_for: list[int] = [1] * len(self.paths)

    def with_paths(self, indices, stands_for=None) -> "Scene":
        """The same scene with only the paths ``indices`` (in that order), sharing the robot,
        bodies and obstacles; ``best`` follows its path (None if left out), ``stands_for`` gives
        per kept path how many optima it stands for. ``data`` stays the whole results dict."""
        kept = copy.copy(self)
        kept.__dict__.pop("link_poses", None)
        kept.__dict__.pop("_sigma", None)
        kept.paths = [self.paths[i] for i in indices]
        kept.best = list(indices).index(self.best) if self.best in indices else None
        kept.stands_for = [1] * len(kept.paths) if stands_for is None else list(stands_for)
        return kept

    def _carried_names(self) -> dict[tuple[int, int], str]:
        """(link, body) -> the carried object's name, for the bodies of ``[[robot.attached]]``."""
        if not self.problem.attached:
            return {}
        names = {o.name for o in self.problem.attached}
        return {(g, i): b.link for g, bodies in enumerate(self.problem.arm().link_bodies_info)
                for i, b in enumerate(bodies) if b.link in names}

    @property
    def n_links(self) -> int:
        return len(self.robot.link_bodies())

    def obstacle_seeds(self, path: int) -> list[np.ndarray]:
        """The chosen seed point of each obstacle for a path, in obstacle coordinates."""
        return [np.asarray(s, dtype=float) for s in self.paths[path]["seeds"]]

    def obstacle_seeds_world(self, path: int) -> list[np.ndarray]:
        return [pose[:3, :3] @ s + pose[:3, 3] for s, pose in zip(self.obstacle_seeds(path), self.obstacle_poses)]

    @cached_property
    def link_poses(self) -> list[np.ndarray]:
        """Per path, the link poses at the samples: array (l+1, links, 4, 4)."""
        out = []
        for p in self.paths:
            q = np.asarray(p["trajectory"]["q"], dtype=float)
            out.append(np.array([[np.asarray(T) for T in _core.forward_kinematics(self.robot, row.tolist())] for row in q]))
        return out

    def body_poses(self, path: int) -> np.ndarray:
        """Per path, the collision bodies' poses at the samples: (l+1, bodies, 4, 4)."""
        return self.link_poses[path][:, self.body_link]

    @property
    def tip_link(self) -> int:
        """The chain's last link (the links of dependent bodies come after it)."""
        return self.robot.dof - 1

    @cached_property
    def tip_point(self) -> np.ndarray:
        """The tip in the last link's frame (see the module docstring)."""
        last = self.tip_link
        vertices = np.vstack([b.vertices for b, link in zip(self.bodies, self.body_link) if link == last])
        far = vertices[:, 0] >= vertices[:, 0].max() - 1e-9 * max(1.0, abs(vertices[:, 0].max()))
        return vertices[far].mean(axis=0)

    def tip_trace(self, path: int) -> np.ndarray:
        """The tip in world coordinates at the samples of a path: (l+1, 3)."""
        T = self.link_poses[path][:, self.tip_link]
        return np.einsum("mij,j->mi", T[:, :3, :3], self.tip_point) + T[:, :3, 3]

    def sigma(self, path: int) -> np.ndarray:
        """sigma* of every body/obstacle pair at the samples of a path: (l+1, bodies, obstacles),
        the obstacles grown about the path's seed points, the bodies about their own."""
        cache = self.__dict__.setdefault("_sigma", {})
        if path not in cache:
            cache[path] = self.sigma_at(path, self.body_poses(path))
        return cache[path]

    def sigma_at(self, path: int, body_poses: np.ndarray) -> np.ndarray:
        """sigma* of every pair with the bodies at ``body_poses`` (m, bodies, 4, 4) and the
        obstacles grown about the path's seed points: (m, bodies, obstacles)."""
        obstacles = [{**o.spec, "seed": s.tolist()} for o, s in zip(self.obstacles, self.obstacle_seeds(path))]
        poses = np.ascontiguousarray(body_poses, dtype=float).reshape(-1, len(self.bodies), 4, 4)
        return _core.growth_functions([b.spec for b in self.bodies], poses, obstacles, np.asarray(self.obstacle_poses, dtype=float).reshape(-1, 4, 4))

    @cached_property
    def pair_half_diameters(self) -> np.ndarray:
        """d_i + d_j of every body/obstacle pair: (bodies, obstacles)."""
        return np.array([b.half_diameter for b in self.bodies])[:, None] + np.array([o.half_diameter for o in self.obstacles])[None, :]

    def clearance(self, path: int) -> np.ndarray:
        """(sigma* - 1)(d_i + d_j) of every pair at the samples: (l+1, bodies, obstacles)."""
        return (self.sigma(path) - 1.0) * self.pair_half_diameters

    def body_poses_at(self, q: np.ndarray) -> np.ndarray:
        """The collision bodies' poses at the joint positions ``q`` (m, n): (m, bodies, 4, 4)."""
        links = np.array([[np.asarray(T) for T in _core.forward_kinematics(self.robot, row.tolist())] for row in np.asarray(q, dtype=float)])
        return links[:, self.body_link]

    def frames(self, path: int, per_sample: int = 4) -> dict:
        """The path at ``per_sample`` frames per sampling interval, uniform in s and so in the
        fixed-time motion's t (``l per_sample + 1`` frames, frame ``per_sample m`` = sample m):
        ``s``, ``t`` (m,) and ``q`` (m, n), evaluated exactly from the stored B-spline
        coefficients by :func:`growpath.export.resample` (scipy). Without scipy, or with
        ``per_sample`` 1, the stored samples themselves."""
        p = self.paths[path]
        T, k, l = self.problem.time, self.problem.knot_intervals, self.problem.samples
        q = np.asarray(p["trajectory"]["q"], dtype=float)
        t = np.asarray(p["trajectory"]["t"], dtype=float)
        if per_sample > 1:
            try:
                from growpath.export import resample

                sampled = resample(p["coefficients"], T, l * per_sample / T)
            except ImportError:
                per_sample = 1
            else:
                t, q = sampled["t"], sampled["q"]
                t[-1] = T
        return {"s": t * (k / T), "t": t, "q": q, "per_sample": per_sample}

    def dynamic_integrand(self, path: int) -> np.ndarray:
        """F_d(t_m) at the path's samples: (l+1,) (see :func:`dynamic_integrand`)."""
        t = self.paths[path]["trajectory"]
        return dynamic_integrand(t["tau"], t["qd"], t["jerk"], self.problem.limits)

    def obstacle_term(self, path: int) -> np.ndarray:
        """sum over pairs of D^P^2 at each sample: (l+1,) (J_o is their plain sum)."""
        return (np.minimum(self.clearance(path), 0.0) ** 2).sum(axis=(1, 2))
