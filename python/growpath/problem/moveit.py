"""MoveIt planning scenes: ``moveit_msgs/PlanningScene`` YAML (as MotionBenchMaker writes it) to
obstacle tables, and obstacles back to such a YAML.

    [scene]
    moveit = "cell.scene.yaml"      # relative to the problem file, inside its folder
    # base_frame = "world"          # optional: another frame_id that names the robot's base frame
    # mesh_threshold = 0.05         # optional: CoACD's concavity threshold for the scene's meshes

What is read (moveit_msgs/CollisionObject, shape_msgs/SolidPrimitive and shape_msgs/Mesh):
``world.collision_objects``, each with ``header.frame_id``, ``id``, an optional object ``pose``
(the frame the shapes' poses are relative to, default the identity), ``primitives`` with
``primitive_poses`` and ``meshes`` with ``mesh_poses`` (one pose per shape). A pose is
``position`` and ``orientation`` (a quaternion x, y, z, w), each a list (MotionBenchMaker's
form, ``[x, y, z]`` and ``[x, y, z, w]``) or a mapping (``{x: .., y: .., z: ..}``, the ROS
message's form). A primitive's ``type`` is its name (``box``, ``sphere``, ``cylinder``,
``cone``) or the message constant (1 to 4), its ``dimensions`` as SolidPrimitive defines them:
box [x, y, z] edge lengths; sphere [radius]; cylinder [height, radius] along the shape's z
axis; cone [height, radius], base at z = -height/2 and tip at +height/2. A mesh is
``vertices`` (points) and ``triangles`` (``vertex_indices`` or three indices each).

What they become, in the base frame of the robot: a box a ``box``, a sphere a ``sphere``, a
cylinder a ``cylinder`` (exact); a cone its circumscribing pyramid over a regular
:data:`CONE_SIDES`-gon (a polytope containing the cone; it sticks out by at most
``radius (1/cos(pi/n) - 1)``, 0.5 % of the radius, recorded as its approximation); a mesh as a
``mesh`` obstacle (its hull if convex, else CoACD pieces: see growpath.problem.mesh). The
obstacles are named by the object's id; an object with several shapes (or a mesh of several
pieces) gives ``id``, ``id/1``, ``id/2``, ... in the order primitives then meshes.

The frame_id must be the robot's base link, a link fixed to it (its pose applies), the URDF's
root link (when fixed joints join it to the base), the parent frame of the SRDF's fixed virtual
joint (MoveIt's ``world``: the SRDF gives a virtual joint no transform, so its child link, the
root, sits at that frame's origin; with no virtual joint in the SRDF the root link is the
scene's frame as it is), empty (the base frame), ``base_frame``, or for a built-in robot (which
has no URDF links) ``world``, its base frame (what ``growpath export --scene`` writes for one).
Any other frame is refused naming it and the frames accepted. The scene's non-convex meshes are
split by CoACD with ``mesh_threshold`` (default 0.05, in (0, 1]; see growpath.problem.mesh). Planes, octomaps and operations other than
ADD are refused: every refusal is one line naming the scene file and the field.

``robot_state.attached_collision_objects`` become objects the robot carries
(``[[robot.attached]]``, growpath.problem.attached): each one's ``link_name`` holds it, its
object's shapes are in that link's frame (``header.frame_id`` the link or empty), its
``touch_links`` as given; its mass comes from the problem file, ``[scene] attached_mass = { id =
kg }``, since MoveIt's message has none (the centre of mass and inertia from the shapes).

``scene_yaml`` writes obstacles the other way: obstacles ``X``, ``X/1``, ... in a row become one
collision object ``X`` when reading it back gives the same names (else each is an object of its
own, named by its full name); boxes, spheres and cylinders as primitives, polytopes as meshes of
their convex hulls, a capsule as a cylinder and two spheres (their exact union, which reads back
as three obstacles ``X``, ``X/1``, ``X/2``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

__all__ = ["SceneError", "CONE_SIDES", "VirtualJoint", "read_scene", "read_srdf_virtual_joints", "scene_frames",
           "scene_obstacles", "scene_tables", "scene_yaml"]

#: Sides of the regular polygon whose pyramid circumscribes a cone.
CONE_SIDES = 32
_TYPES = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone"}
_DIMENSIONS = {"box": 3, "sphere": 1, "cylinder": 2, "cone": 2}


class SceneError(ValueError):
    """A scene that cannot be used: ``"{file}: {field}: {what}"``, one line; ``value`` is the
    offending value where there is one (a frame_id), else None."""

    def __init__(self, file: str, field: str, what: str, value=None):
        self.file, self.field, self.what = str(file), field, " ".join(str(what).split())
        self.value = value
        super().__init__(f"{self.file}: {self.field}: {self.what}")


def read_scene(path: str):
    """The parsed YAML document of a scene file (SceneError if unreadable)."""
    try:
        import yaml
    except ImportError:
        raise SceneError(path, "<file>", "reading planning scenes needs PyYAML (pip install pyyaml, or "
                         "pip install 'growpath[scene]')") from None
    try:
        with open(path, "rb") as fh:
            text = fh.read().decode("utf-8")
    except FileNotFoundError:
        raise SceneError(path, "<file>", "scene file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(path, "<file>", f"cannot read the scene file: {exc}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise SceneError(path, "<file>", f"invalid YAML: {exc}") from None


class _Reader:
    def __init__(self, file: str, frames: dict, mesh_folder: str, mesh_threshold: float):
        self.file, self.frames, self.mesh_folder, self.mesh_threshold = file, frames, mesh_folder, mesh_threshold

    def fail(self, field, what, value=None):
        return SceneError(self.file, field, what, value)

    def mapping(self, value, field):
        if not isinstance(value, dict):
            raise self.fail(field, f"must be a mapping (got {value!r:.60})")
        return value

    def sequence(self, value, field):
        if not isinstance(value, list):
            raise self.fail(field, f"must be a list (got {value!r:.60})")
        return value

    def numbers(self, value, field, n=None, keys=None):
        if isinstance(value, dict) and keys is not None:
            missing = [k for k in keys if k not in value]
            if missing:
                raise self.fail(field, f"needs the keys {', '.join(keys)} (missing {', '.join(missing)})")
            value = [value[k] for k in keys]
        items = self.sequence(value, field)
        if n is not None and len(items) != n:
            raise self.fail(field, f"must have {n} numbers, not {len(items)}")
        out = []
        for i, x in enumerate(items):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(float(x)):
                raise self.fail(f"{field}[{i}]", f"must be a finite number (got {x!r})")
            out.append(float(x))
        return np.array(out)

    def pose(self, value, field):
        from growpath.problem.mesh import MeshError, quaternion_matrix

        t = self.mapping(value, field)
        unknown = set(t) - {"position", "orientation"}
        if unknown:
            raise self.fail(field, f"unknown keys {sorted(unknown)} (a pose has position and orientation)")
        pose = np.eye(4)
        if "position" in t:
            pose[:3, 3] = self.numbers(t["position"], f"{field}.position", 3, ("x", "y", "z"))
        if "orientation" in t:
            x, y, z, w = self.numbers(t["orientation"], f"{field}.orientation", 4, ("x", "y", "z", "w"))
            try:
                pose[:3, :3] = quaternion_matrix(w, x, y, z)
            except MeshError as exc:
                raise self.fail(f"{field}.orientation", str(exc)) from None
        return pose

    def objects(self, document):
        doc = self.mapping(document if document is not None else {}, "<document>")
        world = self.mapping(doc.get("world", {}) or {}, "world")
        octomap = world.get("octomap") or {}
        if isinstance(octomap, dict) and (octomap.get("octomap") or {}).get("data"):
            raise self.fail("world.octomap", "octomaps are not supported (collision objects only)")
        items = self.sequence(world.get("collision_objects", []) or [], "world.collision_objects")
        out, names = [], {}
        for i, item in enumerate(items):
            for entry in self.collision_object(item, f"world.collision_objects[{i}]"):
                if entry["name"] in names:
                    raise self.fail(f"world.collision_objects[{i}].id", f"duplicate object name {entry['name']!r} "
                                    f"(also from world.collision_objects[{names[entry['name']]}])")
                names[entry["name"]] = i
                out.append(entry)
        return out

    def attached(self, document, links) -> list[dict]:
        """``robot_state.attached_collision_objects`` as ``[[robot.attached]]`` tables without
        their mass: each object's shapes in the frame of its ``link_name`` (a link of the robot;
        the object's ``header.frame_id`` that link or empty), its ``touch_links``."""
        doc = self.mapping(document if document is not None else {}, "<document>")
        state = self.mapping(doc.get("robot_state") or {}, "robot_state")
        items = self.sequence(state.get("attached_collision_objects", []) or [], "robot_state.attached_collision_objects")
        out = []
        for i, item in enumerate(items):
            field = f"robot_state.attached_collision_objects[{i}]"
            t = self.mapping(item, field)
            unknown = set(t) - {"link_name", "object", "touch_links", "detach_posture", "weight"}
            if unknown:
                raise self.fail(field, f"unknown keys {sorted(unknown)} in an attached collision object")
            link = t.get("link_name")
            if not isinstance(link, str) or link not in links:
                raise self.fail(f"{field}.link_name", f"names no link of the robot (got {link!r})", link)
            touch = [str(x) for x in self.sequence(t.get("touch_links", []) or [], f"{field}.touch_links")]
            holder = _Reader(self.file, {"": np.eye(4), link: np.eye(4)}, self.mesh_folder, self.mesh_threshold)
            entries = holder.collision_object(t.get("object"), f"{field}.object")
            table: dict = {"name": entries[0]["name"], "frame": link}
            for entry in entries:
                kind = next(k for k in ("box", "sphere", "cylinder", "polytope") if k in entry)
                table.setdefault(kind, []).append(entry[kind])
            if touch:
                table["touch_links"] = touch
            out.append(table)
        return out

    def collision_object(self, value, field):
        t = self.mapping(value, field)
        known = {"header", "id", "pose", "type", "primitives", "primitive_poses", "meshes", "mesh_poses", "planes",
                 "plane_poses", "subframe_names", "subframe_poses", "operation"}
        unknown = set(t) - known
        if unknown:
            raise self.fail(field, f"unknown keys {sorted(unknown)} in a collision object")
        name = t.get("id")
        if not isinstance(name, str) or not name.strip():
            raise self.fail(f"{field}.id", f"must be a non-empty string (got {name!r})")
        operation = t.get("operation", 0)
        if operation not in (0, "add", "ADD"):
            raise self.fail(f"{field}.operation", f"only ADD (0) is supported (got {operation!r})")
        if t.get("planes"):
            raise self.fail(f"{field}.planes", "planes (infinite half-spaces) are not supported")
        header = self.mapping(t.get("header", {}) or {}, f"{field}.header")
        frame = header.get("frame_id", "")
        if not isinstance(frame, str) or frame.lstrip("/") not in self.frames:
            accepted = ", ".join(repr(f) for f in sorted(self.frames) if f)
            raise self.fail(f"{field}.header.frame_id", f"unknown frame {frame!r} (frames accepted: {accepted}, or "
                            f"empty for the base frame; another one can be named by [scene] base_frame)", frame)
        placed = self.frames[frame.lstrip("/")] @ (self.pose(t["pose"], f"{field}.pose") if "pose" in t else np.eye(4))
        shapes = []
        for key, poses_key, build in (("primitives", "primitive_poses", self.primitive), ("meshes", "mesh_poses", self.mesh)):
            items = self.sequence(t.get(key, []) or [], f"{field}.{key}")
            poses = self.sequence(t.get(poses_key, []) or [], f"{field}.{poses_key}")
            if len(poses) != len(items):
                raise self.fail(f"{field}.{poses_key}", f"must have one pose per entry of {key} ({len(items)}), not {len(poses)}")
            for j, (item, pose) in enumerate(zip(items, poses)):
                shapes.append((build, item, placed @ self.pose(pose, f"{field}.{poses_key}[{j}]"), f"{field}.{key}[{j}]"))
        if not shapes:
            raise self.fail(field, f"object {name!r} has no primitives and no meshes")
        out = []
        for build, item, pose, where in shapes:
            out += build(item, pose, name, where)
        for k, entry in enumerate(out):  # a mesh may give several pieces: number them all in order
            entry["name"] = name if k == 0 else f"{name}/{k}"
        return out

    def primitive(self, value, pose, name, field):
        t = self.mapping(value, field)
        kind = t.get("type")
        kind = _TYPES.get(kind, kind) if not isinstance(kind, bool) else kind
        if isinstance(kind, str):
            kind = kind.lower()
        if kind not in _DIMENSIONS:
            raise self.fail(f"{field}.type", f"must be box, sphere, cylinder or cone (or 1 to 4) (got {t.get('type')!r})")
        d = self.numbers(t.get("dimensions"), f"{field}.dimensions", _DIMENSIONS[kind])
        if np.any(d <= 0):
            raise self.fail(f"{field}.dimensions", f"must be positive (got {d.tolist()})")
        r, centre = pose[:3, :3], pose[:3, 3]
        if kind == "box":
            rpy = _matrix_rpy(r)
            return [{"name": name, "box": {"centre": centre.tolist(), "size": d.tolist(), "rpy": rpy}}]
        if kind == "sphere":
            return [{"name": name, "sphere": {"centre": centre.tolist(), "radius": float(d[0])}}]
        height, radius = d
        if kind == "cylinder":
            return [{"name": name, "cylinder": {"centre": centre.tolist(), "axis": r[:, 2].tolist(),
                                                "half_length": height / 2.0, "radius": radius}}]
        n = CONE_SIDES
        outer = radius / math.cos(math.pi / n)
        angles = 2.0 * math.pi * np.arange(n) / n
        local = np.vstack([np.column_stack([outer * np.cos(angles), outer * np.sin(angles), np.full(n, -height / 2.0)]),
                           [[0.0, 0.0, height / 2.0]]])
        return [{"name": name, "polytope": {"vertices": (local @ r.T + centre).tolist()},
                 "approximation": {"source": f"cone h={height:g} r={radius:g}", "method": f"circumscribed {n}-gon pyramid",
                                   "piece": 0, "pieces": 1, "deviation": 0.0, "outside": outer - radius}}]

    def mesh(self, value, pose, name, field):
        import trimesh

        from growpath.problem.mesh import MeshError, checked, decompose, pieces_obstacles

        t = self.mapping(value, field)
        vertices = [self.numbers(v, f"{field}.vertices[{i}]", 3, ("x", "y", "z"))
                    for i, v in enumerate(self.sequence(t.get("vertices"), f"{field}.vertices"))]
        triangles = []
        for i, tri in enumerate(self.sequence(t.get("triangles"), f"{field}.triangles")):
            if isinstance(tri, dict):
                tri = tri.get("vertex_indices")
            tri = self.sequence(tri, f"{field}.triangles[{i}]")
            if len(tri) != 3 or not all(isinstance(k, int) and not isinstance(k, bool) and 0 <= k < len(vertices) for k in tri):
                raise self.fail(f"{field}.triangles[{i}]", f"must be 3 vertex indices in 0..{len(vertices) - 1} (got {tri!r})")
            triangles.append(tri)
        v = np.array(vertices).reshape(-1, 3)
        f = np.array(triangles, dtype=np.int64).reshape(-1, 3)
        try:
            mesh = checked(trimesh.Trimesh(v, f, process=True), name)
            content = b"shape_msgs/Mesh\0" + v.astype("<f8").tobytes() + f.astype("<i8").tobytes()
            result = decompose(mesh, content, np.ones(3), self.mesh_threshold, name)
        except MeshError as exc:
            raise self.fail(field, str(exc)) from None
        method = "convex hull" if result.convex else f"CoACD threshold {self.mesh_threshold:g}"
        pieces = pieces_obstacles(result, pose, name, f"scene mesh {name!r}", method)
        return pieces


