"""The optional parts of growpath and the pip extras that install them (pyproject.toml's
``[project.optional-dependencies]``). A command that needs a missing one stops with one line
naming the extra, ``pip install 'growpath[urdf]'``, and exit status 2, never a traceback:
:func:`require` raises :class:`MissingExtra`, which ``growpath.cli`` reports.

The default commands (solve, demo, retime, plot, export, bench) need none of them; a problem
with a URDF robot needs ``urdf`` (its ``ProblemError`` names the extra), mesh obstacles need
``mesh`` (and MoveIt scenes ``scene``: PyYAML besides, not listed here since its module is
``yaml``), and batches on a Ray cluster need ``ray``.
"""

from __future__ import annotations

import importlib

#: The modules each extra provides, in the order they are imported.
EXTRAS = {
    "urdf": ("yourdfpy", "trimesh", "lxml"),
    "mesh": ("trimesh", "coacd"),
    "ray": ("ray",),
}


class MissingExtra(ImportError):
    """An optional module is not installed: ``"{purpose} needs the optional package {module}
    (pip install 'growpath[{extra}]')"``, one line."""

    def __init__(self, extra: str, module: str, purpose: str):
        self.extra, self.module, self.purpose = extra, module, purpose
        super().__init__(f"{purpose} needs the optional package {module} (pip install 'growpath[{extra}]')", name=module)


def require(extra: str, purpose: str) -> None:
    """Imports the modules of ``extra`` (a key of :data:`EXTRAS`); raises :class:`MissingExtra`
    for the first one that is missing. ``purpose`` says what needs them ("growpath batch --ray")."""
    for module in EXTRAS[extra]:
        try:
            importlib.import_module(module)
        except ImportError:
            raise MissingExtra(extra, module, purpose) from None
