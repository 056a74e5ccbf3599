"""The documentation against the code: the README's quick start runs as written, and the
problem-file page lists exactly the keys the parser accepts (docs/problem-file.md). The site
itself is built with ``mkdocs build --strict`` by ``make docs``, part of ``make test``."""

from __future__ import annotations

import ast
import json
import math
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from growpath.problem import attached, collisions, format as problem_format, mesh, moveit, obstacles, pose_goal, robot

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
PROBLEM_PAGE = ROOT / "docs" / "problem-file.md"


# --------------------------------------------------------------------------------------------
# The README's quick start


def fenced_blocks(text: str, language: str) -> list[str]:
    """The contents of the fenced code blocks of one language, in order."""
    return re.findall(rf"^```{language}\n(.*?)^```$", text, flags=re.S | re.M)


def quick_start() -> tuple[str, str, str]:
    """The README's quick start as written: the problem file, the shell command, the Python call."""
    text = README.read_text()
    section = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    (toml,) = fenced_blocks(section, "toml")
    (sh,) = fenced_blocks(section, "sh")
    (python,) = fenced_blocks(section, "python")
    return toml, sh, python


def test_readme_quick_start_is_short():
    toml, sh, python = quick_start()
    assert len(toml.strip().splitlines()) <= 10
    assert len(python.strip().splitlines()) <= 3
    assert len(README.read_text().splitlines()) <= 150


