"""Problem texts whose search cannot converge, shared by the tests of failed searches: a penalty
loop of one BFGS run from an obstacle weight 1e-9 of J_d's, so the paths run straight through
the obstacles (start and goal stay clear)."""

from __future__ import annotations

import re
from pathlib import Path

import growpath

PAPER = Path(growpath.__file__).parent / "problems" / "park1997.toml"

#: The [optimizer] table that leaves no budget to converge.
NO_BUDGET = "\n[optimizer]\nmax_bfgs_runs = 1\ninitial_penalty_ratio = 1e-9\n"
#: A box the Panda's initial paths (tests/panda_problem.py) sweep through beside its base.
POST = '\n[[obstacles]]\nname = "post"\nbox = { centre = [0.5, 0.0, 0.45], size = [0.3, 0.3, 0.3], rpy = [0.0, 0.0, 0.0] }\n'


def paper_without_budget(automatic: bool) -> str:
    """The paper's example (k = 12, l = 48) that cannot converge: without seeds (the automatic
    search) or with its four seed combinations."""
    text = PAPER.read_text().split("# Table 4")[0].split("[optimizer]")[0]
    text = text.replace("knot_intervals = 20", "knot_intervals = 12").replace("samples = 100", "samples = 48")
    if automatic:
        text = re.sub(r"^seeds = .*\n", "", text, flags=re.M).split("[search]")[0]
    return text + NO_BUDGET
