"""Installed the Python way (issue 16): a wheel built by pip from a clean copy of the tree, in a
fresh venv with nothing else, runs ``growpath demo`` and writes a viewer with three.js inlined;
the vendored three.js is npm's build of the pinned version; ``growpath --version``,
``python -m growpath``, ``growpath --help`` with one line per command; a missing optional
package (``growpath[urdf]``, ``growpath[ray]``) is one line naming the extra, exit status 2."""

import base64
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
import zipfile
from pathlib import Path

import pytest

import growpath
from growpath.cli import main
from growpath.extras import EXTRAS, MissingExtra, require

from test_problem_urdf import LIMITS, PROBLEM
from test_urdf import SYNTHETIC, write_mesh

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

REPO = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
THREE_DIR = REPO / "python" / "growpath" / "assets" / "three"
#: The vendored files, by their path inside the npm package three.
THREE_FILES = ("build/three.core.js", "build/three.module.js", "examples/jsm/controls/OrbitControls.js", "LICENSE", "package.json")
#: What a user's environment must not lend the installed package.
SCRUBBED = ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "GROWPATH_THREE_DIR", "PYTHONSTARTUP")


def _env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in SCRUBBED}
    env.update(extra)
    return env


def _run(args, cwd, timeout=600, **env):
    return subprocess.run([str(a) for a in args], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=_env(**env))


# ---------------------------------------------------------------------------------------------
# --help, --version, python -m growpath