def test_readme_quick_start_runs_as_written(tmp_path):
    toml, sh, python = quick_start()
    # The file name is the one the Python call and the command load.
    (name,) = re.findall(r'load_problem\("([^"]+)"\)', python)
    (tmp_path / name).write_text(toml)

    # The shell command: `growpath solve FILE --out DIR`, run by this interpreter's growpath.
    (line,) = [x for x in sh.splitlines() if x.startswith("growpath ")]
    argv = shlex.split(line.split("#", 1)[0])
    assert argv[:3] == ["growpath", "solve", name], argv
    out = argv[argv.index("--out") + 1]
    run = subprocess.run([sys.executable, "-m", "growpath", *argv[1:]], cwd=tmp_path, capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    results = json.loads((tmp_path / out / "results.json").read_text())
    best = results["paths"][results["best"]]
    assert best["converged"] and math.isfinite(best["J_d"]) and best["J_d"] > 0.0
    assert best["certificate"]["certified"] and best["certificate"]["min_clearance"] >= 0.0099
    for file in ("best_trajectory.csv", "viewer.html", "report.html"):
        assert (tmp_path / out / file).stat().st_size > 0, file

    # The Python call, as a script of its own.
    run = subprocess.run([sys.executable, "-c", python], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    label, j_d, clearance = run.stdout.split("\n")[0].rsplit(" ", 2)
    assert label == best["label"]
    assert math.isfinite(float(j_d)) and float(j_d) == pytest.approx(best["J_d"], rel=1e-9)
    assert float(clearance) >= 0.0099


# --------------------------------------------------------------------------------------------
# Every key of the problem file on its page

#: Each table of the problem file: the page's section (its heading's id) and the keys the parser
#: accepts there.
PARSER_TABLES: dict[str, tuple[str, ...]] = {
    "keys-top": problem_format.TOP_LEVEL_KEYS,
    "keys-robot-builtin": robot.BUILTIN_ROBOT_KEYS,
    "keys-robot-urdf": robot.URDF_ROBOT_KEYS,
    "keys-motion": problem_format.MOTION_KEYS,
    "keys-state": problem_format.BOUNDARY_STATE_KEYS,
    "keys-pose": pose_goal.POSE_KEYS,
    "keys-path": problem_format.PATH_KEYS,
    "keys-limits": problem_format.LIMITS_KEYS,
    "keys-obstacles": obstacles.OBSTACLE_KEYS,
    "keys-box": obstacles.BOX_KEYS,
    "keys-polytope": obstacles.POLYTOPE_KEYS,
    "keys-sphere": obstacles.CURVED_KEYS["sphere"],
    "keys-capsule": obstacles.CURVED_KEYS["capsule"],
    "keys-cylinder": obstacles.CURVED_KEYS["cylinder"],
    "keys-mesh": mesh.MESH_KEYS,
    "keys-mesh-pose": mesh.MESH_POSE_KEYS,
    "keys-approximation": obstacles.APPROXIMATION_KEYS,
    "keys-scene": moveit.SCENE_KEYS,
    "keys-search": problem_format.SEARCH_KEYS,
    "keys-optimizer": problem_format.OPTIMIZER_KEYS,
    "keys-constraints": problem_format.CONSTRAINTS_KEYS,
    "keys-reference": problem_format.REFERENCE_KEYS,
    "keys-allowed-collisions": collisions.ALLOWED_COLLISIONS_KEYS,
    "keys-attached": attached.ATTACHED_KEYS,
}

_HEADING = re.compile(r"^#+ .*?(?:\{#([\w-]+)\})?\s*$")
_ROW = re.compile(r"^\| `([^`]+)` \|(.*)$")


def page_tables(text: str) -> dict[str, dict[str, list[str]]]:
    """The key tables of the page: section id -> {key: the row's other cells}, for each heading
    with an id ``{#keys-...}``; a section ends at the next heading of any level."""
    tables: dict[str, dict[str, list[str]]] = {}
    current = None
    in_code = False
    for line in text.splitlines():
        if line.startswith("```"):
            in_code = not in_code
            continue
        if in_code:
            continue
        heading = _HEADING.match(line)
        if heading:
            current = heading.group(1) if heading.group(1) and heading.group(1).startswith("keys-") else None
            if current is not None:
                assert current not in tables, f"two sections {current!r}"
                tables[current] = {}
            continue
        row = _ROW.match(line)
        if row and current is not None:
            key = row.group(1)
            assert key not in tables[current], f"key {key!r} twice in {current!r}"
            tables[current][key] = [cell.strip() for cell in row.group(2).split("|")]
    return tables


def key_differences(text: str) -> list[str]:
    """What the page and the parser disagree on, one line each (empty when they agree)."""
    tables = page_tables(text)
    problems = [f"section {s!r} is missing from the page" for s in PARSER_TABLES if s not in tables]
    problems += [f"section {s!r} is on the page, not in the parser's tables" for s in tables if s not in PARSER_TABLES]
    for section, keys in PARSER_TABLES.items():
        listed = tables.get(section, {})
        problems += [f"{section}: key {k!r} accepted by the parser, not on the page" for k in keys if k not in listed]
        problems += [f"{section}: key {k!r} on the page, not accepted by the parser" for k in listed if k not in keys]
    return problems


def test_every_parser_key_is_on_the_problem_file_page():
    assert key_differences(PROBLEM_PAGE.read_text()) == []


def test_the_page_states_the_parser_defaults():
    """The default column of [optimizer], [constraints] and the automatic search's budgets is the
    parser's default."""
    tables = page_tables(PROBLEM_PAGE.read_text())
    defaults = {
        "keys-optimizer": problem_format._OPTIMIZER_DEFAULTS,
        "keys-constraints": problem_format._CONSTRAINT_DEFAULTS,
        "keys-search": {"max_candidates": problem_format.AUTOMATIC_MAX_CANDIDATES,
                        "time_budget": problem_format.AUTOMATIC_TIME_BUDGET},
        "keys-robot-urdf": {"max_vertices": robot.DEFAULT_MAX_VERTICES},
        "keys-mesh": {"threshold": mesh.DEFAULT_THRESHOLD},
        "keys-scene": {"mesh_threshold": mesh.DEFAULT_THRESHOLD},
    }
    for section, values in defaults.items():
        for key, value in values.items():
            cell = tables[section][key][1]  # columns: type, default, meaning
            assert re.fullmatch(r"`[^`]+`", cell), f"{section}.{key}: the default {cell!r} is not one literal"
            shown = json.loads(cell.strip("`"))  # TOML's true, false, "text" and numbers read as JSON
            assert type(shown) in (type(value), int if isinstance(value, float) else type(value)) and shown == value, \
                f"{section}.{key}: the page says {cell}, the parser {value!r}"


def test_the_key_check_fails_when_a_key_leaves_the_page():
    """The check above can fail: the page without one row, or with a key the parser does not know."""
    text = PROBLEM_PAGE.read_text()
    without = re.sub(r"^\| `refine_samples` \|.*\n", "", text, flags=re.M)
    assert without != text
    assert key_differences(without) == ["keys-constraints: key 'refine_samples' accepted by the parser, not on the page"]
    extra = text.replace("| `seeds` |", "| `seed` |", 1)
    assert sorted(key_differences(extra)) == sorted([
        "keys-obstacles: key 'seeds' accepted by the parser, not on the page",
        "keys-obstacles: key 'seed' on the page, not accepted by the parser",
    ])
    moved = text.replace("{#keys-mesh-pose}", "")
    assert "section 'keys-mesh-pose' is missing from the page" in key_differences(moved)


def test_the_parser_tables_are_what_the_parser_checks():
    """The constants are what the parser passes to its table checker: an unknown key's error lists
    them (spot checks on tables of the paper's example)."""
    from growpath.problem import ProblemError, paper_example, problem_from_dict

    base = paper_example().to_dict()
    for path, keys in (((), problem_format.TOP_LEVEL_KEYS), (("optimizer",), problem_format.OPTIMIZER_KEYS),
                       (("motion",), problem_format.MOTION_KEYS), (("motion", "goal"), problem_format.BOUNDARY_STATE_KEYS),
                       (("path",), problem_format.PATH_KEYS), (("limits",), problem_format.LIMITS_KEYS),
                       (("robot",), robot.BUILTIN_ROBOT_KEYS), (("constraints",), problem_format.CONSTRAINTS_KEYS),
                       (("search",), problem_format.SEARCH_KEYS)):
        data = json.loads(json.dumps(base))
        table = data
        for part in path:
            table = table.setdefault(part, {})
        table["no_such_key"] = 1
        with pytest.raises(ProblemError, match=re.escape(f"(allowed: {', '.join(keys)})")):
            problem_from_dict(data)


#: The names under which the parser modules hold the tables of PARSER_TABLES.
TABLE_CONSTANTS = {
    "TOP_LEVEL_KEYS", "MOTION_KEYS", "BOUNDARY_STATE_KEYS", "PATH_KEYS", "LIMITS_KEYS", "SEARCH_KEYS", "OPTIMIZER_KEYS",
    "CONSTRAINTS_KEYS", "REFERENCE_KEYS", "BUILTIN_ROBOT_KEYS", "URDF_ROBOT_KEYS", "OBSTACLE_KEYS", "BOX_KEYS",
    "POLYTOPE_KEYS", "APPROXIMATION_KEYS", "CURVED_KEYS[kind]", "MESH_KEYS", "MESH_POSE_KEYS", "SCENE_KEYS", "POSE_KEYS",
    "ALLOWED_COLLISIONS_KEYS", "ATTACHED_KEYS",
}


def test_every_table_the_parser_reads_is_one_of_the_listed():
    """Each table check of the parser (``FieldReader.table(value, field, allowed, ...)``) takes one
    of the constants above, or a literal subset of one of them, so a new table or key list cannot
    bypass the page."""
    known = [set(keys) for keys in PARSER_TABLES.values()]
    calls = []
    for file in sorted((ROOT / "python" / "growpath" / "problem").glob("*.py")):
        for node in ast.walk(ast.parse(file.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "table":
                assert len(node.args) >= 3, f"{file.name}:{node.lineno}: table() without its allowed keys"
                allowed = node.args[2]
                text = ast.unparse(allowed)
                calls.append(text)
                if isinstance(allowed, ast.Tuple):
                    literal = set(ast.literal_eval(allowed))
                    assert any(literal <= keys for keys in known), f"{file.name}:{node.lineno}: keys {text} on no page table"
                else:
                    assert text in TABLE_CONSTANTS, f"{file.name}:{node.lineno}: table keys {text} not in PARSER_TABLES"
    assert len(calls) >= 20
