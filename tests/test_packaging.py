"""A wheel built from a clean copy of the checkout, installed apart from it, works from an
empty folder: the robots, scenes and scenarios are package data, found with
importlib.resources (docs/installation.md).

The copy holds what a clone would (git's tracked and untracked-but-not-ignored files, the
top-level robots/ and tasks/ symbolic links included); the wheel is built offline
(``--no-build-isolation``: the dev extra's setuptools builds it) and installed with
``pip install --no-deps --target`` beside the environment's dependencies. The installed
copy's compiled kernels run as Python (``NUMBA_DISABLE_JIT=1``): compiling them afresh
would take a minute and is not what this test is about.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

CHECKOUT = Path(__file__).resolve().parents[1]
DATA_SUFFIXES = (".xml", ".toml")


def _clean_copy(dest: Path) -> None:
    """The files a clone would have (tracked or untracked, not ignored), symlinks kept."""
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"],
                            cwd=CHECKOUT, capture_output=True, check=True).stdout
    for name in filter(None, listed.decode().split("\0")):
        src, dst = CHECKOUT / name, dest / name
        if not os.path.lexists(src):  # deleted in the working tree
            continue
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            os.symlink(os.readlink(src), dst)
        elif src.is_file():
            shutil.copy2(src, dst)


def _run(args: list[str], cwd: Path, env: dict) -> subprocess.CompletedProcess:
    result = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, (args, result.stdout[-2000:], result.stderr[-2000:])
    return result


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, dict]:
    if shutil.which("git") is None or not (CHECKOUT / ".git").exists():
        pytest.skip("needs a git checkout (the wheel is built from a clean copy of it)")
    root = tmp_path_factory.mktemp("packaging")
    source, dist, site = root / "source", root / "dist", root / "site"
    _clean_copy(source)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
          "--wheel-dir", str(dist), str(source)], root, env)
    wheels = list(dist.glob("usm_qp-*.whl"))
    assert len(wheels) == 1
    _run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site),
          str(wheels[0])], root, env)
    env |= {"PYTHONPATH": str(site), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
            "NUMBA_DISABLE_JIT": "1", "NUMBA_CACHE_DIR": str(root / "numba")}
    empty = root / "empty"
    empty.mkdir()
    return site, env | {"EMPTY": str(empty)}


CHECK = """
import sys
from importlib.resources import files
from pathlib import Path
import usm_qp
from usm_qp import DEFAULT_ROBOT, Robot
from usm_qp.paths import DATA_DIR
assert Path(usm_qp.__file__).is_relative_to(Path(sys.argv[1])), usm_qp.__file__
robot = Robot.from_mjcf(DEFAULT_ROBOT)
assert (robot.n_joints, robot.n_thrusters) == (8, 7)
data = files("usm_qp") / "data"
found = sorted(str(p.relative_to(DATA_DIR)) for p in Path(str(data)).rglob("*")
               if p.suffix in (".xml", ".toml"))
print("\\n".join(found))
"""


def test_the_installed_copy_has_every_data_file(installed):
    """importlib.resources finds, in the installed copy, every robot, scene and scenario
    file of the checkout's usm_qp/data (and the package is the installed one)."""
    site, env = installed
    out = _run([sys.executable, "-c", CHECK, str(site)], Path(env["EMPTY"]), env).stdout
    expected = sorted(str(p.relative_to(CHECKOUT / "usm_qp" / "data"))
                      for p in (CHECKOUT / "usm_qp" / "data").rglob("*")
                      if p.suffix in DATA_SUFFIXES)
    assert out.split() == expected
    assert {"robots/eely.xml", "robots/usm7.xml", "robots/scenes/obstacles/course.xml",
            "tasks/ca_single_tb.toml"} <= set(expected)


def test_the_cli_works_from_an_empty_folder(installed):
    site, env = installed
    cli, empty = str(site / "bin" / "usm-qp"), Path(env["EMPTY"])
    report = _run([cli, "report", "--out", "report"], empty, env)
    assert "eely.xml: nq=15 nv=14" in report.stdout
    assert (empty / "report" / "model_report.json").is_file()
    listed = _run([cli, "scenarios"], empty, env).stdout
    shipped = sorted(p.stem for p in (CHECKOUT / "usm_qp" / "data" / "tasks").glob("*.toml"))
    names = {line.split()[0] for line in listed.splitlines() if line.strip()}
    assert set(shipped) <= names and {"ca_single_tb", "usm7_ca_single"} <= names
    _run([cli, "run", "ca_single_tb", "--set", "duration_s=0.3", "--out", "run"], empty, env)
    assert (empty / "run" / "metrics.json").is_file()
