"""Mesh obstacles: a triangle mesh (any format trimesh reads) as convex pieces.

    [[obstacles]]
    name = "bracket"
    mesh = { file = "fixture.stl", scale = 1.0, pose = { position = [0.5, 0, 0], rpy = [0, 0, 0] }, threshold = 0.05 }

- ``file`` is relative to the problem file's folder and must lie inside it (symlinks followed).
  ``scale`` is a number or three (default 1); ``pose`` places the mesh in the base frame:
  ``position`` and either ``rpy`` (R = Rz Ry Rx) or ``quaternion = [w, x, y, z]`` (default the
  identity). The mesh must be a closed, consistently wound manifold with volume (trimesh's
  ``is_volume``); an empty, open or non-manifold mesh is refused.
- A convex mesh becomes its convex hull, one polytope obstacle named ``name``.
- A non-convex mesh is split by CoACD (approximate convex decomposition, ``pip install coacd``:
  Wei et al., SIGGRAPH 2022) with its concavity ``threshold`` (default 0.05, smaller = more
  pieces and closer to the mesh; seed 0, so the pieces are reproducible). The pieces become
  polytope obstacles ``name``, ``name/1``, ``name/2``, ... (their seeds at their vertex means).
- The decomposition is cached on disk by content hash (the mesh file's bytes, scale, threshold
  and CoACD version): in ``$GROWPATH_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/growpath`` or
  ``~/.cache/growpath``, as ``mesh-<sha256>.npz``.

The pieces are approximate. Each obstacle records its ``approximation``: the piece count and the
*deviation* (m), the largest distance from a point of the mesh's surface to the union of the
pieces, estimated on the mesh's vertices and 20 000 area-uniform surface samples (seed 0). The
clearance that growpath certifies is the clearance to the pieces; the clearance to the mesh
itself is at least that minus the deviation (a point of the robot at distance d from every
piece is at least d - deviation from every mesh point). ``outside`` is the reverse measure, how
far the pieces stick out of the mesh (conservative, so harmless, but it costs room).
"""

from __future__ import annotations

import hashlib
import io
import os
from dataclasses import dataclass

import numpy as np

from growpath.cache import cache_dir

__all__ = ["MeshError", "MeshPieces", "DEFAULT_THRESHOLD", "cache_dir", "load_mesh", "decompose", "deviation",
           "pose_matrix", "mesh_obstacles", "pieces_obstacles"]

#: CoACD's concavity threshold by default.
DEFAULT_THRESHOLD = 0.05
#: The keys of a ``mesh = {...}`` obstacle and of its ``pose``.
MESH_KEYS = ("file", "scale", "pose", "threshold")
MESH_POSE_KEYS = ("position", "rpy", "quaternion")
#: Surface samples for the deviation estimate.
DEVIATION_SAMPLES = 20_000


class MeshError(ValueError):
    """A mesh that cannot be used: its message is one line, without the file/field prefix."""


@dataclass(frozen=True)
class MeshPieces:
    """The convex pieces of a mesh in the mesh's (scaled) frame, and how far they deviate."""

    pieces: tuple[np.ndarray, ...]  #: vertices of each convex piece, (V_i, 3)
    convex: bool                    #: the mesh was convex: one piece, its hull
    deviation: float                #: largest distance from the mesh surface to the pieces (m)
    outside: float                  #: largest distance from the pieces' surfaces to the mesh (m)
    digest: str                     #: the cache key (sha256 hex)


def resolve_inside(file: str, folder: str) -> str:
    """The real path of ``file`` (relative to ``folder``), which must lie inside ``folder``."""
    real_folder = os.path.realpath(folder)
    real = os.path.realpath(os.path.join(real_folder, file))
    if os.path.commonpath([real, real_folder]) != real_folder:
        raise MeshError(f"mesh file {file!r} leaves the problem file's folder {real_folder} (resolves to {real}); refused")
    if not os.path.isfile(real):
        raise MeshError(f"mesh file {file!r} not found (looked for {real})")
    return real


def load_mesh(path: str):
    """A trimesh.Trimesh read from ``path``, checked to be a closed manifold with volume."""
    import trimesh

    with open(path, "rb") as fh:
        raw = fh.read()
    if raw.lstrip()[:1] == b"<":  # XML formats (COLLADA, ...): no DTDs
        from growpath.robot_files import UrdfError, refuse_dtd

        try:
            refuse_dtd(raw[: 1 << 20], path)
        except UrdfError as exc:
            raise MeshError(exc.what) from None
    kind = os.path.splitext(path)[1].lstrip(".").lower() or None
    try:
        mesh = trimesh.load(io.BytesIO(raw), file_type=kind, force="mesh", process=True)
    except Exception as exc:
        raise MeshError(f"cannot read mesh {os.path.basename(path)!r}: {exc}") from None
    return checked(mesh, os.path.basename(path)), raw


