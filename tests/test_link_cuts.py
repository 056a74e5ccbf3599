"""Non-convex link meshes cut into convex pieces (growpath.link_cuts): the pieces' hulls contain
the mesh, reach far less outside it than its hull, and convex or open meshes are left whole."""

import os

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")
from scipy.spatial import ConvexHull  # noqa: E402

from growpath.link_cuts import CUT_VOLUME_RATIO, cut_pieces  # noqa: E402
from growpath.problem.mesh import deviation  # noqa: E402
from growpath.urdf import package_data_dir  # noqa: E402


def ur5_mesh(name):
    folder = os.path.join(package_data_dir("example-robot-data"), "robots", "ur_description", "meshes", "ur5", "collision")
    return trimesh.load(os.path.join(folder, f"{name}.stl"), force="mesh", process=True)


def covered(mesh, pieces, samples=5000):
    """The fraction of the mesh's vertices and of points inside it that some piece's hull holds."""
    points = np.vstack([mesh.vertices, trimesh.sample.volume_mesh(mesh, samples)])
    inside = np.zeros(len(points), bool)
    for piece in pieces:
        equations = ConvexHull(piece.vertices).equations
        inside |= np.all(equations[:, :3] @ points.T + equations[:, 3:4] <= 1e-9, axis=0)
    return inside.mean()


@pytest.mark.parametrize("name, pieces_out", [("forearm", 0.0105), ("upperarm", 0.013)])
def test_the_ur5_arm_links_are_cut_into_three_pieces_that_hold_them(name, pieces_out):
    # Their hulls reach 37 mm outside the meshes (growpath.problem.mesh.deviation: surface
    # samples), the three pieces' hulls 10.1 and 12.6 mm; every vertex and interior point of the
    # mesh is in a piece; the pieces' volume is within 10 % of the mesh's (the hull: 46-55 % more).
    mesh = ur5_mesh(name)
    assert mesh.is_watertight and mesh.convex_hull.volume > CUT_VOLUME_RATIO * mesh.volume
    pieces = cut_pieces(mesh)
    assert len(pieces) == 3 and covered(mesh, pieces) == 1.0
    _, outside = deviation(mesh, [np.asarray(p.vertices) for p in pieces])
    assert outside < pieces_out, outside
    assert sum(p.volume for p in pieces) < 1.1 * mesh.volume


def test_convex_and_open_meshes_stay_whole():
    box = trimesh.creation.box(extents=(0.1, 0.2, 0.3))
    assert len(cut_pieces(box)) == 1
    # The UR5's shoulder (hull 1.06 times its volume) is left as its hull.
    assert len(cut_pieces(ur5_mesh("shoulder"))) == 1
    # A dumbbell, two 10 cm cubes on a 2 cm bar, 40 cm long: cut; with one face removed (not closed): whole.
    parts = [trimesh.creation.box(extents=(0.1, 0.1, 0.1)), trimesh.creation.box(extents=(0.2, 0.02, 0.02)), trimesh.creation.box(extents=(0.1, 0.1, 0.1))]
    parts[0].apply_translation((-0.15, 0, 0))
    parts[2].apply_translation((0.15, 0, 0))
    dumbbell = trimesh.boolean.union(parts) if trimesh.boolean.engines_available else trimesh.util.concatenate(parts)
    if dumbbell.is_watertight:
        pieces = cut_pieces(dumbbell)
        assert len(pieces) == 3 and covered(dumbbell, pieces) == 1.0
        assert sum(p.volume for p in pieces) < 1.02 * dumbbell.volume < 0.55 * dumbbell.convex_hull.volume
    open_mesh = ur5_mesh("forearm")
    open_mesh = trimesh.Trimesh(open_mesh.vertices, open_mesh.faces[1:], process=False)
    assert not open_mesh.is_watertight and len(cut_pieces(open_mesh)) == 1
