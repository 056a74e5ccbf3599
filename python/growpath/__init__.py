"""growpath: the optimal geometric path of a robot arm amid obstacles, with the arm's dynamics
in the cost (J. Park, "Global Search for Optimal Geometric Path amid Obstacles Considering
Manipulator Dynamics", KSPE, c. 1997).

    import growpath
    problem = growpath.load_problem("examples/park1997.toml")   # or growpath.paper_example()
    result = growpath.global_search(problem)                     # every seed-point combination
    print(result.best.label, result.best.J_d)                    # the global optimum among them
    path = growpath.solve_seed(problem, (0, 0), method="paper")  # one combination, paper's optimiser
"""

from growpath._version import __version__  # noqa: F401  (the package version, growpath.__version__)
from growpath import _core  # noqa: E402
from growpath.planner import BfgsRun, InadmissibleProblem, PathResult, SearchResult, Trajectory, automatic_search, build_planner, check_problem, global_search, solve_seed  # noqa: E402
from growpath.problem import Problem, ProblemError, load_problem, paper_example, problem_from_dict  # noqa: E402
from growpath.results import load_results, write_results  # noqa: E402

__all__ = [
    "BfgsRun", "InadmissibleProblem", "PathResult", "Problem", "ProblemError", "SearchResult", "Trajectory",
    "automatic_search", "build_planner", "check_problem", "global_search", "load_problem", "load_results", "paper_example",
    "problem_from_dict", "solve_seed", "write_results", "_core",
]
