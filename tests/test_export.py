"""Export for controllers (growpath.export and `growpath export`): the resampled path equals the
stored trajectory at the sample instants, the files' structure, the YAML JointTrajectory."""

import csv
import io
import json

import numpy as np
import pytest
import yaml

import growpath
from growpath.cli import main
from growpath.export import ExportError, export_files, export_results, resample


@pytest.fixture(scope="module")
def results_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("solved")
    result = growpath.global_search(growpath.paper_example())
    growpath.write_results(result, out)
    return out / "results.json"


@pytest.fixture(scope="module")
def results(results_file):
    return json.loads(results_file.read_text())


def test_resampling_matches_the_stored_samples(results):
    T = results["problem"]["motion"]["time"]
    l = results["problem"]["path"]["samples"]
    for path in results["paths"]:
        stored = path["trajectory"]
        sampled = resample(path["coefficients"], T, l / T)
        assert np.allclose(sampled["t"], stored["t"], rtol=0, atol=1e-15)
        for key in ("q", "qd", "qdd", "jerk"):
            ref = np.asarray(stored[key])
            assert np.max(np.abs(sampled[key] - ref)) <= 1e-9 * max(1.0, np.max(np.abs(ref))), key


def test_rate_grid_ends_at_T(results):
    T = results["problem"]["motion"]["time"]
    c = results["paths"][0]["coefficients"]
    s = resample(c, T, 1000)
    assert len(s["t"]) == 1001 and s["t"][-1] == T and np.allclose(np.diff(s["t"]), 1e-3)
    s = resample(c, T, 300.0)  # T = 1 s is on the grid
    assert len(s["t"]) == 301 and s["t"][-1] == T
    s = resample(c, T, 7.5)  # T is not on the grid: appended
    assert s["t"][-2] == pytest.approx(7 / 7.5) and s["t"][-1] == T
    start, goal = results["problem"]["motion"]["start"], results["problem"]["motion"]["goal"]
    assert np.allclose(s["q"][0], start["position"], atol=1e-12)
    assert np.allclose(s["q"][-1], goal["position"], atol=1e-12)


def test_files_and_yaml_structure(results_file, results, tmp_path):
    written = export_results(results_file, 1000, tmp_path / "export")
    assert sorted(p.name for p in written.values()) == ["joint_trajectory.yaml", "trajectory.csv", "trajectory.json"]
    best = results["paths"][results["best"]]
    names = results["robot"]["joint_names"]
    assert names == ["joint1", "joint2", "joint3"]
    document = json.loads(written["trajectory.json"].read_text())
    assert document["rate_hz"] == 1000 and document["joint_names"] == names and document["label"] == best["label"]
    q = np.asarray(document["positions"])
    assert q.shape == (1001, 3)
    rows = list(csv.reader(io.StringIO(written["trajectory.csv"].read_text())))
    assert rows[0][:4] == ["t", "q_joint1", "q_joint2", "q_joint3"] and len(rows[0]) == 13
    assert np.array_equal(np.array(rows[1:], dtype=float)[:, 1:4], q)
    message = yaml.safe_load(written["joint_trajectory.yaml"].read_text())
    assert set(message) == {"header", "joint_names", "points"}
    assert message["joint_names"] == names
    points = message["points"]
    assert len(points) == 1001
    for j in (0, 1, 437, 1000):
        p = points[j]
        assert set(p) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}
        assert p["positions"] == document["positions"][j]  # floats read back exactly
        assert p["velocities"] == document["velocities"][j]
        assert p["accelerations"] == document["accelerations"][j]
        assert all(isinstance(v, float) for v in p["positions"] + p["velocities"])
        stamp = p["time_from_start"]
        assert stamp == {"sec": j // 1000, "nanosec": (j % 1000) * 1_000_000}


def test_cli_export_and_its_errors(results_file, tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["export", str(results_file), "--rate", "500", "--out", str(out), "--path", "local (1)"]) == 0
    document = json.loads((out / "trajectory.json").read_text())
    assert document["label"] == "local (1)" and len(document["t"]) == 501
    for argv, fragment in (
        ([str(results_file), "--rate", "0"], "--rate: must be a positive number"),
        ([str(results_file), "--rate", "100", "--path", "nowhere"], "no path labelled 'nowhere'"),
        ([str(tmp_path / "missing.json"), "--rate", "100"], "file not found"),
    ):
        bad = tmp_path / "bad"
        assert main(["export", *argv, "--out", str(bad)]) == 2
        err = capsys.readouterr().err
        assert fragment in err and err.count("\n") == 1
        assert not bad.exists()
    (tmp_path / "junk.json").write_text("{not json")
    with pytest.raises(ExportError, match="cannot read a results JSON file"):
        export_results(tmp_path / "junk.json", 100, tmp_path / "x")
    with pytest.raises(ExportError, match="no paths"):
        export_files({"paths": []}, 100)
