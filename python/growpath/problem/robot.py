"""``[robot]`` of a problem file: a built-in robot (its joint count and limits are known here, the
robot itself is the Rust crate's) or a URDF chain, read by :mod:`growpath.urdf` into a
:class:`~growpath.urdf.UrdfRobot` (see the docstring of :mod:`growpath.problem` for the keys).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from growpath.problem.fields import FieldReader
from growpath.urdf import DEFAULT_MAX_VERTICES

__all__ = ["BUILTIN_ROBOT_DOF", "BUILTIN_ROBOT_JOINT_LIMITS", "UrdfSource", "read_robot"]

#: Joint count of each built-in robot (the robots themselves live in the Rust crate; this table
#: keeps problem validation independent of the native build).
BUILTIN_ROBOT_DOF: dict[str, int] = {"park3r": 3}

#: Joint limits of each built-in robot: None (no limits) or a pair (lower, upper) of per-joint
#: sequences; start and goal positions must satisfy lower <= q <= upper.
BUILTIN_ROBOT_JOINT_LIMITS: dict[str, tuple[Sequence[float], Sequence[float]] | None] = {
    "park3r": None
}

#: The keys ``[robot]`` accepts for a built-in robot and for a URDF robot.
BUILTIN_ROBOT_KEYS = ("builtin", "self_collision")
URDF_ROBOT_KEYS = ("urdf", "tip", "base", "package_dirs", "urdf_package", "max_vertices", "srdf", "self_collision",
                   "locked_joints", "attached")


@dataclass(frozen=True)
class UrdfSource:
    """Where a URDF robot comes from: absolute paths, the chain's end links, the vertex budget."""

    file: str
    package_dirs: tuple[str, ...]
    base: str | None
    tip: str
    max_vertices: int = DEFAULT_MAX_VERTICES
    srdf: str | None = None  #: absolute path of the SRDF, if any
    locked_joints: tuple[tuple[str, float], ...] = ()  #: joints off the chain and their values

    def load(self):
        """The :class:`growpath.urdf.UrdfRobot` (cached)."""
        from growpath.urdf import load_urdf

        return load_urdf(self.file, tip=self.tip, base=self.base, package_dirs=self.package_dirs,
                         max_vertices=self.max_vertices, locked_joints=dict(self.locked_joints))

    def to_dict(self) -> dict[str, Any]:
        """The ``[robot]`` table of the file format (resolved absolute paths, no ``urdf_package``)."""
        return {key: value for key, value in (
            ("urdf", self.file), ("package_dirs", list(self.package_dirs)),
            ("base", self.base), ("tip", self.tip),
            ("max_vertices", self.max_vertices), ("srdf", self.srdf),
            ("locked_joints", dict(self.locked_joints) or None)) if value is not None}


def read_robot(fields: FieldReader, value: Any):
    """``[robot]``: (name, dof, joint bounds or None, UrdfSource or None, UrdfRobot or None);
    a built-in robot has no UrdfSource nor UrdfRobot."""
    if not isinstance(value, Mapping):
        raise fields.fail("robot", "must be a table", value)
    if "builtin" in value and "urdf" in value:
        raise fields.fail("robot", "needs exactly one of the keys 'builtin' and 'urdf'", sorted(value))
    if "urdf" in value or "urdf_package" in value and "builtin" not in value:
        return _urdf_robot(fields, value)
    if "builtin" not in value:
        raise fields.fail("robot.builtin", "required key 'builtin' is missing in [robot] (or give 'urdf' "
                          "and 'tip' for a URDF robot)", None)
    t = fields.table(value, "robot", BUILTIN_ROBOT_KEYS, ("builtin",))
    name = t["builtin"]
    known = ", ".join(repr(k) for k in BUILTIN_ROBOT_DOF)
    if not isinstance(name, str):
        raise fields.fail("robot.builtin", f"must be the name of a built-in robot ({known})", name)
    if name not in BUILTIN_ROBOT_DOF:
        raise fields.fail("robot.builtin", f"unknown built-in robot (known: {known})", name)
    return name, BUILTIN_ROBOT_DOF[name], BUILTIN_ROBOT_JOINT_LIMITS.get(name), None, None


