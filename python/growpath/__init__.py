"""growpath: the optimal geometric path of a robot arm amid obstacles, with the arm's dynamics
in the cost (J. Park, "Global Search for Optimal Geometric Path amid Obstacles Considering
Manipulator Dynamics", KSPE, c. 1997).

    import growpath
    problem = growpath.load_problem("examples/park1997.toml")   # or growpath.paper_example()
    result = growpath.global_search(problem)                     # every seed-point combination
    print(result.best.label, result.best.J_d)                    # the global optimum among them
    path = growpath.solve_seed(problem, (0, 0), method="paper")  # one combination, paper's optimiser

The names below are imported on first use (PEP 562), so that ``import growpath`` and the
command's ``--version`` and ``--help`` do not pay for numpy and the native core.
"""

from __future__ import annotations

import importlib

from growpath._version import __version__  # noqa: F401  (the package version, growpath.__version__)

#: Each public name and the module that defines it.
_EXPORTS = {
    **dict.fromkeys(("BfgsRun", "InadmissibleProblem", "PathResult", "SearchResult", "Trajectory", "automatic_search",
                     "build_planner", "check_problem", "global_search", "solve_seed", "PathScore", "score"), "growpath.planner"),
    **dict.fromkeys(("Problem", "ProblemError", "load_problem", "paper_example", "problem_from_dict"), "growpath.problem"),
    **dict.fromkeys(("load_results", "write_results"), "growpath.results"),
}

__all__ = [
    "BfgsRun", "InadmissibleProblem", "PathResult", "PathScore", "Problem", "ProblemError", "SearchResult", "Trajectory",
    "automatic_search", "build_planner", "check_problem", "global_search", "load_problem", "load_results", "paper_example",
    "problem_from_dict", "score", "solve_seed", "write_results", "_core",
]


def __getattr__(name: str):
    if name == "_core":
        value = importlib.import_module("growpath._core")
    elif name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
    else:
        raise AttributeError(f"module 'growpath' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