def test_help_lists_every_command_on_one_line(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    # argparse writes the command names from the parser itself into the usage: {solve,demo,...}
    commands = re.search(r"\{([a-z,]+)\}", text).group(1).split(",")
    assert {"solve", "demo", "retime", "plot", "export", "bench"} <= set(commands)
    lines = text.splitlines()
    first = next(i for i, line in enumerate(lines) if line.strip().startswith(commands[0] + " "))
    listed = lines[first:first + len(commands)]
    for name, line in zip(commands, listed):
        assert re.fullmatch(rf"    {name}\s+\S.*", line), line  # the name and its description
        assert len(line) <= 80, line
    assert lines[first + len(commands)].strip() == ""  # no continuation line: one line each
    assert "--version" in text


def test_version_and_python_dash_m(tmp_path):
    from importlib.metadata import version

    assert growpath.__version__ == PYPROJECT["project"]["version"] == version("growpath")
    script = Path(sys.executable).with_name("growpath")
    for command in ([script], [sys.executable, "-m", "growpath"]):
        run = _run([*command, "--version"], tmp_path)
        assert (run.returncode, run.stdout, run.stderr) == (0, f"growpath {growpath.__version__}\n", ""), command
    helps = [_run([*command, "--help"], tmp_path, COLUMNS="80") for command in ([script], [sys.executable, "-m", "growpath"])]
    assert helps[0].returncode == helps[1].returncode == 0
    assert helps[0].stdout == helps[1].stdout and helps[0].stdout.startswith("usage: growpath ")
    bare = _run([sys.executable, "-m", "growpath"], tmp_path)
    assert bare.returncode == 2 and "usage: growpath " in bare.stderr and "Traceback" not in bare.stderr


# ---------------------------------------------------------------------------------------------
# Optional parts: one line naming the extra, exit status 2


def test_extras_match_pyproject():
    declared = PYPROJECT["project"]["optional-dependencies"]
    core = {re.split(r"[<>=;\[ ]", d)[0].lower() for d in PYPROJECT["project"]["dependencies"]}
    assert {"matplotlib", "numpy", "scipy"} <= core  # what the default commands need
    for extra, modules in EXTRAS.items():
        distributions = {re.split(r"[<>=;\[ ]", d)[0].lower().replace("-", "_") for d in declared[extra]}
        assert distributions - core == set(modules), extra
    assert declared["ray"] == ["ray>=2.9"]


def test_missing_extra_is_one_line_with_exit_status_2(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # "import ray" fails as if it were not installed
    with pytest.raises(MissingExtra) as info:
        require("ray", "growpath batch --ray")
    assert str(info.value) == "growpath batch --ray needs the optional package ray (pip install 'growpath[ray]')"
    import growpath.bench

    monkeypatch.setattr(growpath.bench, "run", lambda quick: require("ray", "this command"))
    assert main(["bench"]) == 2
    captured = capsys.readouterr()
    assert captured.err == "growpath: error: this command needs the optional package ray (pip install 'growpath[ray]')\n"


SRDF = '<?xml version="1.0"?>\n<robot name="synthetic"><disable_collisions link1="base" link2="l1" reason="Adjacent"/></robot>\n'


@pytest.fixture(scope="module")
def urdf_folder(tmp_path_factory):
    """The synthetic URDF arm of test_urdf.py in a problem file (with and without an SRDF), and
    the results of solving it (results.json only)."""
    folder = tmp_path_factory.mktemp("urdf")
    (folder / "arm" / "meshes").mkdir(parents=True)
    write_mesh(folder / "arm" / "meshes" / "blob.stl")
    (folder / "arm" / "synthetic.urdf").write_text(SYNTHETIC)
    (folder / "arm" / "synthetic.srdf").write_text(SRDF)
    (folder / "problem.toml").write_text(PROBLEM.format(robot_extra="", limits=LIMITS))
    (folder / "with_srdf.toml").write_text(PROBLEM.format(robot_extra='srdf = "arm/synthetic.srdf"', limits=LIMITS))
    result = growpath.global_search(growpath.load_problem(folder / "problem.toml"), threads=1)
    growpath.write_results(result, folder / "solved")
    return folder


def _blocking(folder: Path, modules) -> dict:
    """Environment of a Python process in which importing any of ``modules`` fails as if they
    were not installed (a sitecustomize puts None in sys.modules)."""
    site = folder / f"without_{'_'.join(modules)}"
    site.mkdir(exist_ok=True)
    (site / "sitecustomize.py").write_text("import sys\n" + "".join(f"sys.modules[{m!r}] = None\n" for m in modules))
    return {"PYTHONPATH": str(site), **_empty_cache(site)}


def _empty_cache(folder: Path) -> dict:
    """An empty cache folder for a process: a URDF import cached by an earlier run (it needs no
    URDF extra to be read back) would hide the refusal these tests expect."""
    cache = Path(tempfile.mkdtemp(prefix="cache-", dir=folder))
    return {"GROWPATH_CACHE_DIR": str(cache)}


def _expect_one_line(run, *fragments):
    assert run.returncode == 2, (run.stdout, run.stderr)
    assert "Traceback" not in run.stderr and run.stderr.count("\n") == 1, run.stderr
    assert run.stderr.startswith("growpath: error: ")
    assert "pip install 'growpath[urdf]'" in run.stderr
    for fragment in fragments:
        assert fragment in run.stderr, run.stderr


@pytest.mark.parametrize("module, problem, field", [
    ("yourdfpy", "problem.toml", "robot.urdf"),
    ("trimesh", "problem.toml", "robot.urdf"),
    ("lxml", "problem.toml", "robot.urdf"),
    ("lxml", "with_srdf.toml", "robot.srdf"),  # the SRDF is read (with lxml) before the URDF
])
def test_urdf_problem_without_the_urdf_extra(urdf_folder, module, problem, field):
    out = urdf_folder / f"out_{module}_{problem}"
    run = subprocess.run([sys.executable, "-m", "growpath", "solve", problem, "--out", str(out)], cwd=urdf_folder,
                         capture_output=True, text=True, env=_env(**_blocking(urdf_folder, [module])))
    _expect_one_line(run, f"{problem}: {field}: ")
    assert run.stdout == "" and not out.exists()  # nothing written


@pytest.mark.parametrize("command", [["plot", "solved/results.json", "--out", "plotted"], ["retime", "solved/results.json", "--out", "retimed"]])
def test_urdf_results_without_the_urdf_extra(urdf_folder, command):
    run = subprocess.run([sys.executable, "-m", "growpath", *command], cwd=urdf_folder, capture_output=True, text=True,
                         env=_env(**_blocking(urdf_folder, ["yourdfpy"])))
    _expect_one_line(run, "solved/results.json: ", "robot.urdf: ")
    assert not (urdf_folder / command[-1]).exists()


# ---------------------------------------------------------------------------------------------
# three.js, vendored


def test_vendored_three_is_the_pinned_version():
    pinned = json.loads((REPO / "viewer" / "package.json").read_text())["dependencies"]["three"]
    locked = json.loads((REPO / "viewer" / "package-lock.json").read_text())["packages"]["node_modules/three"]["version"]
    vendored = json.loads((THREE_DIR / "package.json").read_text())
    assert vendored["name"] == "three" and vendored["version"] == pinned == locked
    assert vendored["license"] == "MIT" and (THREE_DIR / "LICENSE").read_text().startswith("The MIT License")
    assert sorted(str(p.relative_to(THREE_DIR)) for p in THREE_DIR.rglob("*") if p.is_file()) == sorted(THREE_FILES)


def test_vendored_three_equals_the_npm_package(tmp_path):
    """`npm ci` of viewer/package-lock.json (which checks the tarball's sha512) gives the same
    bytes as the copy in the source tree (refresh it with `make three-update`)."""
    npm = shutil.which("npm")
    assert npm is not None, "npm is needed to check the vendored three.js against the npm package (a developer tool)"
    for name in ("package.json", "package-lock.json"):
        shutil.copy(REPO / "viewer" / name, tmp_path / name)
    run = _run([npm, "ci", "--ignore-scripts", "--no-audit", "--no-fund"], tmp_path, timeout=300)
    assert run.returncode == 0, run.stderr
    for rel in THREE_FILES:
        assert (tmp_path / "node_modules" / "three" / rel).read_bytes() == (THREE_DIR / rel).read_bytes(), rel


# ---------------------------------------------------------------------------------------------
# The wheel, from a clean copy, in a fresh venv


def _clean_copy(target: Path) -> None:
    """The files git tracks or would track (``git ls-files``: committed, staged, and new ones
    not ignored), as they are in the working tree, with their modification times (so that
    cargo, keyed on the copy's path and the files' times, rebuilds only what changed)."""
    listing = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=REPO,
                             capture_output=True, check=True).stdout.decode().split("\0")
    shutil.rmtree(target, ignore_errors=True)
    for rel in filter(None, listing):
        source = REPO / rel
        if source.is_file():  # a tracked file deleted in the working tree is not copied
            (target / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target / rel)


def _importmap_scripts(page: str) -> dict[str, bytes]:
    importmap = json.loads(re.search(r'<script type="importmap">(.*?)</script>', page, re.S).group(1))
    urls = importmap["imports"]
    assert all(u.startswith("data:text/javascript;base64,") for u in urls.values()), list(urls)
    return {name: base64.b64decode(u.split(",", 1)[1]) for name, u in urls.items()}


@pytest.mark.slow
def test_wheel_from_a_clean_copy_runs_the_demo_in_a_fresh_venv(tmp_path):
    began = time.perf_counter()
    times = {}
    # The copy sits at a fixed place per checkout, so that the cargo target folder's build of it
    # is reused; the default target folder is the one `make install` (maturin develop) fills.
    source = Path(tempfile.gettempdir()) / f"growpath-wheel-src-{hashlib.sha1(str(REPO).encode()).hexdigest()[:10]}"
    _clean_copy(source)
    cargo_target = os.environ.get("CARGO_TARGET_DIR", str(REPO / "target"))
    dist = tmp_path / "dist"
    run = _run([sys.executable, "-m", "pip", "wheel", source, "--no-deps", "--wheel-dir", dist], tmp_path, CARGO_TARGET_DIR=cargo_target)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    times["pip wheel"] = time.perf_counter() - began
    (wheel,) = dist.glob("growpath-*.whl")
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        metadata = z.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
        for rel in THREE_FILES:
            assert z.read(f"growpath/assets/three/{rel}") == (THREE_DIR / rel).read_bytes(), rel
    assert "growpath/__main__.py" in names and any(n.startswith("growpath/_core") for n in names)
    requires = re.findall(r"^Requires-Dist: ([A-Za-z0-9_.-]+)(.*)$", metadata, re.M)
    core = {name for name, rest in requires if "extra ==" not in rest}
    assert {"numpy", "scipy", "matplotlib"} <= core, requires
    assert {"urdf", "ray"} <= set(re.findall(r"^Provides-Extra: (\S+)$", metadata, re.M))
    # The sdist (python -m build makes one first) carries the vendored three.js too.
    maturin = shutil.which("maturin", path=str(Path(sys.executable).parent))
    assert maturin is not None, "maturin (make install puts it into .venv) makes the sdist"
    run = _run([maturin, "sdist", "--manifest-path", source / "crates" / "growpath-python" / "Cargo.toml", "--out", dist], source)
    assert run.returncode == 0, run.stderr[-3000:]
    (sdist,) = dist.glob("growpath-*.tar.gz")
    with tarfile.open(sdist) as tar:
        members = {m.split("/", 1)[1] for m in tar.getnames() if "/" in m}
    for rel in THREE_FILES:
        assert f"python/growpath/assets/three/{rel}" in members, rel
    times["sdist"] = time.perf_counter() - began

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, env=_env())
    python, growpath_script = venv / "bin" / "python", venv / "bin" / "growpath"
    before = set(_run([python, "-m", "pip", "list", "--format=freeze"], tmp_path).stdout.split())
    run = _run([python, "-m", "pip", "install", "--quiet", "--no-compile", wheel], tmp_path)  # its dependencies from PyPI
    assert run.returncode == 0, run.stderr[-3000:]
    installed = {line.split("==")[0].lower() for line in _run([python, "-m", "pip", "list", "--format=freeze"], tmp_path).stdout.split()} - {
        line.split("==")[0].lower() for line in before}
    assert {"growpath", "numpy", "scipy", "matplotlib"} <= installed
    assert not installed & {"yourdfpy", "trimesh", "lxml", "pin", "ray", "pytest"}, installed  # nothing else
    times["venv + pip install"] = time.perf_counter() - began

    work = tmp_path / "work"  # not the source tree: nothing there to import
    work.mkdir()
    run = _run([growpath_script, "--version"], work)
    assert (run.returncode, run.stdout) == (0, f"growpath {growpath.__version__}\n"), run.stderr
    run = _run([python, "-m", "growpath", "--help"], work)
    assert run.returncode == 0 and "demo" in run.stdout
    run = _run([growpath_script, "demo", "--out", "out"], work)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-3000:]
    times["demo"] = time.perf_counter() - began
    three_core = (THREE_DIR / "build" / "three.core.js").read_bytes()
    for method in ("fast", "paper"):
        folder = work / "out" / method
        assert (folder / "report.html").stat().st_size > 0
        page = (folder / "viewer.html").read_text()
        assert "<script src" not in page and not re.search(r"""(src|href)\s*=\s*["']https?:""", page)  # no network
        scripts = _importmap_scripts(page)
        assert scripts["three/core"] == three_core  # the package's vendored build, inlined
        assert b"from 'three/core'" in scripts["three"] and b"./three.core.js" not in scripts["three"]
    run = _run([growpath_script, "export", "out/fast/results.json", "--rate", "200", "--out", "exported"], work)
    assert run.returncode == 0 and (work / "exported" / "joint_trajectory.yaml").is_file(), run.stderr
    # A URDF robot without growpath[urdf] (really missing here): one line, exit status 2.
    (work / "arm" / "meshes").mkdir(parents=True)
    write_mesh(work / "arm" / "meshes" / "blob.stl")
    (work / "arm" / "synthetic.urdf").write_text(SYNTHETIC)
    (work / "urdf.toml").write_text(PROBLEM.format(robot_extra="", limits=LIMITS))
    _expect_one_line(_run([growpath_script, "solve", "urdf.toml"], work, **_empty_cache(work)), "urdf.toml: robot.urdf: ", "yourdfpy")
    times["total"] = time.perf_counter() - began
    print(f"\nwheel {wheel.name}: {wheel.stat().st_size / 1e6:.2f} MB; "
          + ", ".join(f"{k} at {v:.0f} s" for k, v in times.items()))
