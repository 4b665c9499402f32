"""Monte Carlo over seeded cluttered worlds: ``usm-qp bench --monte-carlo N``.

N worlds from :func:`usm_qp.scenarios.worlds.obstacle_field` (seeds S .. S+N-1), each run
by every method of :data:`MONTE_CARLO_METHODS` on a collision-avoidance scenario
(``ca_monte_carlo`` unless another is given); the summary per method: success rate,
collisions, minimum distances, time to goal, deadlocks. Each job carries its world's
MJCF text (and the robot it includes), so the worlds written while planning can be
deleted before the runs start, wherever they run.
"""

from __future__ import annotations

import json
import tempfile
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from usm_qp.bench.bundle import bundle_scenario
from usm_qp.bench.jobs import BenchJob
from usm_qp.bench.report import fmt_cell, write_bench
from usm_qp.checks import as_int, as_optional_float
from usm_qp.errors import ParameterError
from usm_qp.scenarios import load_scenario
from usm_qp.scenarios.catalog import find_scenario

# method -> (resolution, --set overrides)
MONTE_CARLO_METHODS = {
    "srmtp_tasks": ("srmtp", ()),
    "hqp_caps": ("hqp", ("avoidance.whole_body=false",)),
    "hqp_whole_body": ("hqp", ("avoidance.whole_body=true",)),
}


@dataclass(frozen=True)
class MonteCarloPlan:
    """The jobs of a sweep and the worlds' MJCF texts by file name (``field_S.xml``)."""

    jobs: list[BenchJob]
    worlds: dict[str, str]


def _methods(methods) -> list:
    """The method names of ``methods``: one name, an iterable of names, or None (all)."""
    if methods is None:
        return list(MONTE_CARLO_METHODS)
    if isinstance(methods, str):
        return [methods]
    try:
        return list(methods)
    except TypeError:
        raise ParameterError(f"plan_monte_carlo: methods must be a method name or a list of "
                             f"them, got {methods!r}") from None


def plan_monte_carlo(n: int, seed: int = 0, methods: Iterable[str] | None = None,
                     scenario: str | Path = "ca_monte_carlo",
                     duration_s: float | None = None) -> MonteCarloPlan:
    """N seeded worlds x the Monte-Carlo methods, on ``scenario`` (name or file)."""
    from usm_qp.scenarios.worlds import obstacle_field

    n = as_int(n, "plan_monte_carlo: n (worlds)", ge=1)
    seed = as_int(seed, "plan_monte_carlo: seed", ge=0)
    duration_s = as_optional_float(duration_s, "plan_monte_carlo: duration_s", gt=0.0)
    methods = _methods(methods)
    unknown = [m for m in methods if m not in MONTE_CARLO_METHODS]
    if unknown:
        raise ParameterError(f"plan_monte_carlo: method {unknown[0]!r} is not one of "
                             f"{', '.join(MONTE_CARLO_METHODS)}")
    path = find_scenario(scenario)
    jobs, worlds = [], {}
    with tempfile.TemporaryDirectory(prefix="usm-qp-worlds-") as folder:
        for s in range(seed, seed + n):
            name = f"field_{s}.xml"
            worlds[name] = obstacle_field(s)
            world = Path(folder) / name
            world.write_text(worlds[name])
            base = load_scenario(path, sets=(f"avoidance.scene={json.dumps(str(world))}",))
            bundle = bundle_scenario(base)  # reads the world: the folder may go
            for method in methods:
                resolution, sets = MONTE_CARLO_METHODS[method]
                jobs.append(BenchJob(base.name, resolution, "qp", "daqp", bundle, duration_s,
                                     (f'avoidance.scene="worlds/{name}"', *sets), method,
                                     simulated_s=duration_s or base.duration_s))
    return MonteCarloPlan(jobs, worlds)


def monte_carlo_summary(rows: list[dict]) -> dict[str, dict]:
    """Per method: runs, success rate, collisions, minimum distances, time to goal."""
    if not isinstance(rows, list | tuple) or not all(
            isinstance(r, dict) and "method" in r and "status" in r for r in rows):
        raise ParameterError("monte_carlo_summary: rows must be run_bench's rows (dicts with "
                             f"'method' and 'status'), got {rows!r:.80}")
    summary = {}
    for method in dict.fromkeys(r["method"] for r in rows):
        mine = [r for r in rows if r["method"] == method]
        m = [r["metrics"] for r in mine if r["status"] == "ok"]
        reached = [x for x in m if x.get("goal_reached")]
        times = [x["time_to_goal"] for x in reached]
        summary[method] = {
            "runs": len(mine),
            "failed_runs": sum(r["status"] != "ok" for r in mine),
            "goal_rate": len(reached) / max(len(mine), 1),
            "runs_with_collisions": sum(x.get("collisions", 0) > 0 for x in m),
            "collision_events": sum(x.get("collisions", 0) for x in m),
            "min_distance_cap": min((x["min_distance"] for x in m), default=None),
            "min_distance_whole_body": min((x["min_distance_whole_body"] for x in m),
                                           default=None),
            "median_time_to_goal_s": float(np.median(times)) if times else None,
            "deadlocks": sum(x.get("deadlocks", 0) or 0 for x in m),
        }
    return summary


def monte_carlo_markdown(summary: dict[str, dict], command: str) -> str:
    """The summary as a Markdown table, one row per method."""
    head = ["method", "runs", "goals reached", "runs with collisions", "contact events",
            "min CAP distance [m]", "min module distance [m]", "median time to goal [s]",
            "deadlocks", "failed runs"]
    lines = [f"Generated by `{command}` on {time.strftime('%Y-%m-%d')}; worlds by "
             "`usm_qp.scenarios.worlds.obstacle_field`.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for method, s in summary.items():
        lines.append("| " + " | ".join([
            method, str(s["runs"]), f"{100 * s['goal_rate']:.0f} %",
            str(s["runs_with_collisions"]), str(s["collision_events"]),
            fmt_cell(s["min_distance_cap"]), fmt_cell(s["min_distance_whole_body"]),
            fmt_cell(s["median_time_to_goal_s"]), str(s["deadlocks"]), str(s["failed_runs"]),
        ]) + " |")
    return "\n".join(lines) + "\n"


def write_monte_carlo(rows: list[dict], out: Path, command: str,
                      worlds: dict[str, str]) -> list[Path]:
    """bench.json/.md, monte_carlo.json/.md and worlds/ into ``out``, atomically."""
    if not isinstance(worlds, dict) or not all(
            isinstance(k, str) and Path(k).name == k and isinstance(v, str)
            for k, v in worlds.items()):
        raise ParameterError(f"write_monte_carlo: worlds must map file names to MJCF texts "
                             f"(MonteCarloPlan.worlds), got {worlds!r:.80}")
    summary = monte_carlo_summary(rows)
    extra = {"monte_carlo.json": json.dumps(summary, indent=1) + "\n",
             "monte_carlo.md": monte_carlo_markdown(summary, command),
             **{f"worlds/{name}": text for name, text in worlds.items()}}
    return write_bench(rows, out, command, extra=extra, figures=False)