def _matrix_rpy(r: np.ndarray) -> list[float]:
    """Roll, pitch, yaw of a rotation, R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if math.hypot(r[0, 0], r[1, 0]) < 1e-12:  # gimbal lock: yaw 0
        return [math.atan2(-r[1, 2], r[1, 1]), pitch, 0.0]
    return [math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])]


def scene_obstacles(path: str, frames: dict, mesh_threshold: float | None = None) -> list[dict]:
    """The obstacle tables of the scene file at ``path``; ``frames`` maps each accepted frame_id
    to its 4x4 pose in the base frame; ``mesh_threshold``: CoACD's (default the mesh default)."""
    from growpath.problem.mesh import DEFAULT_THRESHOLD

    threshold = DEFAULT_THRESHOLD if mesh_threshold is None else mesh_threshold
    return _Reader(path, frames, os.path.dirname(path), threshold).objects(read_scene(path))


@dataclass(frozen=True)
class VirtualJoint:
    """An SRDF ``<virtual_joint name= type= parent_frame= child_link=>``: how the robot's root
    link is attached to a frame outside the robot (MoveIt's ``world``). The SRDF gives no
    transform: a fixed virtual joint places the child link at the parent frame's origin."""

    name: str
    type: str
    parent_frame: str
    child_link: str