def _urdf_robot(fields: FieldReader, value: Mapping):
    t = fields.table(value, "robot", URDF_ROBOT_KEYS, ("urdf", "tip"))
    here = os.path.dirname(os.path.abspath(fields.file)) if os.path.exists(fields.file) else os.getcwd()
    relative = fields.string(t["urdf"], "robot.urdf")
    root, dirs = here, []
    if "urdf_package" in t:
        package = fields.string(t["urdf_package"], "robot.urdf_package")
        from growpath.urdf import package_data_dir

        try:
            root = package_data_dir(package)
        except ValueError as exc:
            raise fields.fail("robot.urdf_package", str(exc), package) from None
        dirs = [root]
    file = os.path.normpath(os.path.join(root, relative))
    if "package_dirs" in t:
        items = fields.array(t["package_dirs"], "robot.package_dirs", "a list of folder paths")
        dirs = [os.path.normpath(os.path.join(here, fields.string(d, f"robot.package_dirs[{i}]")))
                for i, d in enumerate(items)]
    tip = fields.string(t["tip"], "robot.tip")
    base = fields.string(t["base"], "robot.base") if "base" in t else None
    max_vertices = fields.integer(t.get("max_vertices", DEFAULT_MAX_VERTICES), "robot.max_vertices", 8,
                                  "vertex budget of each collision polytope")
    srdf = None
    if "srdf" in t:
        srdf = os.path.normpath(os.path.join(root, fields.string(t["srdf"], "robot.srdf")))
        from growpath.urdf import UrdfError as _SrdfError, read_srdf_disabled

        try:
            read_srdf_disabled(srdf)
        except _SrdfError as exc:
            raise fields.fail("robot.srdf", str(exc), t["srdf"]) from None
    locked = _locked_joints(fields, t.get("locked_joints", {}))
    source = UrdfSource(file, tuple(dirs), base, tip, max_vertices, srdf, tuple(sorted(locked.items())))
    try:
        from growpath.urdf import UrdfError
    except ImportError as exc:  # pragma: no cover - optional dependencies missing
        raise fields.fail("robot.urdf", f"URDF robots need the optional packages yourdfpy, trimesh, lxml "
                          f"and scipy (pip install 'growpath[urdf]'): {exc}", relative) from None
    from growpath.urdf import LockedJointError

    try:
        arm = source.load()
    except LockedJointError as exc:
        raise fields.fail(f"robot.locked_joints.{exc.joint}", str(exc), locked.get(exc.joint)) from None
    except UrdfError as exc:
        field = "robot.tip" if "tip link" in exc.what else "robot.base" if "base link" in exc.what else "robot.urdf"
        raise fields.fail(field, str(exc), {"robot.tip": tip, "robot.base": base}.get(field, relative)) from None
    except ImportError as exc:  # pragma: no cover - optional dependencies missing
        raise fields.fail("robot.urdf", f"URDF robots need the optional packages yourdfpy, trimesh, lxml "
                          f"and scipy (pip install 'growpath[urdf]'): {exc}", relative) from None
    return arm.name, arm.dof, (arm.lower.tolist(), arm.upper.tolist()), source, arm


def _locked_joints(fields: FieldReader, value: Any) -> dict[str, float]:
    """``locked_joints = { name = value, ... }``: numbers here; names and limits are checked by
    the URDF import (growpath.urdf.LockedJointError)."""
    if not isinstance(value, Mapping):
        raise fields.fail("robot.locked_joints", "must be a table of joint names and values", value)
    return {str(name): fields.number(x, f"robot.locked_joints.{name}") for name, x in value.items()}
