"""The problem text the Panda tests share: example-robot-data's Panda, link0 to link8, 24-vertex
hulls, between two postures beside its base in 2 s (k = 8, l = 48)."""

START = "[-1.1, 0.3, 0.0, -1.9, 0.0, 2.2, 0.785]"
GOAL = "[1.1, 0.3, 0.0, -1.9, 0.0, 2.2, 0.785]"


def panda_problem(robot_extra: str = "", goal: str = f"position = {GOAL}") -> str:
    """The problem file's text; ``robot_extra`` is added to [robot], ``goal`` is [motion.goal]'s line."""
    extra = f"{robot_extra}\n" if robot_extra else ""
    return f"""\
[robot]
urdf_package = "example-robot-data"
urdf = "robots/panda_description/urdf/panda.urdf"
base = "panda_link0"
tip = "panda_link8"
max_vertices = 24
{extra}[motion]
time = 2.0
[motion.start]
position = {START}
[motion.goal]
{goal}
[path]
knot_intervals = 8
samples = 48
[limits]
jerk = [3000.0, 3000.0, 3000.0, 3000.0, 3000.0, 3000.0, 3000.0]
"""