def read_srdf_virtual_joints(file) -> list[VirtualJoint]:
    """The virtual joints of an SRDF file, in file order (errors are :class:`UrdfError`)."""
    from growpath.robot_files import UrdfError, parse_xml

    path = os.path.abspath(os.fspath(file))
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise UrdfError(path, "<file>", f"cannot read SRDF file: {exc.strerror or exc}") from None
    joints = []
    for i, element in enumerate(parse_xml(raw, path).iter("virtual_joint")):
        values = [element.get(key) for key in ("name", "type", "parent_frame", "child_link")]
        if not all(values):
            raise UrdfError(path, f"virtual_joint[{i}]", "needs the attributes name, type, parent_frame and child_link")
        joints.append(VirtualJoint(*values))
    return joints


def scene_frames(arm, srdf: str | None = None) -> dict[str, np.ndarray]:
    """Every frame_id a scene may use, mapped to its 4x4 pose in the robot's base frame: empty
    (the base frame); for a built-in robot ``world``; for a URDF robot the links fixed to its
    base, the URDF's root link (when fixed joints join it to the base), and the parent frame of
    each fixed virtual joint of the ``srdf`` whose child link is one of those: the SRDF gives no
    transform, so the child link sits at that frame's origin. (A floating or planar virtual
    joint's placement is the robot's state, not in the SRDF: its parent frame is not accepted.)"""
    frames = {"": np.eye(4)}
    if arm is None:
        frames[BUILTIN_BASE_FRAME] = np.eye(4)
        return frames
    frames.update({link: np.asarray(pose) for link, group, pose in arm.link_frames if group == -1})
    if arm.root_pose is not None:
        frames[arm.root_link] = np.asarray(arm.root_pose)
    for joint in read_srdf_virtual_joints(srdf) if srdf else ():
        if joint.type == "fixed" and joint.child_link in frames:
            frames.setdefault(joint.parent_frame, frames[joint.child_link])
    return frames


