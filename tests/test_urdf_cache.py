"""The cache of URDF imports (growpath.cache): a second import of the same files reads the cache
(no mesh parsed), gives the same robot as the uncached import, and a changed mesh file, a changed
option or a corrupt entry makes it import again."""

import os
import shutil

import numpy as np
import pytest

from growpath import _core, cache, urdf
from growpath.urdf import load_urdf, package_data_dir


@pytest.fixture
def panda(tmp_path, monkeypatch):
    """A copy of example-robot-data's Panda (URDF and collision meshes) in a tmp folder, with the
    cache in another; returns the URDF path and its package folder."""
    monkeypatch.setenv("GROWPATH_CACHE_DIR", str(tmp_path / "cache"))
    source = os.path.join(package_data_dir("example-robot-data"), "robots", "panda_description")
    package = tmp_path / "example-robot-data"
    target = package / "robots" / "panda_description"
    shutil.copytree(os.path.join(source, "meshes", "collision"), target / "meshes" / "collision")
    (target / "urdf").mkdir(parents=True)
    shutil.copy(os.path.join(source, "urdf", "panda.urdf"), target / "urdf" / "panda.urdf")
    urdf._load_cached.cache_clear()
    cache.counts.clear()
    yield str(target / "urdf" / "panda.urdf"), str(package)
    urdf._load_cached.cache_clear()


def load(file, package, **options):
    urdf._load_cached.cache_clear()  # a new process: nothing in memory
    return load_urdf(file, tip="panda_hand", base="panda_link0", package_dirs=[package], **options)


def assert_same_robot(a, b):
    assert a is not b
    for name in ("placements", "axes", "lower", "upper", "velocity", "effort", "masses", "coms", "inertias", "gravity"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert a.joint_names == b.joint_names and a.bodies_info == b.bodies_info and a.base_bodies_info == b.base_bodies_info
    for bodies_a, bodies_b in zip(a.bodies + (a.base_bodies,), b.bodies + (b.base_bodies,), strict=True):
        for x, y in zip(bodies_a, bodies_b, strict=True):
            assert x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x), x["type"]
    q = np.linspace(-0.5, 0.5, a.dof).tolist()
    assert np.array_equal(_core.rnea(a.build(), q, q, q), _core.rnea(b.build(), q, q, q))


def test_the_second_import_reads_the_cache_without_parsing_a_mesh(panda, monkeypatch):
    file, package = panda
    first = load(file, package)
    assert cache.counts == {"miss": 1}
    entries = os.listdir(os.environ["GROWPATH_CACHE_DIR"])
    assert len(entries) == 1 and entries[0].startswith("urdf-") and entries[0].endswith(".pickle")

    import trimesh

    def no_mesh(*args, **kwargs):
        raise AssertionError("a mesh was parsed although the import is cached")

    monkeypatch.setattr(trimesh, "load", no_mesh)
    second = load(file, package)
    assert cache.counts["hit"] == 1
    assert_same_robot(first, second)


def test_a_changed_mesh_file_invalidates_the_entry(panda):
    file, package = panda
    first = load(file, package)
    mesh = os.path.join(package, "robots", "panda_description", "meshes", "collision", "link7.stl")
    import trimesh

    moved = trimesh.load(mesh, force="mesh")
    moved.apply_translation([0.05, 0.0, 0.0])
    moved.export(mesh)
    second = load(file, package)
    assert cache.counts["stale"] == 1 and cache.counts["hit"] == 0
    link7 = first.joint_names.index("panda_joint7")
    assert not np.allclose(first.bodies[link7][0]["vertices"], second.bodies[link7][0]["vertices"])
    third = load(file, package)  # the rewritten entry holds the new mesh
    assert cache.counts["hit"] == 1
    assert_same_robot(second, third)


def test_other_options_are_other_entries(panda):
    file, package = panda
    load(file, package)
    coarse = load(file, package, max_vertices=16)
    assert cache.counts == {"miss": 2}
    assert max(len(b["vertices"]) for link in coarse.bodies for b in link) <= 16
    assert len(os.listdir(os.environ["GROWPATH_CACHE_DIR"])) == 2


def test_a_corrupt_entry_is_ignored_and_rewritten(panda):
    file, package = panda
    first = load(file, package)
    folder = os.environ["GROWPATH_CACHE_DIR"]
    (entry,) = os.listdir(folder)
    with open(os.path.join(folder, entry), "r+b") as fh:
        fh.truncate(100)
    second = load(file, package)
    assert cache.counts["unreadable"] == 1
    assert_same_robot(first, second)
    load(file, package)
    assert cache.counts["hit"] == 1
