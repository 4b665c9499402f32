"""One bench run: a :class:`BenchJob` (a scenario bundle and the combination to run) and
:func:`run_job`, which runs it wherever it lands and returns its row.

A job carries everything its run reads (:class:`~usm_qp.bench.bundle.ScenarioBundle`),
so :func:`run_job` needs nothing of the client's: it writes the bundle into a temporary
folder of its own, loads the scenario from there with the job's overrides, runs it and
turns the result into a row (metrics, timings, a thinned base track for the comparison
figure). Every run executes in a process of its own (see :mod:`usm_qp.bench.execute`),
so its timings and ``peak_rss_mb`` are the run's, not those of a long-lived worker.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import socket
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from usm_qp.bench.bundle import ScenarioBundle
from usm_qp.checks import as_bool, as_choice, as_float, as_name, as_optional_float
from usm_qp.errors import ParameterError, UsmQpError
from usm_qp.scenarios import load_scenario, run_scenario
from usm_qp.scenarios.config import ALLOCATIONS, RESOLUTIONS
from usm_qp.scenarios.drawing import scene_drawing
from usm_qp.solvers import get_backend

TRACK_POINTS = 400  # samples of the base trajectory kept for the comparison figure
WARMUP_S = 0.05  # simulated seconds of an untimed warm-up run (5 control ticks at 100 Hz)
SCENARIO_METRICS = ("path_deviation_integral", "steady_state_deviation", "dock_error_m",
                    "min_distance", "min_distance_whole_body", "collisions", "goal_reached",
                    "time_to_goal", "position_error_max_m", "position_error_final_m",
                    "depth_drift_m", "final_roll_deg", "final_surge_speed_mps", "deadlocks",
                    "solver_fallbacks")
# what a row says about the run's timing and host: differs between equal runs
TIMING_KEYS = ("wall_s", "realtime_factor", "controller_us_median", "controller_us_p95",
               "controller_us_split", "peak_rss_mb", "host", "pid")


@dataclass(frozen=True)
class BenchJob:
    """One run: a scenario with a resolution, an allocation and a QP back-end.

    ``"-"`` leaves the scenario file's own choice (for what the run does not use:
    the resolution of a scenario without a task stack, the back-end of a run that
    solves no QP). ``sets`` are ``--set`` style overrides, ``method`` names a variant
    (Monte Carlo: ``srmtp_tasks``, ``hqp_caps``, ...), ``simulated_s`` the longest
    simulated time (the run's expected cost, for ordering and the ETA).
    """

    scenario: str
    resolution: str
    allocation: str
    backend: str
    bundle: ScenarioBundle = field(repr=False, compare=False)
    duration_s: float | None = None
    sets: tuple[str, ...] = ()
    method: str = ""
    simulated_s: float = field(default=1.0, compare=False)

    def __post_init__(self) -> None:
        as_name(self.scenario, "BenchJob: scenario")
        as_choice(self.resolution, "BenchJob: resolution", ("-", *RESOLUTIONS))
        as_choice(self.allocation, "BenchJob: allocation", ("-", *ALLOCATIONS))
        if as_name(self.backend, "BenchJob: backend") != "-":
            get_backend(self.backend)  # SolverNotFound, listing the installed ones
        as_optional_float(self.duration_s, "BenchJob: duration_s", gt=0.0)
        if isinstance(self.sets, str) or not isinstance(self.sets, list | tuple) \
                or not all(isinstance(item, str) for item in self.sets):
            raise ParameterError(f"BenchJob: sets must be a list of 'table.key=value' "
                                 f"strings, got {self.sets!r}")
        object.__setattr__(self, "sets", tuple(self.sets))
        if not isinstance(self.method, str):
            raise ParameterError(f"BenchJob: method must be a string, got {self.method!r}")
        as_float(self.simulated_s, "BenchJob: simulated_s", gt=0.0)

    @property
    def label(self) -> str:
        """``scenario resolution/back-end alloc=allocation`` (or the method's name)."""
        return (f"{self.scenario} {self.method or self.resolution}/{self.backend} "
                f"alloc={self.allocation}")

    def row(self) -> dict:
        """The row's identifying columns (no bundle); ``duration_cap_s`` is the longest
        the run may simulate (the ``--duration`` cap or the file's own duration)."""
        return {"scenario": self.scenario, "resolution": self.resolution,
                "allocation": self.allocation, "backend": self.backend,
                "duration_s": self.duration_s, "duration_cap_s": self.simulated_s,
                "sets": list(self.sets), "method": self.method}

    def overrides(self) -> dict:
        """Keyword overrides of :func:`~usm_qp.scenarios.load_scenario` for this job."""
        overrides: dict = {"duration_s": self.duration_s}
        if self.allocation != "-":
            overrides["allocation_method"] = self.allocation
        if self.backend != "-":
            overrides["allocation_solver"] = self.backend
            overrides["resolution_solver"] = self.backend
        if self.resolution != "-":
            overrides["resolution"] = self.resolution
        return overrides


def failed_row(job: BenchJob, why: str, wall_s: float = 0.0) -> dict:
    """The row of a run that did not finish: ``status`` says why."""
    return job.row() | {"status": f"failed: {why}", "wall_s": wall_s}


def _scenario_metrics(metrics: dict) -> dict:
    picked = {k: metrics[k] for k in SCENARIO_METRICS if k in metrics}
    if isinstance(picked.get("solver_fallbacks"), dict):  # keep the table readable
        picked["solver_fallbacks"] = picked["solver_fallbacks"].get("count", 0)
    return picked


@contextlib.contextmanager
def _quiet_stdout():
    """Silence file descriptor 1 (C-level prints of the back-ends) for a while."""
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "wb") as devnull:
        os.dup2(devnull.fileno(), 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _run(job: BenchJob):
    with tempfile.TemporaryDirectory(prefix="usm-qp-run-") as folder:
        path = job.bundle.materialize(folder)
        scenario = load_scenario(path, sets=(*job.sets, *job.bundle.path_sets),
                                 **job.overrides())
        with _quiet_stdout(), warnings.catch_warnings():  # back-ends' own chatter
            warnings.simplefilter("ignore")
            return run_scenario(scenario)


def run_job(job: BenchJob, warm_up: bool = False) -> dict:
    """Run one job in this process; a failed run becomes a row whose status says why.

    ``warm_up``: first make :data:`WARMUP_S` of the same run, untimed, so that loading
    (or compiling) the kernels it calls is not in its figures (for a fresh process; the
    local pool forks its runs from a server that has made that warm-up already).
    """
    if not isinstance(job, BenchJob):
        raise ParameterError(f"run_job: job must be a BenchJob (from plan()), got "
                             f"{type(job).__name__}")
    if as_bool(warm_up, "run_job: warm_up"):
        with contextlib.suppress(Exception):  # the timed run reports any problem
            _run(dataclasses.replace(job, duration_s=WARMUP_S))
    start = time.perf_counter()
    try:
        result = _run(job)
    except UsmQpError as e:
        return failed_row(job, str(e), time.perf_counter() - start)
    except Exception as e:  # a bug or a library fault must not sink the other rows
        return failed_row(job, f"{type(e).__name__}: {e}", time.perf_counter() - start)
    m = result.metrics
    timing = m["controller_time_us"]
    q = result.log.q
    keep = np.linspace(0, len(q) - 1, min(len(q), TRACK_POINTS)).astype(int)
    return job.row() | {
        "status": "ok",
        "wall_s": time.perf_counter() - start,
        "duration_s": m["duration_s"],
        "realtime_factor": m["realtime_factor"],
        "controller_us_median": timing["median"],
        "controller_us_p95": timing["p95"],
        "controller_us_split": timing["split"],
        "thrust_integral": m["thrust_integral"],
        "saturation_fraction": m["saturation_fraction"],
        "peak_rss_mb": m["peak_rss_mb"],
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "metrics": _scenario_metrics(m),
        "track": q[keep, :3].tolist(),
        "scene": scene_drawing(result.context),
    }
