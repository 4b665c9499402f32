"""``usm-qp bench``: scenarios x resolutions x allocations x QP back-ends, side by side.

:func:`plan` lists the runs that can differ (:mod:`usm_qp.bench.plan` says which are
left out, and why), each a :class:`BenchJob` that carries its scenario's files
(:mod:`usm_qp.bench.bundle`); :func:`run_bench` runs them in fresh processes, locally or
on a Dask cluster (:mod:`usm_qp.bench.cluster`), one row per run; :func:`write_bench`
writes ``bench.json``, ``bench.md`` and one ``comparison_<scenario>.png`` per scenario.
:func:`plan_monte_carlo` sweeps seeded obstacle worlds (:mod:`usm_qp.bench.monte_carlo`).
"""

from usm_qp.bench.bundle import ScenarioBundle, bundle_scenario
from usm_qp.bench.execute import run_bench
from usm_qp.bench.jobs import BenchJob, run_job
from usm_qp.bench.monte_carlo import (
    MONTE_CARLO_METHODS,
    MonteCarloPlan,
    monte_carlo_summary,
    plan_monte_carlo,
    write_monte_carlo,
)
from usm_qp.bench.plan import (
    QUICK,
    PlannedScenario,
    ScenarioUse,
    plan,
    plan_markdown,
    plan_scenario,
    plan_scenarios,
    scenario_use,
)
from usm_qp.bench.report import bench_markdown, write_bench

__all__ = ["MONTE_CARLO_METHODS", "QUICK", "BenchJob", "MonteCarloPlan", "PlannedScenario",
           "ScenarioBundle", "ScenarioUse", "bench_markdown", "bundle_scenario",
           "monte_carlo_summary", "plan", "plan_markdown", "plan_monte_carlo",
           "plan_scenario", "plan_scenarios", "run_bench", "run_job", "scenario_use",
           "write_bench", "write_monte_carlo"]
