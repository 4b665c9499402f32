"""Warm-up of the bench's forkserver, run once when the server imports this module.

:class:`usm_qp.bench.execute._LocalRuns` starts every run as a process forked from one
forkserver and names this module in ``set_forkserver_preload``, so the server imports
usm-qp once and then makes a few ticks of each kind of run (station keeping, the
configuration controller's stack, collision avoidance with each resolution). numba
loads (or compiles) a kernel on its first call, which costs a fresh process ~0.6 s; a
process forked from the warmed server inherits the loaded kernels, so neither that time
nor any compilation lands in a run's figures. The warm-up runs are ordinary bench jobs:
a failure is a row, never an exception, so a broken scenario cannot stop the server.
"""

from __future__ import annotations

from usm_qp.bench.jobs import WARMUP_S, run_job
from usm_qp.bench.plan import plan_scenario

WARMUP_SCENARIOS = ("station_keeping", "pf_waypoints_cc_on", "ca_single_tb")


def warm_up() -> None:
    """Run every planned combination of the warm-up scenarios on daqp for a few ticks."""
    for name in WARMUP_SCENARIOS:
        try:
            jobs = plan_scenario(name, backends=["daqp"], duration_s=WARMUP_S).jobs
        except Exception:  # best effort: the real runs report any problem
            continue
        for job in jobs:
            run_job(job)


warm_up()
