"""Problem files: a planning problem as TOML, loaded and validated into frozen dataclasses.

A problem file describes one fixed-time point-to-point motion of a built-in robot amid convex
obstacles, the spline discretisation, the actuator limits that weight the dynamic performance
index J_d, the seed-point candidates of the obstacles and which combinations of them the global
search solves, the optimiser settings, and optionally published numbers to print beside ours.
``examples/park1997.toml`` (the example of section 5 of Park 1997) is a complete instance.

Format
------
Units are SI: metres, radians (metres for prismatic joints), seconds. Per-joint vectors have one
entry per joint of the robot; points have three entries ``[x, y, z]``. Integers are accepted
where a float is expected, booleans never are, and ``nan``/``inf`` are rejected everywhere.
Unknown keys are errors at every level (so a misspelt optional key cannot silently fall back to
its default)::

    [robot]
    builtin = "park3r"                 # a built-in robot (see BUILTIN_ROBOT_DOF), or instead:
    # urdf = "arm/robot.urdf"          # a URDF file, relative to the problem file; with
    # tip = "tool0"                    #   required: the last link of the chain
    # base = "base_link"               #   optional, default the URDF's root link
    # package_dirs = ["arm/share"]     #   optional: folders for package:// paths (relative to the
    #                                  #   problem file); each holds package folders, or is one
    # urdf_package = "example-robot-data"  # optional: the urdf path is inside the data folder
    #                                  #   share/<name> of this installed Python package (which is
    #                                  #   then also the default package dir)
    # max_vertices = 256               #   optional, integer >= 8: vertex budget of each collision
    #                                  #   polytope (see growpath.urdf)
    # srdf = "arm/robot.srdf"          #   optional: an SRDF whose <disable_collisions> pairs are
    #                                  #   not checked for self-collision (relative to the problem
    #                                  #   file, or inside the urdf_package data folder)
    # self_collision = true            # optional boolean: check the robot's own pairs, MoveIt's
    #                                  #   way: every pair of links with collision geometry on
    #                                  #   different rigid parts, the base link included, less the
    #                                  #   SRDF's disabled pairs (without an SRDF, less adjacent
    #                                  #   links too); default true for a URDF robot, false for a
    #                                  #   built-in one (the paper: there every non-adjacent pair)
    # locked_joints = { panda_finger_joint1 = 0.04 }   # optional: joints off the chain held at
    #                                  #   these values (within their limits); the others at 0,
    #                                  #   or at their limit nearest 0; mimic joints follow their
    #                                  #   master and take no value of their own (growpath.urdf)
    # [[robot.attached]]               # optional (URDF robots), any number: an object the robot
    # name = "part"                    #   carries, held by link `frame`; shapes as obstacles'
    # frame = "panda_hand"             #   (box, cylinder, sphere, capsule, polytope, mesh: a table
    # box = { centre = [0, 0, 0.11], size = [0.05, 0.05, 0.08] }   # or an array of tables) in
    # mass = 2.0                       #   that link's frame; mass (kg); optional com and inertia
    # touch_links = ["panda_leftfinger", "panda_rightfinger"]  # (link frame; default the shapes'
    #                                  #   at uniform density); see growpath.problem.attached

    [motion]
    time = 1.0                         # required; T > 0 (s)
    [motion.start]
    position = [-1.3962634015954636, -0.7853981633974483, -0.7853981633974483]  # required (rad, m)
    velocity = [0.0, 0.0, 0.0]         # optional, default zeros (rad/s)
    acceleration = [0.0, 0.0, 0.0]     # optional, default zeros (rad/s^2)
    [motion.goal]
    position = [1.3962634015954636, 0.7853981633974483, 0.7853981633974483]     # same keys
    # or, for a URDF robot, instead of position (start or goal): a frame's pose, solved by IK
    # pose = { frame = "panda_hand", position = [x, y, z], quaternion = [w, x, y, z] }  # or rpy
    #   (growpath.problem.pose_goal; the IK posture is the initial value, the posture is free on
    #   the pose's manifold, chosen by J_d; free = false keeps it; position beside pose gives the
    #   posture, which must meet the pose; without [constraints] the problem is solved constrained)

    [path]
    knot_intervals = 20                # required; k, integer >= 3 (the boundary conditions
                                       # eliminate 3 spline coefficients at each end, so k >= 3)
    samples = 100                      # required; l, integer >= 1 (samples t_m = m T / l, m = 0..l)

    [limits]                           # required; actuator maxima tau^c, omega^c, zeta^c:
    torque = [1000.0, 1000.0, 200.0]   #   one positive value per joint (N m or N)
    velocity = [12.0, 12.0, 12.0]      #   (rad/s or m/s)
    jerk = [1000.0, 1000.0, 1000.0]    #   (rad/s^3 or m/s^3)
                                       # a URDF robot may omit torque (default: the joints'
                                       # effort limits) and velocity (their velocity limits)

    [[obstacles]]                      # optional, any number of convex obstacles
    name = "obstacle 1"                # optional, default "obstacle N" (N = 1, 2, ...); unique
    box = { centre = [0.4722, -0.4308, 0.09835], size = [0.3, 0.3, 0.3], rpy = [0.0, 0.0, 0.0] }
    # or instead of box:  polytope = { vertices = [[x, y, z], ...] }   (>= 4, base-frame coordinates)
    #   sphere = { centre = [x, y, z], radius = r }
    #   capsule = { a = [x, y, z], b = [x, y, z], radius = r }     (points within r of the segment, a != b)
    #   cylinder = { centre = [x, y, z], axis = [x, y, z], half_length = h, radius = r }
    #                                  # (axis any non-zero vector; the solid of length 2 h along it)
    #   mesh = { file = "fixture.stl", scale = 1.0, pose = { position = [x, y, z], rpy = [r, p, y] },
    #            threshold = 0.05 }    # a closed triangle mesh (any format trimesh reads) inside the
    #                                  # problem file's folder: its hull if convex, else its CoACD
    #                                  # pieces name, name/1, ... (growpath.problem.mesh; no seeds)
    seeds = [[-0.1, -0.1, 0.1], [0.1, 0.1, -0.1]]   # optional, default [[0, 0, 0]]

    [scene]                            # optional: more obstacles from a MoveIt planning scene
    moveit = "cell.scene.yaml"         # moveit_msgs/PlanningScene YAML inside the problem file's
                                       # folder; its objects follow the [[obstacles]], named by
                                       # their ids (growpath.problem.moveit)
    # base_frame = "world"             # optional: a frame_id that means the robot's base frame

    [search]                           # optional
    combinations = "all"               # default: every combination of seeds (Cartesian product of
                                       # the obstacles' seed lists, last obstacle varying fastest);
                                       # or an explicit list of index lists, one seed index per
                                       # obstacle: [[0, 0], [1, 1], [0, 1], [1, 0]]
    labels = ["global", "local (1)", "local (2)", "local (3)"]
                                       # optional, one unique label per combination, only with an
                                       # explicit list; default "combination 1", "combination 2", ...

    [optimizer]                        # optional; every key optional, defaults shown
    method = "fast"                    # "fast" (exact gradient, Brent's line search to 1e-3) or
                                       # "paper" (central finite differences, golden section)
    relative_decrease = 1e-12          # > 0, BFGS stop rule (11): (J^{i-1} - J^i)/J^{i-1} <= this
    obstacle_tolerance = 1e-5          # > 0, penalty loop (12): stop when J_o <= this (m^2)
    penalty_factor = 100.0             # > 1, w_o is multiplied by this after each BFGS run
    initial_penalty_ratio = 100.0      # > 0, initial w_o such that w_o J_o = ratio * J_d
                                       # at the initial guess
    max_bfgs_runs = 8                  # integer >= 1
    max_line_searches = 2000           # integer >= 1, per BFGS run
    constrained_solver = "sqp"         # with [constraints]: "sqp" (a short penalty loop, then
                                       # trust-region sequential quadratic programming on the
                                       # constraint Jacobians; exact gradients, `method` applies
                                       # to its penalty loop only; free pose postures fall back
                                       # to "augmented") or "augmented" (penalty loop, then the
                                       # augmented Lagrangian over BFGS)
    threads = 0                        # integer >= 0, 0 = all cores

    [constraints]                      # optional: hard constraints at every sample (the augmented-
                                       # Lagrangian mode; without this section the paper's
                                       # penalty loop runs, unchanged); every key optional
    joint_limits = true                # the robot's joint position limits (URDF / built-in)
    velocity_limits = true             # |qd_i| <= limits.velocity[i]
    torque_limits = true               # |tau_i| <= limits.torque[i]
    clearance = 0.0                    # >= 0 (m): Euclidean distance >= clearance for every
                                       # link body / obstacle pair (the base link's included)
    self_clearance = 0.0               # >= 0 (m): the same for the robot's own pairs (0: apart,
                                       # touching is a collision, as in MoveIt)
    tolerance = 1e-6                   # > 0: feasibility tolerance of the scaled constraints
    refine_samples = 2                 # integer >= 0: re-solves with l doubled (up to this many
                                       # times) when the certificate finds an overlap between samples

    [allowed_collisions]               # optional: pairs that may touch, never checked (MoveIt's
    pairs = [["panda_link0", "table"]] # allowed collision matrix): a URDF link and an obstacle
                                       # (a mesh or scene object: all its pieces), or two links;
                                       # a base closer to an obstacle than the clearance is
                                       # refused unless its pair is allowed here

    [[reference]]                      # optional: published numbers printed beside ours
    combination = [0, 0]               # required; one of the search combinations, at most one
                                       # reference per combination
    label = "global"                   # optional, default the combination's label
    J_d = 0.214                        # optional, >= 0
    J_o = 1.46e-9                      # optional, >= 0 (m^2)
    bfgs_runs = 2                      # optional, integer >= 1
    line_searches = [86, 68]           # optional, integers >= 0, one per BFGS run

URDF robots
-----------
``growpath.urdf`` reads the chain base -> tip (fixed joints folded in, collision elements turned
into conservative convex polytopes; its docstring has the details). The URDF's position limits
are checked against the start and goal positions like those of ``BUILTIN_ROBOT_JOINT_LIMITS``;
continuous joints have none. Errors in the URDF are reported as ``robot.urdf`` errors whose
message names the URDF file and element. ``Problem.to_dict()`` writes the resolved absolute
paths (and no ``urdf_package``). The base link is fixed: an obstacle that overlaps one of its
collision bodies (growth function sigma* < 1) is an ``obstacles[j]`` error naming the link.

Obstacle coordinates
--------------------
Each obstacle has its own frame, the *obstacle frame*, in which its vertices and seed points are
given; ``Obstacle.pose`` is that frame in the base frame (a 4x4 homogeneous transform).

- box: origin at the box centre, axes rotated by ``rpy`` = (roll, pitch, yaw), fixed-axis
  roll-pitch-yaw, ``R = Rz(yaw) Ry(pitch) Rx(roll)``; ``rpy`` is optional (default zeros). The
  box spans ``-size/2 .. size/2`` along each obstacle axis, and a seed point must lie strictly
  inside: ``|seed_i| < size_i / 2``.
- polytope: the convex hull of the given base-frame vertices; obstacle axes parallel to the base
  axes with the origin at the vertices' centroid (their mean). Seeds must lie strictly inside
  the hull; convexity/degeneracy of the vertex set and the seed points are checked by the native
  ``growpath._core.validate_convex_body``.
- mesh: each piece is a polytope (vertices in the base frame, as for ``polytope``) whose
  ``approximation`` records the mesh, the method, the piece count and the *deviation*: the
  largest distance of a mesh surface point from the pieces. Clearance is certified against the
  pieces; the clearance to the mesh is at least the certified clearance minus the deviation.
  ``to_dict()`` writes the pieces as polytopes with their ``approximation``, and a scene's
  objects inline as obstacles (no ``[scene]``), so a results file does not need the mesh or
  scene files.
- sphere, capsule, cylinder: exact curved bodies (the growth distance uses them as they are;
  only drawings tessellate them); obstacle axes parallel to the base axes with the origin at the
  centre (sphere, cylinder) or the midpoint of ``[a, b]`` (capsule); radii and ``half_length``
  positive. Seeds must lie strictly inside (checked by the native ``growpath._core``).

Seed points are what the global search varies: the growth distance grows each body about its
seed point, so the optimum reached depends on them (section 4 of the paper).

Errors
------
Every problem in a file raises :class:`ProblemError`, a ``ValueError`` whose message is one line
``"{file}: {field}: {what is wrong} (got {value!r})"``, for example
``examples/x.toml: motion.time: must be a positive number (got -1.0)``. ``field`` is a dotted path
with indices, e.g. ``obstacles[1].seeds[0]``; it is ``<file>`` for unreadable files and TOML
syntax errors. A missing key shows ``(got None)``.

API
---
:func:`load_problem` reads a file, :func:`problem_from_dict` validates an already parsed table
(``Problem.to_dict()`` round-trips through it, for storing a problem in a result JSON file), and
:func:`paper_example` loads the packaged copy of ``examples/park1997.toml``. All numpy arrays in
the dataclasses are float64 and read-only.
"""

