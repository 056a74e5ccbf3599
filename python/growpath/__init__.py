"""growpath: the optimal geometric path of a robot arm amid obstacles, with the arm's dynamics
in the cost (J. Park, "Global Search for Optimal Geometric Path amid Obstacles Considering
Manipulator Dynamics", KSPE, c. 1997)."""

from growpath import _core

__all__ = ["_core"]