#: The keys ``[scene]`` accepts.
SCENE_KEYS = ("moveit", "base_frame", "mesh_threshold", "attached_mass")


def scene_attached_tables(fields, value, arm) -> list[tuple[str, dict]]:
    """The ``[[robot.attached]]`` tables of a ``[scene]``'s ``robot_state.attached_collision_objects``
    (``(field, table)``), each with its mass from ``[scene] attached_mass = { id = kg }`` (MoveIt's
    messages carry none); every object needs one, every name must be an attached object's."""
    from growpath.problem.mesh import DEFAULT_THRESHOLD, MeshError, resolve_inside
    from growpath.problem.obstacles import problem_folder

    relative = fields.string(value["moveit"], "scene.moveit")
    masses = value.get("attached_mass", {})
    if not isinstance(masses, dict):
        raise fields.fail("scene.attached_mass", "must be a table { object id = mass in kg }", masses)
    threshold = float(value.get("mesh_threshold", DEFAULT_THRESHOLD))
    links = {link for link, _, _ in arm.link_frames} if arm is not None else set()
    try:
        path = resolve_inside(relative, problem_folder(fields))
        tables = _Reader(path, {}, os.path.dirname(path), threshold).attached(read_scene(path), links)
    except MeshError as exc:
        raise fields.fail("scene.moveit", str(exc).replace("mesh file", "scene file"), relative) from None
    except SceneError as exc:
        raise fields.fail("scene.moveit", str(exc), relative if exc.value is None else exc.value) from None
    names = [t["name"] for t in tables]
    for name in masses:
        if name not in names:
            raise fields.fail(f"scene.attached_mass.{name}", f"names no attached object of the scene (objects: "
                              f"{', '.join(names) or 'none'})", masses[name])
    out = []
    for table in tables:
        if table["name"] not in masses:
            raise fields.fail("scene.attached_mass", f"no mass for the scene's attached object {table['name']!r} "
                              f"(MoveIt gives none): add {table['name']} = <kg>", masses)
        out.append((f"scene.moveit attached object {table['name']!r}", dict(table, mass=masses[table["name"]])))
    return out


