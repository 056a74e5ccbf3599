"""Non-convex link meshes cut into convex pieces: a link's collision bodies are convex, and the
hull of a bent or capped link mesh (the UR5's upper arm and forearm) reaches far outside it, so
that postures the meshes leave apart are refused. A closed mesh whose hull is more than
:data:`CUT_VOLUME_RATIO` times its volume is cut across its longest principal axis into three
pieces, each body the hull of its piece; the union of the hulls contains the mesh."""

import itertools

import numpy as np

#: A closed link mesh whose convex hull exceeds its volume by this ratio is cut into pieces.
CUT_VOLUME_RATIO = 1.3
#: The cut positions tried: these quantiles of the vertices along the longest principal axis.
CUT_QUANTILES = np.linspace(0.05, 0.95, 19)


def cut_pieces(mesh, hull=None) -> list:
    """The convex hulls of three pieces of a closed ``mesh`` (trimesh; ``hull`` its convex hull,
    where the caller has it), cut by two planes across its longest principal axis at the pair of
    :data:`CUT_QUANTILES` whose pieces' hulls have the least total volume; or ``[hull]`` where
    the hull is within :data:`CUT_VOLUME_RATIO` of the mesh's volume, the mesh is not closed, or
    no cut gains a tenth of the hull's volume. Every
    piece keeps the vertices of its cross-sections, so the union of the hulls contains the mesh.
    On the UR5's meshes (example-robot-data) the hulls then reach 9.8 mm (forearm) and 12.6 mm
    (upper arm) outside the mesh instead of 38 and 37 mm (``growpath.problem.mesh.deviation``);
    two cuts chosen by that distance itself do little better (about 0.5 mm, on fewer samples),
    more pieces plateau near 8-10 mm (the meshes' small dents)."""
    import trimesh

    hull = trimesh.convex.convex_hull(mesh.vertices) if hull is None else hull
    if not (mesh.is_watertight and mesh.volume > 0 and hull.volume > CUT_VOLUME_RATIO * mesh.volume):
        return [hull]
    vertices = np.asarray(mesh.vertices, dtype=float)
    _, axes = np.linalg.eigh(np.cov(vertices.T))
    axis = axes[:, -1]
    positions = np.quantile(vertices @ axis, CUT_QUANTILES)
    best = (0.9 * hull.volume, [hull])
    for cuts in itertools.combinations(positions, 2):
        pieces = []
        for lo, hi in zip((-np.inf, *cuts), (*cuts, np.inf)):
            part = mesh
            if np.isfinite(lo):
                part = part.slice_plane(axis * lo, axis, cap=False)
            if part is not None and len(part.vertices) and np.isfinite(hi):
                part = part.slice_plane(axis * hi, -axis, cap=False)
            if part is None or len(part.vertices) < 4:
                break
            try:
                pieces.append(trimesh.convex.convex_hull(part.vertices))
            except Exception:  # a flat piece: no hull with volume
                break
        if len(pieces) == 3 and all(p.volume > 0 for p in pieces):
            volume = sum(p.volume for p in pieces)
            if volume < best[0]:
                best = (volume, pieces)
    return best[1]
