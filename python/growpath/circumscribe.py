"""Circumscribed convex polytopes of convex shapes (the URDF import's collision bodies,
:mod:`growpath.urdf`): support planes pushed outwards by :data:`PLANE_MARGIN` against rounding,
first in the shape's initial directions, then cutting off the vertex farthest from the shape
while the vertex budget allows, so that the polytope always contains its shape. ``Hull`` is a
mesh's convex hull as such a shape, ``closest_on_triangles`` the closest point on triangles (also
used by mesh obstacles)."""

from __future__ import annotations

import numpy as np

__all__ = ["PLANE_MARGIN", "DOP14", "Hull", "closest_on_triangles", "polytope_vertices", "circumscribe"]

#: Outward push of every support plane of a circumscribed polytope (m), against rounding.
PLANE_MARGIN = 1e-9

DOP14 = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]
                  + [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
DOP14 /= np.linalg.norm(DOP14, axis=1, keepdims=True)


class Hull:
    """A convex hull (trimesh.Trimesh): support over its vertices, closest point over its faces."""

    def __init__(self, hull):
        self.v = np.asarray(hull.vertices, dtype=float)
        self.tri = self.v[np.asarray(hull.faces)]
        self.normals, self.offsets = np.asarray(hull.face_normals, dtype=float), None
        self.offsets = np.einsum("ij,ij->i", self.normals, self.tri[:, 0])
        self.centre = self.v.mean(axis=0)
        self.scale = float(np.max(np.linalg.norm(self.v - self.centre, axis=1)))
        self.initial_directions = lambda max_vertices: DOP14

    def support(self, d):
        return np.max(d @ self.v.T, axis=1)

    def excess(self, p):
        """The largest face-plane violation of each point (a lower bound of its distance) and
        that face's normal: cutting there makes the polytope's faces hull faces."""
        violation = p @ self.normals.T - self.offsets
        face = np.argmax(violation, axis=1)
        return self.normals[face], np.maximum(violation[np.arange(len(p)), face], 0.0)

    def closest(self, p):
        out = p.copy()
        outside = np.any(p @ self.normals.T - self.offsets > 0.0, axis=1)
        if np.any(outside):
            out[outside] = closest_on_triangles(p[outside], self.tri)
        return out


def closest_on_triangles(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """For each point, the closest point on the union of the triangles (Ericson, 5.1.5)."""
    a, b, c = (tri[None, :, k, :] for k in range(3))
    x = p[:, None, :]
    ab, ac, ax = b - a, c - a, x - a
    dot = lambda u, v: np.einsum("...k,...k->...", u, v)  # noqa: E731
    d1, d2 = dot(ab, ax), dot(ac, ax)
    bx, cx = x - b, x - c
    d3, d4 = dot(ab, bx), dot(ac, bx)
    d5, d6 = dot(ab, cx), dot(ac, cx)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v = np.where(denom != 0, vb / denom, 0.0)
        w = np.where(denom != 0, vc / denom, 0.0)
        result = a + ab * v[..., None] + ac * w[..., None]  # interior of the face
        # edges
        t_ab = np.where(d1 - d3 != 0, d1 / (d1 - d3), 0.0)
        t_ac = np.where(d2 - d6 != 0, d2 / (d2 - d6), 0.0)
        t_bc = np.where((d4 - d3) + (d5 - d6) != 0, (d4 - d3) / ((d4 - d3) + (d5 - d6)), 0.0)
    cases = [
        ((d1 <= 0) & (d2 <= 0), a + 0 * ab),
        ((d3 >= 0) & (d4 <= d3), b + 0 * ab),
        ((d6 >= 0) & (d5 <= d6), c + 0 * ab),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * t_ab[..., None]),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * t_ac[..., None]),
        ((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), b + (c - b) * t_bc[..., None]),
    ]
    chosen = np.zeros(d1.shape, dtype=bool)
    for mask, point in cases:
        take = mask & ~chosen
        result = np.where(take[..., None], point, result)
        chosen |= take
    dist = np.linalg.norm(result - x, axis=2)
    best = np.argmin(dist, axis=1)
    return result[np.arange(len(p)), best]


def polytope_vertices(directions, offsets, centre, tol):
    from scipy.spatial import HalfspaceIntersection

    halfspaces = np.column_stack([directions, -offsets])
    points = HalfspaceIntersection(halfspaces, centre).intersections
    # merge coincident vertices (where more than three planes meet)
    gaps = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2)
    duplicate = np.triu(gaps <= tol, k=1).any(axis=0)
    return points[~duplicate]


def circumscribe(shape, max_vertices: int) -> tuple[np.ndarray, float, int]:
    """A polytope that contains ``shape``, with at most ``max_vertices`` vertices: support planes
    in the shape's initial directions (a 14-DOP for a mesh hull), then greedily at the vertex farthest from the shape. Returns the
    vertices, the inflation (largest vertex distance from the shape, m) and the plane count."""
    tol = 1e-9 * shape.scale
    feature = 1e-6 * shape.scale  # shortest vertex spacing accepted: no slivers

    def build(dirs):
        offsets = shape.support(dirs) + PLANE_MARGIN
        vertices = polytope_vertices(dirs, offsets, shape.centre, tol)
        gaps, dist = shape.excess(vertices)
        spacing = np.linalg.norm(vertices[:, None] - vertices[None], axis=2)
        np.fill_diagonal(spacing, np.inf)
        return vertices, dist, gaps, float(spacing.min())

    directions = shape.initial_directions(max_vertices)
    vertices, dist, gaps, spacing = build(directions)
    if spacing < feature or len(vertices) > max_vertices:
        directions = DOP14[:6]  # the bounding box: 8 well-spaced vertices
        vertices, dist, gaps, spacing = build(directions)
    for _ in range(4 * max_vertices):
        accepted = False
        for worst in np.argsort(-dist)[:8]:  # the farthest vertex first; skip cuts that make slivers
            if dist[worst] <= 10 * PLANE_MARGIN:
                break
            new = gaps[worst] / np.linalg.norm(gaps[worst])
            if np.max(directions @ new) > 1.0 - 1e-12:
                continue
            candidate = np.vstack([directions, new])
            v2, d2, g2, spacing = build(candidate)
            if len(v2) > max_vertices or spacing < feature:
                continue
            directions, vertices, dist, gaps, accepted = candidate, v2, d2, g2, True
            break
        if not accepted:
            break
    # the inflation: the exact distance of the farthest vertex from the shape (the distance to a
    # convex set is convex, so over the polytope it is largest at a vertex)
    inflation = np.max(np.linalg.norm(vertices - shape.closest(vertices), axis=1))
    return vertices, float(inflation), len(directions)