def scene_tables(fields, value, arm, srdf: str | None = None) -> list[tuple[str, dict]]:
    """``[scene]`` of a problem file: ``(field, obstacle table)`` of each object of its scene file
    (``fields`` is the problem's FieldReader, ``arm`` the UrdfRobot or None, ``srdf`` its SRDF's
    path or None: see :func:`scene_frames`)."""
    from growpath.problem.mesh import DEFAULT_THRESHOLD, MeshError, resolve_inside
    from growpath.problem.obstacles import problem_folder

    t = fields.table(value, "scene", SCENE_KEYS, ("moveit",))
    relative = fields.string(t["moveit"], "scene.moveit")
    threshold = fields.positive(t.get("mesh_threshold", DEFAULT_THRESHOLD), "scene.mesh_threshold")
    if not threshold <= 1.0:
        raise fields.fail("scene.mesh_threshold", "must be in (0, 1] (CoACD's concavity threshold)", threshold)
    from growpath.urdf import UrdfError

    try:
        frames = scene_frames(arm, srdf)
    except UrdfError as exc:
        raise fields.fail("robot.srdf", str(exc), srdf) from None
    if "base_frame" in t:
        frames[fields.string(t["base_frame"], "scene.base_frame")] = np.eye(4)
    try:
        path = resolve_inside(relative, problem_folder(fields))
        tables = scene_obstacles(path, frames, threshold)
    except MeshError as exc:
        raise fields.fail("scene.moveit", str(exc).replace("mesh file", "scene file"), relative) from None
    except SceneError as exc:
        raise fields.fail("scene.moveit", str(exc), relative if exc.value is None else exc.value) from None
    return [(f"scene.moveit object {entry['name']!r}", entry) for entry in tables]