def checked(mesh, label: str):
    """``mesh`` if it is a usable closed manifold, else MeshError."""
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))))
    vertices = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=float)
    if len(faces) == 0 or len(vertices) < 4:
        raise MeshError(f"mesh {label!r} is empty (no triangles)")
    if not np.all(np.isfinite(vertices)):
        raise MeshError(f"mesh {label!r} has non-finite vertices")
    if not mesh.is_watertight:
        raise MeshError(f"mesh {label!r} is not a closed manifold (some edges do not join exactly two triangles)")
    if not mesh.is_winding_consistent:
        raise MeshError(f"mesh {label!r} has inconsistently wound triangles (not an orientable manifold)")
    if not mesh.volume > 0:
        raise MeshError(f"mesh {label!r} encloses no volume (flat, or wound inside out)")
    return mesh


def decompose(mesh, content: bytes, scale: np.ndarray, threshold: float, label: str) -> MeshPieces:
    """The convex pieces of ``mesh`` scaled by ``scale`` (cached by ``content``, scale and threshold)."""
    import trimesh

    scaled = mesh.copy()
    if not np.all(scale == 1.0):
        scaled.apply_transform(np.diag([*scale, 1.0]))  # trimesh re-winds the faces of a mirror image
    checked(scaled, label)
    convex = bool(scaled.is_convex)
    version = _coacd_version() if not convex else "convex"
    key = hashlib.sha256(b"growpath mesh pieces v1\0" + content + np.asarray(scale, dtype="<f8").tobytes()
                         + np.float64(threshold).tobytes() + version.encode()).hexdigest()
    cached = _read_cache(key)
    if cached is not None:
        return cached
    if convex:
        hull = trimesh.convex.convex_hull(scaled.vertices)
        pieces = (np.asarray(hull.vertices, dtype=float),)
    else:
        pieces = _coacd(scaled, threshold, label)
    inside, outside = deviation(scaled, pieces)
    result = MeshPieces(pieces, convex, 0.0 if convex else inside, 0.0 if convex else outside, key)
    _write_cache(result)
    return result


def _coacd_version() -> str:
    try:
        from importlib import metadata

        return "coacd " + metadata.version("coacd")
    except Exception:
        return "coacd ?"


def _coacd(mesh, threshold: float, label: str) -> tuple[np.ndarray, ...]:
    import trimesh

    try:
        import coacd
    except ImportError:
        raise MeshError(f"mesh {label!r} is not convex: its convex decomposition needs CoACD "
                        "(pip install coacd, or pip install 'growpath[mesh]')") from None
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64)),
                            threshold=float(threshold), seed=0)
    pieces = []
    for vertices, _faces in parts:
        hull = trimesh.convex.convex_hull(np.asarray(vertices, dtype=float))
        if hull.volume > 1e-12 * mesh.volume:
            pieces.append(np.asarray(hull.vertices, dtype=float))
    if not pieces:
        raise MeshError(f"CoACD found no convex pieces with volume in mesh {label!r}")
    return tuple(pieces)


