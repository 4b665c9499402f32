"""Running a bench's jobs: a local pool of processes, or a Dask cluster.

Locally, ``workers`` threads each start one fresh process per run, forked by
multiprocessing's forkserver (which has imported usm-qp and loaded its compiled kernels
once, :mod:`usm_qp.bench.forkserver_warmup`), so every row's timings and peak memory are
its own, and a run that crashes its process fails only its own row. On a
Dask cluster see :mod:`usm_qp.bench.cluster`. Either way the longest runs (by simulated
time) start first, rows come back in job order, and each finished row is appended at
once to the ``journal`` (JSON lines), so an interrupted bench loses nothing finished.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import threading
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

from usm_qp.bench.jobs import BenchJob, failed_row, run_job
from usm_qp.bench.progress import Progress
from usm_qp.checks import as_int
from usm_qp.errors import ClusterError, ParameterError


def _child(job: BenchJob, writer) -> None:
    writer.send(run_job(job))
    writer.close()


# what the forkserver imports before it forks any run (its warm-up loads the kernels)
PRELOAD = ("usm_qp.bench.forkserver_warmup",)


class _LocalRuns:
    """Start each job in a new process of multiprocessing's forkserver (usm-qp imported
    once in the server) and keep track of the live ones, so that an interrupted bench
    ends them instead of waiting for them."""

    def __init__(self):
        self.context = multiprocessing.get_context("forkserver")
        self.context.set_forkserver_preload(list(PRELOAD))
        self.live: set = set()
        self.lock = threading.Lock()
        self.stopping = False

    def run(self, job: BenchJob) -> dict:
        """Run ``job`` in a new process; a failed row if that process dies."""
        reader, writer = self.context.Pipe(duplex=False)
        process = self.context.Process(target=_child, args=(job, writer), daemon=True)
        with self.lock:
            if self.stopping:
                return failed_row(job, "not run (the bench was interrupted)")
            process.start()
            self.live.add(process)
        writer.close()
        try:
            return reader.recv()
        except EOFError:
            process.join()
            return failed_row(job, f"the run's process died (exit code {process.exitcode})")
        finally:
            reader.close()
            process.join()
            with self.lock:
                self.live.discard(process)

    def stop(self) -> None:
        """Start nothing more and end the runs in flight."""
        with self.lock:
            self.stopping = True
            for process in self.live:
                process.terminate()


def _run_local(jobs: list[BenchJob], order: list[int], workers: int,
               finished: Callable[[int, dict], None]) -> None:
    runs = _LocalRuns()
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(runs.run, jobs[i]): i for i in order}
        try:
            for future in as_completed(futures):
                finished(futures[future], future.result())
        except BaseException:  # KeyboardInterrupt: end the runs, keep what is finished
            runs.stop()
            pool.shutdown(wait=True, cancel_futures=True)
            raise


@contextlib.contextmanager
def _journal(path: Path | None):
    """Append each row (without its track) as one JSON line to ``path``, flushed."""
    if path is None:
        yield lambda row: None
        return
    with open(path, "w") as stream:
        def write(row: dict) -> None:
            stream.write(json.dumps({k: v for k, v in row.items() if k != "track"}) + "\n")
            stream.flush()
        yield write


def run_bench(jobs: Iterable[BenchJob], workers: int = 1, dask: str | None = None,
              stream=None, journal: str | Path | None = None) -> list[dict]:
    """Run every job (``workers`` local processes at a time, or on the Dask cluster at
    ``dask``) and return the rows in job order; failed runs are rows that say why.

    Progress goes to ``stream`` (stderr); ``journal`` receives each row as it finishes.
    """
    if isinstance(jobs, BenchJob | str | bytes) or not isinstance(jobs, Iterable):
        raise ParameterError(f"run_bench: jobs must be a list of BenchJob (from plan()), got "
                             f"{type(jobs).__name__}")
    jobs = list(jobs)
    workers = as_int(workers, "run_bench: workers", ge=1)
    if not jobs:
        raise ParameterError("run_bench: jobs is empty (no run to make)")
    if dask is not None and not str(dask).strip():
        raise ClusterError("--dask: empty scheduler address (expected tcp://HOST:PORT)")
    if not all(isinstance(j, BenchJob) for j in jobs):
        raise ParameterError("run_bench: jobs must be BenchJob objects (from plan())")
    order = sorted(range(len(jobs)), key=lambda i: -jobs[i].simulated_s)
    rows: list[dict | None] = [None] * len(jobs)
    progress = Progress(jobs, stream)
    with _journal(None if journal is None else Path(journal)) as record:
        def finished(i: int, row: dict) -> None:
            rows[i] = row
            record(row)
            progress.update(jobs[i], row)

        try:
            if dask is not None:
                from usm_qp.bench.cluster import run_on_dask

                run_on_dask(jobs, order, dask, finished)
            else:
                _run_local(jobs, order, workers, finished)
        finally:
            progress.close()
    return rows