def allowed_collision_matrix(document, file: str) -> tuple[tuple[str, str], ...]:
    """The pairs a scene's ``allowed_collision_matrix`` allows to touch (``entry_names`` and, per
    entry, ``entry_values[i].enabled``: a pair is allowed when either of its two cells is true),
    as (name, name) pairs: link names or object ids. Default entries (a name allowed against
    everything) are refused: name the pairs."""
    doc = document if isinstance(document, dict) else {}
    matrix = doc.get("allowed_collision_matrix") or {}
    field = "allowed_collision_matrix"
    if not isinstance(matrix, dict):
        raise SceneError(file, field, "must be a mapping with entry_names and entry_values")
    if any(bool(v) for v in matrix.get("default_entry_values") or []):
        raise SceneError(file, f"{field}.default_entry_values", "default entries are not supported: "
                         "allow each pair in entry_names / entry_values")
    names = matrix.get("entry_names") or []
    rows = matrix.get("entry_values") or []
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise SceneError(file, f"{field}.entry_names", "must be a list of link names and object ids")
    if not isinstance(rows, list) or len(rows) != len(names):
        raise SceneError(file, f"{field}.entry_values", f"needs one row per entry name ({len(names)})")
    cells = []
    for i, row in enumerate(rows):
        enabled = row.get("enabled") if isinstance(row, dict) else None
        if not isinstance(enabled, list) or len(enabled) != len(names) or not all(isinstance(x, bool) for x in enabled):
            raise SceneError(file, f"{field}.entry_values[{i}].enabled", f"must be {len(names)} booleans")
        cells.append(enabled)
    return tuple((names[i], names[j]) for i in range(len(names)) for j in range(i + 1, len(names))
                 if cells[i][j] or cells[j][i])


