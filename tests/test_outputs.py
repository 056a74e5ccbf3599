"""Classes first and outputs in the solve's time (issues 22 and 24): an automatic search's table has
one row per homotopy class (its best optimum, how many optima fell into it), results.json keeps
every optimum, the figures draw each class's best by default (``--figures all`` every optimum,
``none`` none), and the viewer and report are written before the figures."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import growpath
from growpath import figures
from growpath.cli import table
from growpath.problem import problem_from_dict
from growpath.report import write_all
from growpath.results import CLASS_COLUMNS, class_groups, search_from_dict, shown_paths, table_data

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_automatic_search import seedless  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "park1997.toml"
FIGURE_FILES = {f"{name}.{fmt}" for name in figures.FIGURES for fmt in ("png", "svg")}


@pytest.fixture(scope="module")
def searched(tmp_path_factory):
    """The paper's example without seeds, 12 candidates: several classes, one of them holding
    many near-equal local optima (the polish restarts of the best class)."""
    out = tmp_path_factory.mktemp("searched")
    result = growpath.automatic_search(problem_from_dict(seedless()), max_candidates=12)
    file = growpath.write_results(result, out)["json"]
    return {"result": result, "file": file, "data": growpath.load_results(file)}


def test_table_has_one_row_per_class_with_its_best_and_count(searched):
    result = searched["result"]
    classes = {p.path_class for p in result.paths}
    members = {c: [i for i, p in enumerate(result.paths) if p.path_class == c] for c in classes}
    assert len(classes) >= 3 and max(len(m) for m in members.values()) >= 4  # optima to fold
    data = table_data(result)
    assert data["columns"] == CLASS_COLUMNS
    rows = data["rows"]
    assert len(rows) == len(classes)
    title = [c[0] for c in CLASS_COLUMNS]
    for row, c in zip(rows, sorted(classes)):
        assert sorted(row["members"]) == members[c]
        best = min((i for i in members[c] if result.paths[i].converged), key=lambda i: result.paths[i].J_d)
        assert row["index"] == best == row["members"][0]
        cells = dict(zip(title, row["cells"]))
        assert cells["class"].rstrip(" *") == f"class {c + 1}"
        assert cells["optima"] == str(len(members[c])) and cells["J_d*"] == f"{result.paths[best].J_d:.4f}"
        assert cells["found by"] == result.paths[best].found_by and cells["found in"] == result.paths[best].found_in
        values = [result.paths[i].J_d for i in members[c]]
        spread = (max(values) - min(values)) / min(values)
        assert cells["spread"] == ("-" if len(values) == 1 else f"+{100 * spread:.2f}%")
        assert row["best"] == (best == result.best_index)
    # The polish restarts' near-equal optima of the best class are one row, the global optimum's.
    crowded = max(rows, key=lambda r: len(r["members"]))
    assert crowded["best"] and len(crowded["members"]) >= 4
    # The text table: one line per class, the global optimum's marked.
    lines = table(result).splitlines()
    assert lines[0].split()[:2] == ["class", "optima"] and set(lines[1]) == {"-"}
    assert [line.split()[:3] for line in lines[2:] if line.startswith("class ")] == [
        ["class", f"{c + 1}" + ("*" if rows[n]["best"] else ""), str(len(members[c]))] for n, c in enumerate(sorted(classes))]


def test_results_json_keeps_every_optimum_with_its_class(searched):
    data, result = searched["data"], searched["result"]
    assert len(data["paths"]) == len(result.paths) > len(class_groups(result))
    assert [p["class"] for p in data["paths"]] == [p.path_class for p in result.paths]
    rebuilt = search_from_dict(data)
    assert table(rebuilt).splitlines()[:-1] == table(result).splitlines()[:-1]  # the table from the file alone
    assert shown_paths(data, "best") == sorted(g[0] for g in class_groups(result))
    assert shown_paths(data, "all") == list(range(len(data["paths"]))) and shown_paths(data, "none") == []


def test_a_seed_search_keeps_one_row_per_combination():
    from growpath.results import TABLE_COLUMNS

    result = growpath.global_search(growpath.paper_example(), method="fast")
    data = table_data(result)
    assert data["columns"] == TABLE_COLUMNS
    assert [r["label"] for r in data["rows"]] == [p.label for p in result.paths] == list(result.problem.labels)
    assert class_groups(result) == [[i] for i in range(len(result.paths))]


def test_viewer_and_report_come_before_the_figures(searched, tmp_path):
    """The figures are drawn after the answer: when they start, viewer.html and a report saying
    they are being drawn are on disk and no figure is; the report is then written again with
    them."""
    seen = {}

    def progress(step):
        if step.startswith("figures 3-6"):
            seen["files"] = {p.name for p in tmp_path.iterdir()}
            seen["report"] = (tmp_path / "report.html").read_text()

    written = write_all(searched["data"], tmp_path, progress=progress)
    assert {"viewer.html", "report.html"} <= seen["files"] and not seen["files"] & FIGURE_FILES
    assert 'id="figures-pending"' in seen["report"] and "data:image/png;base64," not in seen["report"]
    final = written["report"].read_text()
    assert 'id="figures-pending"' not in final and final.count("data:image/png;base64,") == 4
    assert 0 < written.answer_seconds < written.figure_seconds


def _run(*args):
    return subprocess.run([sys.executable, "-m", "growpath.cli", *args], capture_output=True, text=True)


@pytest.mark.parametrize("choice", ["best", "all", "none"])
def test_plot_figures_option_writes_what_it_promises(searched, tmp_path, choice):
    data = searched["data"]
    run = _run("plot", str(searched["file"]), "--out", str(tmp_path), "--figures", choice)
    assert run.returncode == 0, run.stderr
    names = {p.name for p in tmp_path.iterdir()}
    assert {"viewer.html", "report.html"} <= names
    report = (tmp_path / "report.html").read_text()
    if choice == "none":
        assert not names & FIGURE_FILES and "data:image/png;base64," not in report
        return
    assert FIGURE_FILES <= names and report.count("data:image/png;base64,") == 4
    drawn = shown_paths(data, choice)
    assert len(drawn) == (len(class_groups(search_from_dict(data))) if choice == "best" else len(data["paths"]))
    note = re.search(r'<p class="note" id="figures-drawn">(.*?)</p>', report, re.S).group(1)
    if choice == "best":
        assert f"{len(drawn)} of the {len(data['paths'])} optima" in note
        assert all(data["paths"][i]["label"] in note for i in drawn)
    else:
        assert f"every path ({len(data['paths'])})" in note
    # Fig. 3 has one panel per path drawn (the figure the file holds, made again from the same data).
    fig = figures.fig3_paths(figures.drawn_scene(data, choice))
    assert len(fig.axes) == len(drawn)
    figures.plt.close(fig)


def test_figures_of_each_class_say_how_many_optima_they_stand_for(searched):
    data = searched["data"]
    scene = figures.drawn_scene(data, "best")
    sizes = {g[0]: len(g) for g in class_groups(searched["result"])}
    assert [p["label"] for p in scene.paths] == [data["paths"][i]["label"] for i in sorted(sizes)]
    assert scene.stands_for == [sizes[i] for i in sorted(sizes)]
    assert scene.paths[scene.best]["label"] == data["paths"][data["best"]]["label"]  # the global optimum is its class's best
    labels = [figures._label(scene, i) for i in range(len(scene.paths))]
    assert any(f"(best of {n})" in label for label, n in zip(labels, scene.stands_for) if n > 1)
    every = figures.drawn_scene(data, "all")
    assert len(every.paths) == len(data["paths"]) and every.stands_for == [1] * len(data["paths"])


def test_no_figures_and_figures_all_contradict(searched, tmp_path):
    for command in (["plot", str(searched["file"])], ["solve", str(EXAMPLE)], ["demo"]):
        run = _run(*command, "--out", str(tmp_path / "x"), "--no-figures", "--figures", "all")
        assert run.returncode == 2 and run.stderr.strip() == "growpath: error: --no-figures: contradicts --figures all", run.stderr
    assert not (tmp_path / "x").exists()
    # --no-figures alone is --figures none.
    run = _run("plot", str(searched["file"]), "--out", str(tmp_path / "plain"), "--no-figures")
    assert run.returncode == 0 and not {p.name for p in (tmp_path / "plain").iterdir()} & FIGURE_FILES


def test_report_folds_every_optimum_under_the_class_table(searched, tmp_path):
    written = write_all(searched["data"], tmp_path, figures="none")
    text = written["report"].read_text()
    result = searched["result"]
    table_html = re.search(r'<table class="results">(.*?)</table>', text, re.S).group(1)
    rows = re.findall(r"<tr[^>]*>(.*?)</tr>", table_html)[1:]
    assert len(rows) == len(class_groups(result))
    every = re.search(r'<details id="every-optimum">(.*?)</details>', text, re.S).group(1)
    folded = len(result.paths) - len(class_groups(result))
    assert f"the {len(result.paths)} distinct local optima ({folded} folded" in every
    assert len(re.findall(r"<tr", re.search(r'<table class="results" id="optima">(.*?)</table>', every, re.S).group(1))) == len(result.paths) + 1
    assert json.loads(Path(searched["file"]).read_text())["automatic"]["distinct_optima"] == len(result.paths)
