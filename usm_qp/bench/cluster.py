"""Bench runs on a Dask cluster (``usm-qp bench --dask ADDRESS``), docs/dask.md.

A worker needs only ``pip install usm-qp[dask]``: every job carries its scenario's files
(:mod:`usm_qp.bench.bundle`). Before submitting, the client compares its package
versions (:func:`package_versions`: Python, usm-qp and a digest of its files, the
libraries a run's figures depend on) with every worker's and refuses to start on any
difference; a worker that joins later checks the same in each task and fails that row.
Each run executes in a fresh ``python -m usm_qp.bench.child`` process on the worker
(:func:`run_in_subprocess`), so a row's timings and ``peak_rss_mb`` are the run's own
and a run that crashes its process fails only its own row.
"""

from __future__ import annotations

import asyncio
import hashlib
import pickle
import signal
import subprocess
import sys
import tempfile
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

from usm_qp.bench.jobs import BenchJob, failed_row
from usm_qp.errors import ClusterError

KEY_PACKAGES = ("usm-qp", "numpy", "scipy", "pin", "coal", "mujoco", "numba", "pydantic",
                "qpsolvers", "proxsuite", "osqp", "daqp", "quadprog", "clarabel", "piqp",
                "distributed", "cloudpickle")
CONNECT_TIMEOUT_S = 10.0  # to reach the scheduler, and for a first worker to be there


def _files_digest() -> str:
    """SHA-256 (12 hex digits) of usm-qp's source and data files: two installs of the
    same version number but different code (editable checkouts) differ here."""
    package = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*")):
        if path.suffix in (".py", ".xml", ".toml") and "__pycache__" not in path.parts:
            digest.update(path.relative_to(package).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def package_versions() -> dict[str, str]:
    """Versions that must agree between the client and the workers."""
    versions = {"python": ".".join(map(str, sys.version_info[:2])),
                "usm-qp files": _files_digest()}
    for name in KEY_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def version_difference(mine: dict[str, str], theirs: dict[str, str]) -> str | None:
    """``"usm-qp 0.2.0 (client 0.1.0)"`` for the first package that differs, else None."""
    for name, version in mine.items():
        if theirs.get(name) != version:
            return f"{name} {theirs.get(name, 'unknown')} (client {version})"
    return None


def check_versions(address: str, mine: dict[str, str], workers: dict[str, dict]) -> None:
    """ClusterError naming the first worker and package whose version differs."""
    for worker, theirs in workers.items():
        difference = version_difference(mine, theirs)
        if difference:
            raise ClusterError(f"--dask {address}: worker {worker} has {difference}; install "
                               "the same versions on every worker")


def _death(returncode: int) -> str:
    if returncode < 0:
        try:
            return f"killed by {signal.Signals(-returncode).name}"
        except ValueError:
            return f"killed by signal {-returncode}"
    return f"exit status {returncode}"


def run_in_subprocess(job: BenchJob, versions: dict[str, str] | None = None) -> dict:
    """Run ``job`` in a fresh Python process here and return its row (on a worker)."""
    if versions is not None:
        difference = version_difference(versions, package_versions())
        if difference:
            return failed_row(job, f"this worker has {difference}")
    with tempfile.TemporaryDirectory(prefix="usm-qp-job-") as folder:
        job_path, row_path = Path(folder) / "job.pickle", Path(folder) / "row.pickle"
        job_path.write_bytes(pickle.dumps(job))
        done = subprocess.run([sys.executable, "-m", "usm_qp.bench.child", str(job_path),
                               str(row_path)], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True, check=False)
        if done.returncode == 0 and row_path.is_file():
            return pickle.loads(row_path.read_bytes())
    last = (done.stderr.strip().splitlines() or [""])[-1][:200]
    return failed_row(job, f"the run's process died ({_death(done.returncode)})"
                      + (f": {last}" if last else ""))


def _connect(address: str):
    try:
        from distributed import Client
    except ImportError as e:
        raise ClusterError("--dask needs the dask extra: pip install 'usm-qp[dask]'") from e
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as e:
        raise ClusterError(f"--dask {address}: cannot reach the scheduler "
                           f"({type(e).__name__}: {e})") from None
    try:
        client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as e:
        client.close()
        raise ClusterError(f"--dask {address}: no worker joined within "
                           f"{CONNECT_TIMEOUT_S:.0f} s") from e
    return client


def _outcome(future, job: BenchJob) -> dict:
    """The row of a finished future, or a failed row saying why it has none."""
    try:
        return future.result()
    except (Exception, asyncio.CancelledError) as e:  # KilledWorker: its worker died
        return failed_row(job, f"worker died ({type(e).__name__}: {str(e)[:160]})")


def run_on_dask(jobs: list[BenchJob], order: list[int], address: str,
                finished: Callable[[int, dict], None]) -> None:
    """Submit ``jobs`` (in ``order``) to the cluster at ``address``; ``finished(i, row)``
    for each as it arrives."""
    from distributed import as_completed

    client = _connect(address)
    with client:
        mine = package_versions()
        check_versions(address, mine, client.run(package_versions))
        futures = client.map(run_in_subprocess, [jobs[i] for i in order], versions=mine,
                             pure=False)
        index = {f.key: i for f, i in zip(futures, order, strict=True)}
        for future in as_completed(futures):
            i = index[future.key]
            finished(i, _outcome(future, jobs[i]))