def scene_allowed_collisions(fields, value) -> tuple[tuple[str, str], ...]:
    """The allowed pairs of a ``[scene]``'s MoveIt file (:func:`allowed_collision_matrix`), as
    ``[allowed_collisions]`` takes them."""
    from growpath.problem.mesh import resolve_inside
    from growpath.problem.obstacles import problem_folder

    path = resolve_inside(fields.string(value["moveit"], "scene.moveit"), problem_folder(fields))
    try:
        return allowed_collision_matrix(read_scene(path), path)
    except SceneError as exc:
        raise fields.fail("scene.moveit", str(exc), value["moveit"]) from None


# --------------------------------------------------------------------------------------------
# Writing


def _quaternion_xyzw(r: np.ndarray) -> list[float]:
    """A unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method)."""
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    if trace > 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        w, x, y, z = 0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        w, x, y, z = (r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        w, x, y, z = (r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        w, x, y, z = (r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s
    return [x, y, z, w]


def _axis_rotation(axis) -> np.ndarray:
    """A rotation whose z column is the unit vector along ``axis``."""
    z = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _shapes(entry: dict) -> list[tuple[str, dict, np.ndarray]]:
    """(kind, shape message, 4x4 pose) of one obstacle table of a problem's to_dict()."""
    from growpath.urdf import _rpy

    def pose(r, t):
        p = np.eye(4)
        p[:3, :3], p[:3, 3] = r, t
        return p

    if "box" in entry:
        b = entry["box"]
        return [("primitive", {"type": "box", "dimensions": list(b["size"])}, pose(_rpy(*b.get("rpy", [0, 0, 0])), b["centre"]))]
    if "sphere" in entry:
        s = entry["sphere"]
        return [("primitive", {"type": "sphere", "dimensions": [s["radius"]]}, pose(np.eye(3), s["centre"]))]
    if "cylinder" in entry:
        c = entry["cylinder"]
        return [("primitive", {"type": "cylinder", "dimensions": [2.0 * c["half_length"], c["radius"]]},
                 pose(_axis_rotation(c["axis"]), c["centre"]))]
    if "capsule" in entry:
        c = entry["capsule"]
        a, b = np.asarray(c["a"], dtype=float), np.asarray(c["b"], dtype=float)
        return [("primitive", {"type": "cylinder", "dimensions": [float(np.linalg.norm(b - a)), c["radius"]]},
                 pose(_axis_rotation(b - a), (a + b) / 2.0)),
                ("primitive", {"type": "sphere", "dimensions": [c["radius"]]}, pose(np.eye(3), a)),
                ("primitive", {"type": "sphere", "dimensions": [c["radius"]]}, pose(np.eye(3), b))]
    if "polytope" in entry:
        import trimesh

        hull = trimesh.convex.convex_hull(np.asarray(entry["polytope"]["vertices"], dtype=float))
        return [("mesh", {"vertices": np.asarray(hull.vertices).tolist(), "triangles": np.asarray(hull.faces).tolist()}, np.eye(4))]
    raise ValueError(f"obstacle {entry.get('name')!r} has no shape that a planning scene can hold")


def _groups(obstacles: list[dict]) -> list[tuple[str, list[dict]]]:
    """Obstacles ``X``, ``X/1``, ``X/2``, ... in a row as one object ``X``, as long as reading it
    back names them the same (primitives before meshes, no capsule in a group); any other
    obstacle is an object of its own, named by its full name."""
    groups: list[tuple[str, list[dict]]] = []
    for entry in obstacles:
        is_mesh, is_capsule = "polytope" in entry, "capsule" in entry
        if groups:
            group, entries = groups[-1]
            follows = entry["name"] == f"{group}/{len(entries)}"
            in_order = is_mesh or not any("polytope" in e for e in entries)
            if follows and in_order and not is_capsule and not any("capsule" in e for e in entries):
                entries.append(entry)
                continue
        groups.append((entry["name"], [entry]))
    return groups


#: The frame_id of a built-in robot's base frame in a scene (it has no URDF links to name it).
BUILTIN_BASE_FRAME = "world"


def _attached_message(table: dict) -> dict:
    """A moveit_msgs/AttachedCollisionObject of a ``[[robot.attached]]`` table (its shapes in the
    frame of its link; its mass stays in the problem file: MoveIt's message has none)."""
    entries = [{kind: shape} for kind in ("box", "cylinder", "sphere", "capsule", "polytope")
               for shape in ([table[kind]] if isinstance(table.get(kind), dict) else table.get(kind, []))]
    obj = _collision_object(table["name"], table["frame"], [shape for entry in entries for shape in _shapes(entry)])
    return {"link_name": table["frame"], "object": obj, "touch_links": list(table.get("touch_links", []))}


def _collision_object(name: str, frame_id: str, shapes) -> dict:
    primitives, primitive_poses, meshes, mesh_poses = [], [], [], []
    for kind, message, pose in shapes:
        flat = {"position": [float(x) for x in pose[:3, 3]], "orientation": _quaternion_xyzw(pose[:3, :3])}
        (primitives if kind == "primitive" else meshes).append(message)
        (primitive_poses if kind == "primitive" else mesh_poses).append(flat)
    obj = {"header": {"frame_id": frame_id}, "id": name}
    if primitives:
        obj.update(primitives=primitives, primitive_poses=primitive_poses)
    if meshes:
        obj.update(meshes=meshes, mesh_poses=mesh_poses)
    return obj


def scene_yaml(obstacles: list[dict], frame_id: str, robot: str = "", attached: list[dict] = ()) -> str:
    """A moveit_msgs/PlanningScene YAML (MotionBenchMaker's list form) of obstacle tables
    (``Problem.to_dict()["obstacles"]``), all in ``frame_id``, for the robot model ``robot``; the
    ``[[robot.attached]]`` tables ``attached`` as ``robot_state.attached_collision_objects``."""
    import yaml

    objects = [_collision_object(group, frame_id, [shape for entry in entries for shape in _shapes(entry)])
               for group, entries in _groups(obstacles)]
    document = {"name": "growpath obstacles", "robot_model_name": robot, "is_diff": False,
                "world": {"collision_objects": objects}}
    if attached:
        document["robot_state"] = {"attached_collision_objects": [_attached_message(t) for t in attached]}
    return yaml.safe_dump(_plain(document), sort_keys=False, default_flow_style=None, width=1000)


def _plain(value):
    """Numpy scalars and tuples as Python floats, ints and lists (what YAML can write)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    return value
