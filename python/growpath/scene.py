"""The geometry of a stored search, for the figures and the viewer: obstacles and the robot's
collision bodies as faceted polytopes, the link poses at every sample of every path, the tip's
trace and the growth function sigma* of every link/obstacle pair at every sample.

Everything is computed from a results dict (``growpath.load_results``) with the native kinematics
and growth function; nothing is re-solved.

The *tip* of the arm is the centroid of the last link's collision-body vertices that lie farthest
along that link's x axis (for ``park3r``: the centre of link 3's far end face, (0.5, 0, 0) in the
link frame).

The *clearance* of a link/obstacle pair is ``(sigma* - 1) (d_i + d_j)`` with d the half diameter of
each body: the growth-distance analogue of a distance, positive when the bodies are apart, and
minus the penetration growth distance D^P when they overlap.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from growpath import _core
from growpath.planner import robot_model
from growpath.problem import Problem, problem_from_dict

__all__ = ["Polytope", "Scene", "polytope_faces"]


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


@dataclass(frozen=True)
class Polytope:
    """A convex body in its own frame: ``vertices`` (V, 3), ``seed`` (3,), ``faces`` (index loops),
    ``half_diameter`` d (half the largest vertex-to-vertex distance)."""

    name: str
    vertices: np.ndarray
    seed: np.ndarray
    faces: list[list[int]]
    half_diameter: float

    @classmethod
    def make(cls, name: str, vertices, seed) -> "Polytope":
        vertices = np.asarray(vertices, dtype=float)
        seed = np.asarray(seed, dtype=float)
        info = _core.convex_body_info(vertices.tolist(), seed.tolist())
        return cls(name, vertices, seed, polytope_faces(vertices, seed), float(info["half_diameter"]))

    def placed(self, pose: np.ndarray) -> np.ndarray:
        """The vertices in world coordinates under a 4x4 pose."""
        return self.vertices @ pose[:3, :3].T + pose[:3, 3]

    def triangles(self) -> list[list[int]]:
        """The faces as a triangle fan each (for a mesh)."""
        return [[f[0], f[i], f[i + 1]] for f in self.faces for i in range(1, len(f) - 1)]


class Scene:
    """The geometry of a results dict. ``bodies[b]`` is a robot collision body on link
    ``body_link[b]``; ``obstacles[j]`` an obstacle with its 4x4 pose ``obstacle_poses[j]``."""

    def __init__(self, data: dict):
        self.data = data
        self.problem: Problem = problem_from_dict(data["problem"], source="<results>")
        self.robot = robot_model(self.problem)
        self.bodies: list[Polytope] = []
        self.body_link: list[int] = []
        for link, bodies in enumerate(self.robot.link_bodies()):
            for b, (vertices, seed) in enumerate(bodies):
                self.bodies.append(Polytope.make(f"link {link + 1}" + (f".{b + 1}" if len(bodies) > 1 else ""), vertices, seed))
                self.body_link.append(link)
        self.obstacles = [Polytope.make(o.name, o.vertices, o.seeds[0]) for o in self.problem.obstacles]
        self.obstacle_poses = [np.asarray(o.pose, dtype=float) for o in self.problem.obstacles]
        self.paths: list[dict] = data["paths"]
        self.best: int | None = data["best"]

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

    @cached_property
    def tip_point(self) -> np.ndarray:
        """The tip in the last link's frame (see the module docstring)."""
        last = self.n_links - 1
        vertices = np.vstack([b.vertices for b, link in zip(self.bodies, self.body_link) if link == last])
        far = vertices[:, 0] >= vertices[:, 0].max() - 1e-9 * max(1.0, abs(vertices[:, 0].max()))
        return vertices[far].mean(axis=0)

    def tip_trace(self, path: int) -> np.ndarray:
        """The tip in world coordinates at the samples of a path: (l+1, 3)."""
        T = self.link_poses[path][:, -1]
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
        seeds = [s.tolist() for s in self.obstacle_seeds(path)]
        bodies = [(b.vertices.tolist(), b.seed.tolist()) for b in self.bodies]
        obstacles = [(o.vertices.tolist(), P.tolist()) for o, P in zip(self.obstacles, self.obstacle_poses)]
        out = np.empty((body_poses.shape[0], len(self.bodies), len(self.obstacles)))
        for m in range(body_poses.shape[0]):
            for b, (vertices, seed) in enumerate(bodies):
                pose = body_poses[m, b].tolist()
                for j, (o_vertices, o_pose) in enumerate(obstacles):
                    out[m, b, j] = _core.growth_function(vertices, seed, pose, o_vertices, seeds[j], o_pose)
        return out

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
        """F_d(t_m) = sum_i (tau_i/tau_i^c)^2 + (omega_i/omega_i^c)^2 + (zeta_i/zeta_i^c)^2: (l+1,)."""
        t = self.paths[path]["trajectory"]
        lim = self.problem.limits
        return (((np.asarray(t["tau"]) / lim.torque) ** 2).sum(1) + ((np.asarray(t["qd"]) / lim.velocity) ** 2).sum(1)
                + ((np.asarray(t["jerk"]) / lim.jerk) ** 2).sum(1))

    def obstacle_term(self, path: int) -> np.ndarray:
        """sum over pairs of D^P^2 at each sample: (l+1,) (J_o is their plain sum)."""
        return (np.minimum(self.clearance(path), 0.0) ** 2).sum(axis=(1, 2))
