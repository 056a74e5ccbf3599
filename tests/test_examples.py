"""The robot examples (issues 5 and 14) solve from the command line: the best path has zero
penetration at the samples, a certified positive continuous clearance and all hard limits met
to 1e-6. Each takes about a minute of CPU (marked slow: ``pytest -m 'not slow'`` skips them)."""

import json
import pathlib

import numpy as np
import pytest

from growpath.cli import main

REPO = pathlib.Path(__file__).resolve().parent.parent


@pytest.mark.slow
@pytest.mark.parametrize("example", ["ur5_cell", "panda_table", "moveit_bookshelf", "panda_pose_goal"])
def test_example_solves_feasible_and_certified(example, tmp_path, capsys):
    assert main(["solve", str(REPO / "examples" / f"{example}.toml"), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "certified clearance over [0, T]" in out
    data = json.loads((tmp_path / "results.json").read_text())
    best = data["paths"][data["best"]]
    assert best["converged"] and best["J_o"] == 0.0
    c = best["constraints"]
    assert c["feasible"] and all(v <= 1e-6 for v in c["max_violation"].values()), c
    assert best["certificate"]["certified"] and best["certificate"]["min_clearance"] > 0.0
    limits = data["problem"]["limits"]
    t = best["trajectory"]
    assert np.max(np.abs(t["qd"]) / np.array(limits["velocity"])) <= 1 + 1e-6
    assert np.max(np.abs(t["tau"]) / np.array(limits["torque"])) <= 1 + 1e-6
