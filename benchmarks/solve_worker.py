"""One local solve per problem file, timed: run by ``growpath.bench_base`` under the interpreter of
the tree being measured (this tree, or the reference commit's, by PYTHONPATH), so it uses only
the API both have: ``load_problem``, ``planner.build_planner`` / ``_options``, ``Planner.solve`` and
``Planner.certify``. Prints one JSON object per file: the solve's and the certificate's wall time,
BFGS runs, line searches, cost evaluations, exact pair evaluations (where the tree counts them),
J_d and the checks. ``--solver NAME`` sets ``[optimizer] constrained_solver`` (this tree only: the
reference has no such key); a file the tree cannot read or solve prints ``{"file", "error"}``.

    python benchmarks/solve_worker.py [--solver augmented|sqp] FILE [FILE ...]
    python benchmarks/solve_worker.py --check FILE [FILE ...]

``--check`` only loads each file and prints ``{"file", "error"}`` (``error`` null when this tree
reads it), so that the bench can give a tree the problem in a form it knows.
"""

import json
import sys
import time

import numpy as np

from growpath.planner import _options, build_planner
from growpath.problem import load_problem


def measure(file: str, solver: str | None = None) -> dict:
    problem = load_problem(file)
    planner = build_planner(problem, problem.combinations[0])
    options = _options(problem, None)
    if solver is not None:
        options["constrained_solver"] = solver
    began = time.perf_counter()
    solution = planner.solve(**options)
    solved = time.perf_counter()
    certificate = dict(planner.certify(np.asarray(solution["free"])))
    done = time.perf_counter()
    runs = solution["runs"]
    constraints = solution.get("constraints") or {}
    return {
        "file": file,
        "solve": solved - began,
        "certify": done - solved,
        "bfgs_runs": len(runs),
        "line_searches": sum(len(r["history"]["J"]) for r in runs),
        "evaluations": sum(int(r["evaluations"]) for r in runs),
        "pair_evaluations": constraints.get("pair_evaluations"),
        "J_d": float(solution["cost"]["J_d"]),
        "converged": bool(solution["converged"]),
        "feasible": constraints.get("feasible"),
        "certified": bool(certificate["certified"]),
        "min_clearance": float(certificate["min_clearance"]),
        "sample_min_clearance": float(certificate["sample_min_clearance"]),
    }


def check(file: str) -> dict:
    try:
        load_problem(file)
    except Exception as error:  # the reference tree's ProblemError, whatever its module
        return {"file": file, "error": str(error).splitlines()[0]}
    return {"file": file, "error": None}


if __name__ == "__main__":
    args = sys.argv[1:]
    if args[:1] == ["--check"]:
        for f in args[1:]:
            print(json.dumps(check(f)), flush=True)
        sys.exit(0)
    solver = None
    if args[:1] == ["--solver"]:
        solver, args = args[1], args[2:]
    for f in args:
        try:
            print(json.dumps(measure(f, solver)), flush=True)
        except Exception as error:  # noqa: BLE001 - reported in the bench table
            print(json.dumps({"file": f, "error": f"{type(error).__name__}: {str(error).splitlines()[0][:200]}"}), flush=True)
