"""The robot examples (issues 5 and 14) solve from the command line: the best path has zero
penetration at the samples, a certified positive continuous clearance and all hard limits met
to 1e-6; the certificate proves the clearance margin less 0.1 mm over [0, T], and Coal's distances on
a 2 kHz resampling agree (issue 13). Each takes about a minute of CPU (marked slow: ``pytest -m
'not slow'`` skips them)."""

import json
import pathlib

import numpy as np
import pytest

from growpath.cli import main
from growpath.results import search_from_dict

from coal_clearance import min_distance

REPO = pathlib.Path(__file__).resolve().parent.parent


@pytest.mark.slow
@pytest.mark.parametrize("example", ["ur5_cell", "panda_table", "moveit_bookshelf", "panda_pose_goal", "park1997_curved"])
def test_example_solves_feasible_and_certified(example, tmp_path, capsys):
    # (the figures are tests/test_figures.py's and tests/test_outputs.py's: none drawn here)
    assert main(["solve", str(REPO / "examples" / f"{example}.toml"), "--out", str(tmp_path), "--figures", "none"]) == 0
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
    margin = data["problem"]["constraints"]["clearance"]
    assert best["certificate"]["min_clearance"] >= margin - 1e-4, best["certificate"]
    search = search_from_dict(data)
    distance, t, pair = min_distance(search.problem, search.paths[data["best"]], rate=2000.0)
    print(f"{example}: Coal minimum {1e3 * distance:.3f} mm at t = {t} ({pair}), margin {1e3 * margin:.1f} mm")
    assert distance >= margin - 1e-4, (distance, t, pair)