def _distance_to_convex(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Each point's distance to the convex hull of ``vertices`` (0 inside)."""
    import trimesh

    from growpath.circumscribe import closest_on_triangles

    hull = trimesh.convex.convex_hull(vertices)
    normals = np.asarray(hull.face_normals, dtype=float)
    tri = np.asarray(hull.vertices, dtype=float)[np.asarray(hull.faces)]
    offsets = np.einsum("ij,ij->i", normals, tri[:, 0])
    out = np.zeros(len(points))
    outside = np.any(points @ normals.T - offsets > 0.0, axis=1)
    for chunk in np.array_split(np.flatnonzero(outside), max(1, int(np.sum(outside)) // 2000 + 1)):
        if len(chunk):
            out[chunk] = np.linalg.norm(points[chunk] - closest_on_triangles(points[chunk], tri), axis=1)
    return out


def deviation(mesh, pieces) -> tuple[float, float]:
    """(largest distance from the mesh's surface to the union of the pieces, largest distance
    from the pieces' surfaces to the mesh), both estimated on vertices and surface samples."""
    import trimesh

    samples = np.vstack([mesh.vertices, trimesh.sample.sample_surface(mesh, DEVIATION_SAMPLES, seed=0)[0]])
    inside = np.min([_distance_to_convex(samples, p) for p in pieces], axis=0)
    outer = []
    for p in pieces:
        hull = trimesh.convex.convex_hull(p)
        points = np.vstack([hull.vertices, trimesh.sample.sample_surface(hull, DEVIATION_SAMPLES // len(pieces) + 1, seed=0)[0]])
        signed = trimesh.proximity.signed_distance(mesh, points)  # > 0 inside the mesh
        outer.append(float(np.max(np.maximum(-signed, 0.0))))
    return float(np.max(inside)), float(max(outer))


def _cache_file(key: str) -> str:
    return os.path.join(cache_dir(), f"mesh-{key}.npz")


def _read_cache(key: str) -> MeshPieces | None:
    try:
        with np.load(_cache_file(key)) as data:
            count = int(data["count"])
            pieces = tuple(np.array(data[f"piece{i}"], dtype=float) for i in range(count))
            return MeshPieces(pieces, bool(data["convex"]), float(data["deviation"]), float(data["outside"]), key)
    except (OSError, KeyError, ValueError):
        return None


def _write_cache(result: MeshPieces) -> None:
    """Writes the decomposition whole, then renames it; a cache that cannot be written is skipped."""
    target = _cache_file(result.digest)
    try:
        os.makedirs(os.path.dirname(target), exist_ok=True)
        temporary = f"{target}.{os.getpid()}.partial"
        with open(temporary, "wb") as fh:
            np.savez(fh, count=len(result.pieces), convex=result.convex, deviation=result.deviation,
                     outside=result.outside, **{f"piece{i}": p for i, p in enumerate(result.pieces)})
        os.replace(temporary, target)
    except OSError:
        pass


# --------------------------------------------------------------------------------------------
# Problem-file tables -> obstacle tables


def quaternion_matrix(w: float, x: float, y: float, z: float) -> np.ndarray:
    """The rotation of a unit quaternion (normalised here)."""
    q = np.array([w, x, y, z], dtype=float)
    n = float(np.linalg.norm(q))
    if not n > 1e-9:
        raise MeshError("a quaternion must not be zero")
    w, x, y, z = q / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def pose_matrix(parser, value, field: str) -> np.ndarray:
    """A 4x4 pose from ``{position = [x, y, z], rpy = [r, p, y] | quaternion = [w, x, y, z]}``
    (``parser`` is the problem parser: its table/vector/point/fail helpers)."""
    from growpath.urdf import _rpy

    t = parser.table(value, field, MESH_POSE_KEYS)
    if "rpy" in t and "quaternion" in t:
        raise parser.fail(field, "give either rpy or quaternion, not both", sorted(t))
    pose = np.eye(4)
    pose[:3, 3] = parser.point(t.get("position", [0.0, 0.0, 0.0]), f"{field}.position")
    if "rpy" in t:
        pose[:3, :3] = _rpy(*parser.vector(t["rpy"], f"{field}.rpy", 3, "roll, pitch, yaw"))
    elif "quaternion" in t:
        q = parser.vector(t["quaternion"], f"{field}.quaternion", 4, "w, x, y, z")
        try:
            pose[:3, :3] = quaternion_matrix(*q)
        except MeshError as exc:
            raise parser.fail(f"{field}.quaternion", str(exc), t["quaternion"]) from None
    return pose


def mesh_obstacles(parser, value, name: str, field: str, folder: str) -> list[dict]:
    """The obstacle tables (polytopes, base frame) of a ``mesh = {...}`` entry."""
    t = parser.table(value, f"{field}.mesh", MESH_KEYS, ("file",))
    file = parser.string(t["file"], f"{field}.mesh.file")
    raw_scale = t.get("scale", 1.0)
    if isinstance(raw_scale, (list, tuple)):
        scale = np.array(parser.vector(raw_scale, f"{field}.mesh.scale", 3, "x, y, z factors", parser.positive))
    else:
        scale = np.full(3, parser.positive(raw_scale, f"{field}.mesh.scale"))
    pose = pose_matrix(parser, t.get("pose", {}), f"{field}.mesh.pose")
    threshold = parser.positive(t.get("threshold", DEFAULT_THRESHOLD), f"{field}.mesh.threshold")
    if not threshold <= 1.0:
        raise parser.fail(f"{field}.mesh.threshold", "must be in (0, 1] (CoACD's concavity threshold)", threshold)
    try:
        path = resolve_inside(file, folder)
        mesh, content = load_mesh(path)
        result = decompose(mesh, content, scale, threshold, file)
    except MeshError as exc:
        raise parser.fail(f"{field}.mesh.file", str(exc), file) from None
    method = "convex hull" if result.convex else f"CoACD threshold {threshold:g}"
    return pieces_obstacles(result, pose, name, f"mesh {file!r}", method)


def pieces_obstacles(result: MeshPieces, pose: np.ndarray, name: str, source: str, method: str) -> list[dict]:
    """Obstacle tables ``name``, ``name/1``, ... of the pieces placed at ``pose``."""
    out = []
    for i, piece in enumerate(result.pieces):
        vertices = piece @ pose[:3, :3].T + pose[:3, 3]
        out.append({
            "name": name if i == 0 else f"{name}/{i}",
            "polytope": {"vertices": vertices.tolist()},
            "approximation": {"source": source, "method": method, "piece": i, "pieces": len(result.pieces),
                              "deviation": result.deviation, "outside": result.outside},
        })
    return out
