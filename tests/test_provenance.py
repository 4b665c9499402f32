"""Provenance in metrics.json: the version is the package's, the commit is the
checkout's HEAD (and None outside a checkout), the dependency versions are the
installed ones, the CPU is the machine's, the command line is the one given."""

from __future__ import annotations

import json
import platform
import shlex
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

import usm_qp
from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario, run_scenario, write_outputs
from usm_qp.scenarios.provenance import DEPENDENCIES, cpu_model, git_checkout, provenance

CHECKOUT = Path(__file__).resolve().parents[1]
PACKAGE = Path(usm_qp.__file__).resolve().parent


def _git(*args: str, cwd: Path = CHECKOUT) -> str:
    return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True,
                          check=True).stdout.strip()


def _in_checkout() -> bool:
    if shutil.which("git") is None:
        return False
    try:
        return Path(_git("rev-parse", "--show-toplevel")).resolve() == CHECKOUT \
            and PACKAGE.parent == CHECKOUT
    except subprocess.CalledProcessError:
        return False


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> dict:
    scenario = load_scenario(TASKS_DIR / "drift.toml", sets=["duration_s=0.2"])
    out = tmp_path_factory.mktemp("prov") / "drift"
    write_outputs(run_scenario(scenario), out, command=["usm-qp", "run", "drift", "--set",
                                                         "duration_s=0.2"])
    return json.loads((out / "metrics.json").read_text())["provenance"]


def test_version_is_the_package_and_the_distribution(written):
    assert written["usm_qp_version"] == usm_qp.__version__
    assert written["distribution_version"] == metadata.version("usm-qp")


@pytest.mark.skipif(not _in_checkout(), reason="not run from a git checkout of usm-qp")
def test_commit_is_head_of_the_checkout(written):
    assert written["git_commit"] == _git("rev-parse", "HEAD")
    assert len(written["git_commit"]) == 40
    dirty = bool(_git("status", "--porcelain", "--untracked-files=no"))
    assert written["git_dirty"] is dirty


def test_no_commit_outside_a_checkout(tmp_path):
    """A package outside any repository, and one inside another repository (a wheel
    installed in a virtual environment inside some project), has no commit."""
    alone = tmp_path / "site-packages" / "usm_qp"
    shutil.copytree(PACKAGE, alone, ignore=shutil.ignore_patterns("__pycache__", "data"))
    assert git_checkout(alone) is None
    if shutil.which("git") is None:
        return
    other = tmp_path / "project"
    (other / "venv" / "site-packages").mkdir(parents=True)
    _git("init", "-q", cwd=other)
    (other / "README").write_text("another project")
    _git("-c", "user.name=t", "-c", "user.email=t@t", "add", "README", cwd=other)
    _git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "x", cwd=other)
    inside = other / "venv" / "site-packages" / "usm_qp"
    shutil.copytree(alone, inside)
    assert git_checkout(inside) is None
    top_level = other / "usm_qp"  # the same repository layout as a checkout of usm-qp
    shutil.copytree(alone, top_level)
    assert git_checkout(top_level)["commit"] == _git("rev-parse", "HEAD", cwd=other)


def test_dependencies_python_cpu_and_command(written):
    assert set(written["dependencies"]) >= {"pin", "coal", "mujoco", "qpsolvers", "proxsuite",
                                            "osqp", "daqp", "quadprog", "clarabel", "piqp",
                                            "numpy", "numba", "pydantic"}
    for name in DEPENDENCIES:
        assert written["dependencies"][name] == metadata.version(name), name
    assert written["python"] == platform.python_version()
    assert written["command"] == "usm-qp run drift --set duration_s=0.2"
    assert shlex.split(written["command"])[-1] == "duration_s=0.2"
    assert written["cpu"] == cpu_model() and written["cpu"]
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file() and "model name" in cpuinfo.read_text():
        first = next(line for line in cpuinfo.read_text().splitlines()
                     if line.startswith("model name"))
        assert written["cpu"] == first.split(":", 1)[1].strip()


def test_default_command_is_this_process_argv():
    assert provenance()["command"] == shlex.join(sys.argv)
    assert provenance("usm-qp run x")["command"] == "usm-qp run x"
