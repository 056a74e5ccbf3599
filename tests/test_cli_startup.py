"""``growpath --version`` and ``growpath --help`` are answered by growpath.__main__ without importing
growpath.cli, numpy or the native core, and print what growpath.cli's parser prints. (Their times
are measured apart, not asserted here: see STATUS.md.)"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import growpath.__main__ as entry
from growpath.cli import main as cli_main

HEAVY = ("numpy", "growpath.cli", "growpath._core", "growpath.planner", "growpath.problem")


def _printed(capsys, call, argv) -> tuple[int, str]:
    with pytest.raises(SystemExit) as stop:
        call(argv)
    return stop.value.code, capsys.readouterr().out


@pytest.mark.parametrize("argv", [["--help"], ["-h"], ["--version"]])
def test_the_fast_answers_are_the_commands_own(capsys, argv):
    fast = _printed(capsys, entry.main, argv)
    full = _printed(capsys, cli_main, argv)
    assert fast == full
    assert fast[0] == 0 and fast[1].startswith("usage: growpath" if argv != ["--version"] else "growpath ")


def _imported_after(code: str) -> dict:
    script = f"import sys\n{code}\nimport json\nprint(json.dumps({{m: m in sys.modules for m in {HEAVY!r}}}))"
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout.splitlines()[-1])


@pytest.mark.parametrize("argv", [["--help"], ["--version"]])
def test_the_fast_answers_import_nothing_heavy(argv):
    code = f"import growpath.__main__ as m\ntry:\n    m.main({argv!r})\nexcept SystemExit:\n    pass"
    assert _imported_after(code) == dict.fromkeys(HEAVY, False)


def test_the_package_imports_its_names_on_first_use():
    assert _imported_after("import growpath") == dict.fromkeys(HEAVY, False)
    loaded = _imported_after("import growpath\ngrowpath.global_search")
    assert loaded["numpy"] and loaded["growpath.planner"] and not loaded["growpath.cli"]
    import growpath

    for name in growpath.__all__:
        assert getattr(growpath, name) is not None, name
    assert growpath.load_problem is __import__("growpath.problem", fromlist=["load_problem"]).load_problem
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        growpath.no_such_name  # noqa: B018


def test_other_commands_go_to_the_cli(capsys):
    """Anything but the bare --version / --help is the CLI's (its errors and exit statuses)."""
    code, out = _printed(capsys, entry.main, ["solve", "--help"])
    assert code == 0 and out.startswith("usage: growpath solve")
    with pytest.raises(SystemExit) as stop:
        entry.main([])
    assert stop.value.code == 2