# The package: fields.py (ProblemError, the checks of single fields), robot.py ([robot]: built-in or
# URDF), obstacles.py ([[obstacles]] shapes), format.py (the TOML file, the other sections, Problem).

from growpath.problem.attached import AttachedObject
from growpath.problem.fields import ProblemError
from growpath.problem.format import (
    METHODS,
    BoundaryState,
    AutomaticSearch,
    Constraints,
    Limits,
    OptimizerOptions,
    Problem,
    Reference,
    load_problem,
    paper_example,
    problem_from_dict,
)
from growpath.problem.obstacles import OBSTACLE_KINDS, Obstacle
from growpath.problem.robot import BUILTIN_ROBOT_DOF, BUILTIN_ROBOT_JOINT_LIMITS, UrdfSource

__all__ = [
    "BUILTIN_ROBOT_DOF",
    "BUILTIN_ROBOT_JOINT_LIMITS",
    "METHODS",
    "OBSTACLE_KINDS",
    "ProblemError",
    "BoundaryState",
    "Obstacle",
    "AttachedObject",
    "Limits",
    "OptimizerOptions",
    "AutomaticSearch",
    "Constraints",
    "Reference",
    "Problem",
    "UrdfSource",
    "load_problem",
    "problem_from_dict",
    "paper_example",
]
