"""The test session's own cache folder: URDF imports and mesh decompositions (growpath.cache,
growpath.problem.mesh) go to a temporary folder, set in the environment so that the CLI
processes the tests start use it too, never the user's ~/.cache/growpath (a fresh clone's CI
starts with an empty cache, and so do the tests)."""

import atexit
import os
import shutil
import tempfile

_SESSION_CACHE = tempfile.mkdtemp(prefix="growpath-test-cache-")
os.environ["GROWPATH_CACHE_DIR"] = _SESSION_CACHE
atexit.register(shutil.rmtree, _SESSION_CACHE, ignore_errors=True)
