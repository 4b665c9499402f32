"""How long a bench will take, from the rows of an earlier one (``usm-qp bench --plan
--estimate-from BENCH_JSON``).

A run costs a fixed part (process start, loading the scenario, the warm-up, the
metrics: its row's ``wall_s`` less its loop) plus its simulated seconds at the loop's
speed (its row's ``realtime_factor``). :func:`estimate_bench` takes both from the
earlier row of the same scenario, resolution, allocation and back-end (a short
``--duration 10`` sweep covers every combination), and each job's simulated seconds
from the plan: its file's ``duration_s`` (or the ``--duration`` cap), unless an earlier
row of that scenario shows that its runs end sooner (a goal reached, a path's end).
Where a scenario also has full-length rows, its short rows' costs are scaled by how much
longer those took than their short twins predict (the metrics computed after the loop
grow with a run's length). The wall time is then that of the local pool, which starts
the longest runs (by simulated time) first on ``workers`` processes.
"""

from __future__ import annotations

import heapq
import json
import math
import statistics
from dataclasses import dataclass
from pathlib import Path

from usm_qp.bench.jobs import BenchJob
from usm_qp.checks import as_int
from usm_qp.errors import ParameterError, ResultsError


def _key(item) -> tuple[str, str, str, str]:
    get = item.get if isinstance(item, dict) else lambda k: getattr(item, k)
    return get("scenario"), get("resolution"), get("allocation"), get("backend")


@dataclass(frozen=True)
class RunCost:
    """One earlier run's cost model: ``fixed_s`` [s] per run and ``rtf`` (simulated
    seconds per second of loop)."""

    fixed_s: float
    rtf: float

    def seconds(self, simulated_s: float) -> float:
        """The wall time [s] of a run of ``simulated_s`` simulated seconds."""
        return self.fixed_s + simulated_s / self.rtf


@dataclass(frozen=True)
class BenchEstimate:
    """``wall_s``: the bench's estimated wall time [s] with ``workers`` processes;
    ``run_s``: the runs' time added up [s]; ``runs``, and ``unmatched``: how many had no
    earlier row of their own (estimated from the median cost of the others)."""

    wall_s: float
    run_s: float
    runs: int
    workers: int
    unmatched: int

    def line(self) -> str:
        """One line for the terminal."""
        guessed = f"; {self.unmatched} without an earlier row of their own" \
            if self.unmatched else ""
        return (f"estimated wall time: {self.wall_s / 60:.1f} min with {self.workers} "
                f"workers ({self.runs} runs, {self.run_s / 60:.1f} min of run time{guessed})")


def _cost(row: dict) -> RunCost | None:
    rtf, wall, simulated = (row.get(k) for k in ("realtime_factor", "wall_s", "duration_s"))
    if row.get("status") != "ok" or not all(
            isinstance(v, int | float) and math.isfinite(v) and v > 0
            for v in (rtf, wall, simulated)):
        return None
    return RunCost(max(wall - simulated / rtf, 0.0), float(rtf))


def _calibration(rows: list[dict], short: dict, planned: dict[str, float]) -> dict[str, float]:
    """Per scenario, how much longer its full-length runs took than their short twins
    predict (median ratio): the metrics after the loop and a loop that slows down later
    in a run grow with its length, which a short sweep does not show."""
    ratios: dict[str, list[float]] = {}
    for row in rows:
        cost, full = short.get(_key(row)), planned.get(row.get("scenario"))
        if cost is not None and full and row.get("duration_cap_s") == full \
                and _cost(row) is not None:
            ratios.setdefault(row["scenario"], []).append(
                row["wall_s"] / cost.seconds(row["duration_s"]))
    return {name: statistics.median(r) for name, r in ratios.items()}


def _ends(rows: list[dict]) -> dict[str, float]:
    """Per scenario, the longest run that ended before its cap (its goal, its path's end)."""
    ends: dict[str, float] = {}
    for row in rows:
        cap = row.get("duration_cap_s")
        if row.get("status") == "ok" and cap and row["duration_s"] < cap - 1e-6:
            ends[row["scenario"]] = max(ends.get(row["scenario"], 0.0), row["duration_s"])
    return ends


def pool_wall(seconds: list[float], workers: int) -> float:
    """The wall time [s] of runs of ``seconds`` [s], started in that order on ``workers``
    processes, each run on the first process that is free."""
    workers = as_int(workers, "pool_wall: workers", ge=1)
    free = [0.0] * workers
    for s in seconds:
        heapq.heappush(free, heapq.heappop(free) + s)
    return max(free)


def estimate_bench(jobs: list[BenchJob], rows: list[dict], workers: int) -> BenchEstimate:
    """The estimated wall time of ``jobs`` on ``workers`` local processes, from the
    ``rows`` of an earlier bench (module docstring)."""
    if not isinstance(jobs, list | tuple) or not all(isinstance(j, BenchJob) for j in jobs):
        raise ParameterError("estimate_bench: jobs must be a list of BenchJob (from plan())")
    if not isinstance(rows, list | tuple) or not all(isinstance(r, dict) for r in rows):
        raise ParameterError("estimate_bench: rows must be a list of bench rows (dicts)")
    workers = as_int(workers, "estimate_bench: workers", ge=1)
    planned = {j.scenario: j.simulated_s for j in jobs}
    costs = {_key(r): c for r in rows if (c := _cost(r)) is not None}
    if not costs:
        raise ParameterError("estimate_bench: no finished run among the earlier rows")
    short = {_key(r): c for r in rows if (c := _cost(r)) is not None
             and r.get("duration_cap_s", math.inf) < planned.get(r["scenario"], 0.0)}
    costs |= short  # a short run's cost, scaled by its scenario's full-length runs
    factor = _calibration(rows, short, planned)
    typical = RunCost(statistics.median(c.fixed_s for c in costs.values()),
                      statistics.median(c.rtf for c in costs.values()))
    ends = _ends(rows)
    seconds, unmatched = [], 0
    for job in sorted(jobs, key=lambda j: -j.simulated_s):  # the pool's order
        cost = costs.get(_key(job))
        unmatched += cost is None
        simulated = min(job.simulated_s, ends.get(job.scenario, math.inf))
        scale = factor.get(job.scenario, 1.0) if _key(job) in short else 1.0
        seconds.append(scale * (cost or typical).seconds(simulated))
    return BenchEstimate(pool_wall(seconds, workers), sum(seconds), len(jobs), workers,
                         unmatched)


def read_rows(path: str | Path) -> list[dict]:
    """The rows of a ``bench.json`` (or of a ``.partial.jsonl`` journal)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ResultsError(f"--estimate-from: cannot read {path}: {e.strerror}") from None
    try:
        if path.suffix == ".jsonl":
            return [json.loads(line) for line in text.splitlines() if line.strip()]
        rows = json.loads(text)["rows"]
    except (ValueError, KeyError, TypeError):
        raise ResultsError(f"--estimate-from: {path} is not a bench.json or a bench "
                           "journal (.partial.jsonl)") from None
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise ResultsError(f"--estimate-from: {path} has no list of rows")
    return rows
