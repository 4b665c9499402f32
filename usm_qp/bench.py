"""``usm-qp bench``: scenarios x resolutions x allocations x QP back-ends, side by side.

Every combination is one run of :func:`usm_qp.scenarios.run_scenario` in its own worker
process (a local pool of ``--workers`` processes, one run per process so that each row's
peak memory is its own; or a Dask cluster with ``--dask ADDRESS``). Rows go to
``bench.json`` and ``bench.md``; ``comparison_<scenario>.png`` overlays the resolutions'
trajectories per scenario.

Combinations per task-stack scenario, for every installed back-end b: SRMTP with the
damped-pseudoinverse allocation (no QP at all) and with the QP allocation on b; the HQP
on b and the weighted single QP on b, each with both allocations (the QP allocation then
also on b). Station keeping has no task stack: allocation x back-end only.
``--quick`` shortens the runs (``QUICK``) and keeps every back-end for the HQP but only
daqp (or the first) for SRMTP's allocation and the weighted QP, so the table takes a few
minutes.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
import warnings
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from usm_qp.errors import UsmQpError
from usm_qp.paths import TASKS_DIR
from usm_qp.solvers import available_solvers

# scenario file -> simulated duration [s] for --quick (None: the file's own)
QUICK = {"ca_single_tb": 30.0, "pf_waypoints_cc_on": 60.0, "station_keeping": 20.0}
FULL = ("pf_waypoints_cc_off", "pf_waypoints_cc_on", "pf_spiral_a", "pf_spiral_b",
        "pf_spiral_3d", "ca_single_ta", "ca_single_tb", "ca_gain_low", "ca_gain_high",
        "ca_arbitrary", "ca_course", "station_keeping")
TRACK_POINTS = 400  # samples of the base trajectory kept for the comparison figure


@dataclass(frozen=True)
class BenchJob:
    """One run: a scenario file with a resolution, an allocation and a QP back-end."""

    scenario: str  # file stem in tasks/
    resolution: str  # srmtp, hqp, weighted, or "-" (no task stack)
    allocation: str  # pinv or qp
    backend: str  # QP back-end used by the resolution and/or allocation, or "-"
    duration_s: float | None = None  # override of the file's duration
    sets: tuple[str, ...] = ()  # --set style overrides (Monte-Carlo worlds and methods)
    method: str = ""  # a name for the variant (Monte Carlo: srmtp_tasks, hqp_caps, ...)

    @property
    def label(self) -> str:
        return (f"{self.scenario} {self.method or self.resolution}/{self.backend} "
                f"alloc={self.allocation}")


def _has_stack(scenario: str) -> bool:
    return scenario.startswith(("pf_", "ca_"))


def plan(quick: bool, scenarios: Iterable[str] | None = None,
         backends: Iterable[str] | None = None, resolutions: Iterable[str] | None = None,
         allocations: Iterable[str] | None = None) -> list[BenchJob]:
    """Every combination to run (see the module docstring), optionally filtered."""
    jobs = _combinations(quick, scenarios, backends)
    for value, attr in ((resolutions, "resolution"), (allocations, "allocation")):
        if value:
            keep = set(value)
            jobs = [j for j in jobs if getattr(j, attr) in keep or getattr(j, attr) == "-"]
    if not jobs:
        raise UsmQpError("bench: the filters leave no run")
    return jobs


def _combinations(quick: bool, scenarios, backends) -> list[BenchJob]:
    names = list(scenarios) if scenarios else list(QUICK if quick else FULL)
    backends = list(backends) if backends else available_solvers()
    jobs = []
    for name in names:
        if not (TASKS_DIR / f"{name}.toml").is_file():
            raise UsmQpError(f"unknown scenario {name!r}: no tasks/{name}.toml")
        duration = QUICK.get(name) if quick else None
        if not _has_stack(name):
            jobs.append(BenchJob(name, "-", "pinv", "-", duration))
            jobs += [BenchJob(name, "-", "qp", b, duration) for b in backends]
            continue
        # --quick: every back-end for the HQP, the first one only for the others
        others = ([b for b in backends if b == "daqp"] or backends[:1]) if quick else backends
        jobs.append(BenchJob(name, "srmtp", "pinv", "-", duration))
        jobs += [BenchJob(name, "srmtp", "qp", b, duration) for b in others]
        for resolution, names in (("hqp", backends), ("weighted", others)):
            for b in names:
                jobs += [BenchJob(name, resolution, a, b, duration) for a in ("pinv", "qp")]
    return jobs


def _scenario_metrics(metrics: dict) -> dict:
    keys = ("path_deviation_integral", "steady_state_deviation", "dock_error_m",
            "min_distance", "min_distance_whole_body", "collisions", "goal_reached",
            "time_to_goal", "position_error_max_m", "deadlocks", "solver_fallbacks")
    picked = {k: metrics[k] for k in keys if k in metrics}
    if isinstance(picked.get("solver_fallbacks"), dict):  # keep the table readable
        picked["solver_fallbacks"] = picked["solver_fallbacks"].get("count", 0)
    return picked


@contextlib.contextmanager
def _quiet_stdout():
    """Silence file descriptor 1 (C-level prints) of this worker process for a while."""
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "wb") as devnull:
        os.dup2(devnull.fileno(), 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def run_job(job: BenchJob) -> dict:
    """Run one combination; a failed run becomes a row whose status says why."""
    from usm_qp.scenarios import load_scenario, run_scenario

    row = asdict(job)
    start = time.perf_counter()
    overrides = {"allocation_method": job.allocation, "duration_s": job.duration_s}
    if job.backend != "-":
        overrides["allocation_solver"] = job.backend
        overrides["resolution_solver"] = job.backend
    if job.resolution != "-":
        overrides["resolution"] = job.resolution
    try:
        scenario = load_scenario(TASKS_DIR / f"{job.scenario}.toml", sets=job.sets,
                                 **overrides)
        with _quiet_stdout(), warnings.catch_warnings():  # back-ends' own chatter
            warnings.simplefilter("ignore")
            result = run_scenario(scenario)
    except UsmQpError as e:
        return row | {"status": f"failed: {e}", "wall_s": time.perf_counter() - start}
    except Exception as e:  # a bug or a library fault must not sink the other rows
        return row | {"status": f"failed: {type(e).__name__}: {e}",
                      "wall_s": time.perf_counter() - start}
    m = result.metrics
    timing = m["controller_time_us"]
    q = result.log.q
    keep = np.linspace(0, len(q) - 1, min(len(q), TRACK_POINTS)).astype(int)
    return row | {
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
        "metrics": _scenario_metrics(m),
        "track": q[keep, :3].tolist(),
    }


class Progress:
    """A progress bar on a terminal, plain lines otherwise."""

    def __init__(self, total: int, stream=None):
        self.total, self.done, self.stream = total, 0, stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.start = time.perf_counter()

    def update(self, row: dict) -> None:
        self.done += 1
        elapsed = time.perf_counter() - self.start
        if self.tty:
            width = 30
            filled = int(width * self.done / self.total)
            self.stream.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done}/"
                              f"{self.total} {elapsed:5.0f} s  {row['scenario'][:24]:24s}")
            if self.done == self.total:
                self.stream.write("\n")
        else:
            label = BenchJob(**{k: row[k] for k in ("scenario", "resolution", "allocation",
                                                    "backend", "duration_s", "method")}).label
            self.stream.write(f"[{self.done}/{self.total}] {label}: {row['status'][:80]} "
                              f"({row['wall_s']:.1f} s)\n")
        self.stream.flush()


def _result_or_failure(future, job: BenchJob) -> dict:
    """The row of a finished future, or a failed row when its worker died."""
    try:
        return future.result()
    except Exception as e:  # e.g. BrokenProcessPool: the worker crashed
        return asdict(job) | {"status": f"failed: worker died ({type(e).__name__}: {e})",
                              "wall_s": 0.0}


def _run_pool(jobs: list[BenchJob], workers: int, on_row: Callable[[dict], None]) -> list:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(["usm_qp.scenarios"])
    rows = [None] * len(jobs)
    with ProcessPoolExecutor(max_workers=workers, mp_context=context,
                             max_tasks_per_child=1) as pool:
        futures = {pool.submit(run_job, job): i for i, job in enumerate(jobs)}
        for future in as_completed(futures):
            rows[futures[future]] = _result_or_failure(future, jobs[futures[future]])
            on_row(rows[futures[future]])
    return rows


def _run_dask(jobs: list[BenchJob], address: str, on_row: Callable[[dict], None]) -> list:
    try:
        from dask.distributed import Client, as_completed
    except ImportError as e:
        raise UsmQpError("--dask needs the dask extra: pip install 'usm-qp[dask]'") from e
    try:
        client = Client(address, timeout=10)
    except OSError as e:
        raise UsmQpError(f"--dask {address}: cannot reach the scheduler ({e})") from e
    with client:
        futures = client.map(run_job, jobs, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        rows = [None] * len(jobs)
        for future in as_completed(futures):
            rows[index[future.key]] = _result_or_failure(future, jobs[index[future.key]])
            on_row(rows[index[future.key]])
    return rows


def run_bench(jobs: list[BenchJob], workers: int = 1, dask: str | None = None,
              stream=None) -> list[dict]:
    """Run every job (local pool or Dask) and return the rows in job order."""
    if workers < 1:
        raise UsmQpError(f"--workers must be >= 1, got {workers}")
    progress = Progress(len(jobs), stream)
    if dask:
        return _run_dask(jobs, dask, progress.update)
    return _run_pool(jobs, workers, progress.update)


def fmt_cell(value) -> str:
    """One table cell: - for None, yes/no for booleans, 3 significant digits for floats."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def bench_markdown(rows: list[dict], command: str) -> str:
    """The Markdown table of a bench run (one row per run)."""
    keys = sorted({k for r in rows if r["status"] == "ok" for k in r["metrics"]})
    head = ["scenario", "resolution", "back-end", "allocation", *keys, "thrust [N s]",
            "ctrl median [us]", "p95 [us]", "kin/col/solve/alloc [us]", "RTF", "peak MB",
            "status"]
    lines = [f"Generated by `{command}` on {time.strftime('%Y-%m-%d')} "
             f"({os.cpu_count()} cores, shared machine: timings are indicative).", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        if r["status"] != "ok":
            cells = [r["scenario"], r["resolution"], r["backend"], r["allocation"],
                     *["-"] * (len(head) - 5), r["status"].replace("|", "/")[:120]]
        else:
            split = "/".join(f"{r['controller_us_split'][p]:.0f}"
                             for p in ("kinematics", "collision", "solve", "allocation"))
            cells = [r["scenario"], r["resolution"], r["backend"], r["allocation"],
                     *[fmt_cell(r["metrics"].get(k)) for k in keys], fmt_cell(r["thrust_integral"]),
                     f"{r['controller_us_median']:.0f}", f"{r['controller_us_p95']:.0f}",
                     split, f"{r['realtime_factor']:.1f}", f"{r['peak_rss_mb']:.0f}", "ok"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def comparison_figure(rows: list[dict], scenario: str, path: Path) -> Path | None:
    """Base trajectories of one scenario, one line per (resolution, allocation) pair (its
    first back-end), top and side views."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chosen = {}
    for r in rows:
        if r["scenario"] == scenario and r["status"] == "ok":
            chosen.setdefault((r["resolution"], r["allocation"]), r)
    if not chosen:
        return None
    fig, (ax_xy, ax_xz) = plt.subplots(1, 2, figsize=(11, 4))
    for (resolution, allocation), r in sorted(chosen.items()):
        track = np.array(r["track"])
        label = f"{resolution} ({r['backend']}), alloc {allocation}"
        ax_xy.plot(track[:, 0], track[:, 1], label=label)
        ax_xz.plot(track[:, 0], track[:, 2])
    ax_xy.set(xlabel="x [m]", ylabel="y [m]", title=f"{scenario}: base, top view")
    ax_xz.set(xlabel="x [m]", ylabel="z [m]", title="side view")
    ax_xy.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def write_bench(rows: list[dict], out: Path, command: str,
                world_dir: Path | None = None) -> list[Path]:
    """bench.json, bench.md and one comparison figure per scenario (or, for a Monte-Carlo
    run, monte_carlo.json/.md and the generated worlds), written atomically."""
    import shutil

    from usm_qp.scenarios.runner import replacing_folder

    out = Path(out)
    with replacing_folder(out) as tmp:
        clean = [{k: v for k, v in r.items() if k != "track"} for r in rows]
        if world_dir is not None:  # the worlds are copied into out/worlds/
            for r in clean:
                r["sets"] = [s.replace(str(world_dir), "worlds") for s in r.get("sets", ())]
        (tmp / "bench.json").write_text(json.dumps({"command": command, "rows": clean},
                                                   indent=1) + "\n")
        (tmp / "bench.md").write_text(bench_markdown(rows, command))
        if any(r.get("method") for r in rows):
            from usm_qp.monte_carlo import monte_carlo_markdown, monte_carlo_summary

            summary = monte_carlo_summary(rows)
            (tmp / "monte_carlo.json").write_text(json.dumps(summary, indent=1) + "\n")
            (tmp / "monte_carlo.md").write_text(monte_carlo_markdown(summary, command))
        else:
            for scenario in dict.fromkeys(r["scenario"] for r in rows):
                comparison_figure(rows, scenario, tmp / f"comparison_{scenario}.png")
        if world_dir is not None:
            shutil.copytree(world_dir, tmp / "worlds")
    return sorted(out.iterdir())
