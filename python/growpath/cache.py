"""growpath's cache on disk: its folder and the cache of URDF imports.

The folder is ``$GROWPATH_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/growpath`` or
``~/.cache/growpath``; mesh obstacles' decompositions (:mod:`growpath.problem.mesh`) and URDF
imports (:func:`cached_import`) live there.

A URDF import (its meshes loaded, their convex hulls and circumscribed polytopes,
:mod:`growpath.urdf`) is the slow part of reading a problem with a mesh robot. It is stored as
``urdf-<key>.pickle``, the key being the SHA-256 of the URDF file's bytes, the import options
(chain ends, package folders, gravity, vertex budget, locked joints) and the growpath version.
The entry names every mesh file the import read with the SHA-256 of its bytes; an entry is used
only when all of them still hash the same, so a changed, moved or deleted mesh makes it stale: the
import runs again and rewrites it. An entry that cannot be read (truncated, from another Python, not
an entry) is ignored and rewritten the same way; a cache that cannot be written is skipped. The
SRDF is not part of the import (it is read, and its pairs chosen, per problem) and so not of the
key. ``counts`` counts hits, misses, stale and unreadable entries (for tests and benchmarks).
"""

from __future__ import annotations

import collections
import hashlib
import json
import os
import pickle
from typing import Any, Callable, Sequence

__all__ = ["cache_dir", "file_digest", "cached_import", "counts"]

#: The entries' layout; an entry of another layout is unreadable (rewritten).
ENTRY_FORMAT = 2
#: "hit", "miss" (no entry), "stale" (a mesh changed), "unreadable" (a corrupt entry).
counts: collections.Counter = collections.Counter()


def cache_dir() -> str:
    """Where growpath caches: $GROWPATH_CACHE_DIR, else $XDG_CACHE_HOME/growpath or ~/.cache/growpath."""
    explicit = os.environ.get("GROWPATH_CACHE_DIR")
    if explicit:
        return explicit
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "growpath")


def file_digest(path: str) -> str | None:
    """SHA-256 of a file's bytes (hex), None if it cannot be read."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                digest.update(block)
    except OSError:
        return None
    return digest.hexdigest()


def _key(urdf_digest: str, options: dict) -> str:
    from growpath._version import __version__

    text = json.dumps({"urdf": urdf_digest, "options": options, "version": __version__, "format": ENTRY_FORMAT}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def cached_import(urdf: str, options: dict, load: Callable[[], tuple[Any, Sequence[str]]], kind: type) -> Any:
    """The import of the URDF file ``urdf`` with ``options`` (JSON-serialisable), from the cache
    when a valid entry holds it, else ``load()``, which returns (the import, the mesh files it
    read) and whose result is then stored. ``kind`` is the import's type: an entry holding
    anything else is unreadable. Errors of ``load`` pass through (nothing is stored)."""
    urdf_digest = file_digest(urdf)
    if urdf_digest is None:  # the import itself says what is wrong with the file
        return load()[0]
    entry_file = os.path.join(cache_dir(), f"urdf-{_key(urdf_digest, options)}.pickle")
    found = _read_entry(entry_file, kind)
    if found is not None:
        robot, meshes = found
        if all(file_digest(path) == digest for path, digest in meshes):
            counts["hit"] += 1
            return robot
        counts["stale"] += 1
    robot, files = load()
    meshes = sorted({(path, file_digest(path)) for path in files})
    _write_entry(entry_file, robot, meshes)
    return robot


def _read_entry(entry_file: str, kind: type):
    """(import, [(mesh path, digest)]) of an entry, or None if there is none or it is unreadable."""
    if not os.path.exists(entry_file):
        counts["miss"] += 1
        return None
    try:
        with open(entry_file, "rb") as fh:
            entry = pickle.load(fh)
        if not (isinstance(entry, dict) and entry.get("format") == ENTRY_FORMAT and isinstance(entry.get("robot"), kind)):
            raise ValueError("not a URDF import entry")
        meshes = [(str(path), str(digest)) for path, digest in entry["meshes"]]
    except Exception:  # a corrupt entry of any kind is only a miss
        counts["unreadable"] += 1
        return None
    return entry["robot"], meshes


def _write_entry(entry_file: str, robot: Any, meshes: list) -> None:
    """Writes the entry whole, then renames it into place (readers never see part of one)."""
    try:
        os.makedirs(os.path.dirname(entry_file), exist_ok=True)
        temporary = f"{entry_file}.{os.getpid()}.partial"
        with open(temporary, "wb") as fh:
            pickle.dump({"format": ENTRY_FORMAT, "robot": robot, "meshes": meshes}, fh, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(temporary, entry_file)
    except (OSError, pickle.PicklingError):
        pass
