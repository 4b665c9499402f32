"""What produced a run: the usm-qp version and commit, the libraries, the machine, the
command line. :func:`provenance` is the ``provenance`` entry of ``metrics.json``
(docs/results.md lists its fields).
"""

from __future__ import annotations

import os
import platform
import shlex
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

import usm_qp

DISTRIBUTION = "usm-qp"
# distributions whose versions decide a run's numbers: kinematics, collision, simulation,
# the QP layer and every back-end, the numerics and the configuration
DEPENDENCIES = ("pin", "coal", "mujoco", "qpsolvers", "proxsuite", "osqp", "daqp",
                "quadprog", "clarabel", "piqp", "numpy", "scipy", "numba", "pydantic",
                "matplotlib")
_PACKAGE_DIR = Path(usm_qp.__file__).resolve().parent


def distribution_version(name: str) -> str | None:
    """The installed version of distribution ``name``, or None when it is not installed."""
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _git(folder: Path, *args: str) -> str | None:
    """``git -C folder ARGS`` output, or None (no git, not a repository, an error)."""
    try:
        done = subprocess.run(["git", "-C", str(folder), *args], capture_output=True,
                              text=True, timeout=10, env={**os.environ, "GIT_OPTIONAL_LOCKS": "0"})
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def git_checkout(package_dir: Path = _PACKAGE_DIR) -> dict | None:
    """``{"commit", "dirty"}`` of the git checkout that holds ``package_dir`` as its
    top-level ``usm_qp`` package (a working copy run in place or installed editable);
    None for an installed wheel, even one inside some other repository's folder."""
    top = _git(package_dir, "rev-parse", "--show-toplevel")
    if top is None or (Path(top) / package_dir.name).resolve() != package_dir.resolve():
        return None
    commit = _git(package_dir, "rev-parse", "HEAD")
    if commit is None:
        return None  # a repository without commits
    status = _git(package_dir, "status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def cpu_model() -> str:
    """The processor's model name (``/proc/cpuinfo`` on Linux, ``sysctl`` on macOS)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("model name", "Model", "Hardware", "cpu model") and value.strip():
                return value.strip()
    except OSError:
        pass
    if sys.platform == "darwin":
        try:
            return subprocess.run(["sysctl", "-n", "machdep.cpu.brand_string"],
                                  capture_output=True, text=True, timeout=5).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            pass
    return platform.processor() or platform.machine()


def command_line(command: str | list[str] | tuple[str, ...] | None = None) -> str:
    """``command`` as one shell-quoted line (None: this process's ``sys.argv``)."""
    if command is None:
        command = sys.argv
    return command if isinstance(command, str) else shlex.join(str(a) for a in command)


def provenance(command: str | list[str] | tuple[str, ...] | None = None) -> dict:
    """The ``provenance`` entry of ``metrics.json``: usm-qp's version (the package's
    ``__version__`` and the installed distribution's), the git commit when run from a
    checkout (None from a wheel), Python and the key dependencies' versions, the
    machine's CPU, the command line (``command``, default ``sys.argv``) and the time."""
    checkout = git_checkout()
    return {
        "usm_qp_version": usm_qp.__version__,
        "distribution_version": distribution_version(DISTRIBUTION),
        "git_commit": checkout["commit"] if checkout else None,
        "git_dirty": checkout["dirty"] if checkout else None,
        "python": platform.python_version(),
        "python_implementation": platform.python_implementation(),
        "dependencies": {name: distribution_version(name) for name in DEPENDENCIES},
        "platform": platform.platform(),
        "cpu": cpu_model(),
        "cpu_count": os.cpu_count(),
        "command": command_line(command),
        "written_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
