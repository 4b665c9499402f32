"""``usm-qp bench``: the comparison bench, or a Monte-Carlo sweep (docs/benchmarks.md)."""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
from pathlib import Path

from usm_qp.cli.common import (
    add_subcommand,
    check_writable,
    nonnegative_int,
    positive_float,
    positive_int,
)
from usm_qp.errors import ConfigError

FILTERS = ("scenario", "backend", "resolution", "allocation")
DESCRIPTION = """\
Runs every scenario x resolution x allocation x QP back-end combination (each run in a \
process of its own) and writes bench.json, bench.md and the comparison figures; \
--monte-carlo N runs N seeded random obstacle worlds per method instead. Filters \
narrow the plan; --plan prints it without running. Runs go to local processes \
(--workers) or to a Dask cluster (--dask). Ctrl-C keeps the finished runs in \
OUT.partial.jsonl."""
EXAMPLES = """\
  usm-qp bench --quick                        # a few minutes, results/bench/
  usm-qp bench --plan                         # what would run, and how many
  usm-qp bench --plan --workers 2 --estimate-from results/bench10/bench.json
  usm-qp bench --scenario ca_course --backend daqp --backend proxqp
  usm-qp bench --monte-carlo 50 --seed 1 --workers 8
  usm-qp bench --dask tcp://scheduler:8786    # on a cluster (docs/dask.md)
"""


def add_parser(sub, allocations, resolutions, methods) -> None:
    """Register the subcommand."""
    bench = add_subcommand(sub, "bench", "compare resolutions, allocations and QP back-ends",
                           DESCRIPTION, EXAMPLES)
    bench.add_argument("--quick", action="store_true", help="short runs (a few minutes)")
    bench.add_argument("--out", default="results/bench", help="output folder")
    bench.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1,
                       help="local runs at a time, one process each (default: the cores)")
    bench.add_argument("--dask", metavar="ADDRESS",
                       help="run on the Dask cluster at ADDRESS instead (docs/dask.md)")
    bench.add_argument("--plan", action="store_true",
                       help="print the plan (runs per scenario) and exit without running")
    bench.add_argument("--estimate-from", action="append", default=[], metavar="BENCH_JSON",
                       help="with --plan: estimate the wall time from an earlier bench's "
                            "rows (bench.json or OUT.partial.jsonl; repeatable)")
    bench.add_argument("--scenario", action="append", default=[],
                       help="only this scenario, a shipped name or a file (repeatable)")
    bench.add_argument("--backend", action="append", default=[],
                       help="only this QP back-end (repeatable)")
    bench.add_argument("--resolution", action="append", default=[],
                       choices=resolutions, help="only this resolution")
    bench.add_argument("--allocation", action="append", default=[], choices=allocations,
                       help="only this allocation")
    bench.add_argument("--duration", type=positive_float, metavar="S",
                       help="simulate at most S seconds per run (default: each file's own)")
    bench.add_argument("--monte-carlo", type=positive_int, metavar="N",
                       help="N seeded random obstacle worlds instead of the scenarios")
    bench.add_argument("--seed", type=nonnegative_int, default=0, help="first world's seed")
    bench.add_argument("--method", action="append", default=[], choices=methods,
                       help="Monte Carlo: only this method (repeatable)")
    bench.set_defaults(func=run_command)


def _command(args: argparse.Namespace) -> str:
    """The command line that reproduces this bench (written into its tables)."""
    if args.monte_carlo is not None:
        return (f"usm-qp bench --monte-carlo {args.monte_carlo} --seed {args.seed}"
                + "".join(f" --scenario {s}" for s in args.scenario)
                + "".join(f" --method {m}" for m in args.method) + _duration(args)
                + f" --out {args.out}")
    return ("usm-qp bench" + (" --quick" if args.quick else "")
            + "".join(f" --{flag} {value}" for flag in FILTERS for value in getattr(args, flag))
            + _duration(args) + f" --out {args.out}")


def _duration(args: argparse.Namespace) -> str:
    return "" if args.duration is None else f" --duration {args.duration:g}"


def _run(args: argparse.Namespace, jobs, out: Path) -> list[dict] | None:
    """Run the jobs, keeping each finished row in ``<out>.partial.jsonl`` meanwhile."""
    from usm_qp.bench import run_bench

    journal = out.parent / f"{out.name}.partial.jsonl"
    out.parent.mkdir(parents=True, exist_ok=True)
    with _sigterm_as_interrupt():
        try:
            return run_bench(jobs, workers=args.workers, dask=args.dask, journal=journal)
        except KeyboardInterrupt:
            if journal.is_file() and journal.stat().st_size > 0:
                sys.stderr.write(f"usm-qp: interrupted; the finished runs are in {journal}\n")
            else:
                journal.unlink(missing_ok=True)
                sys.stderr.write("usm-qp: interrupted before any run finished\n")
            return None
        except BaseException:
            if journal.is_file() and journal.stat().st_size == 0:
                journal.unlink()
            raise


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """A batch system's SIGTERM stops the bench like Ctrl-C (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _report(rows: list[dict], out: Path, wrote: str) -> None:
    failed = [r for r in rows if r["status"] != "ok"]
    print(f"{len(rows)} runs ({len(failed)} failed); wrote {out}/{wrote}")
    if failed:
        sys.stderr.write(f"usm-qp: {len(failed)} of {len(rows)} runs failed, first: "
                         f"{failed[0]['scenario']}: {failed[0]['status'][:160]}\n")
    journal = out.parent / f"{out.name}.partial.jsonl"
    journal.unlink(missing_ok=True)  # everything is in bench.json now


def run_command(args: argparse.Namespace) -> int:
    """Plan, check the output folder, run, write; 130 when interrupted."""
    from usm_qp.bench import plan_markdown, plan_scenarios, write_bench
    from usm_qp.solvers import available_solvers

    out = Path(args.out)
    if args.monte_carlo is not None:
        return _monte_carlo(args, out)
    planned = plan_scenarios(args.quick, args.scenario, args.backend, args.resolution,
                             args.allocation, args.duration)
    jobs = [j for p in planned for j in p.jobs]
    if args.plan:
        print(plan_markdown(planned, len(args.backend or available_solvers())), end="")
        if args.estimate_from:
            print(_estimate(args, jobs))
        return 0
    if args.estimate_from:
        raise ConfigError("--estimate-from goes with --plan (it estimates, it runs nothing)")
    check_writable(out)
    rows = _run(args, jobs, out)
    if rows is None:
        return 130
    write_bench(rows, out, _command(args))
    _report(rows, out, "bench.json, bench.md and comparison figures")
    return 0


def _estimate(args: argparse.Namespace, jobs) -> str:
    """The estimate line of ``--plan --estimate-from`` (usm_qp.bench.estimate)."""
    from usm_qp.bench.estimate import estimate_bench, read_rows

    rows = [row for path in args.estimate_from for row in read_rows(path)]
    return estimate_bench(jobs, rows, args.workers).line()


def _monte_carlo(args: argparse.Namespace, out: Path) -> int:
    from usm_qp.bench import monte_carlo_summary, plan_monte_carlo, write_monte_carlo

    if len(args.scenario) > 1:
        raise ConfigError("--monte-carlo takes at most one --scenario (the base scenario)")
    mc = plan_monte_carlo(args.monte_carlo, args.seed, args.method,
                          *(args.scenario or ["ca_monte_carlo"]), duration_s=args.duration)
    if args.plan:
        print(f"{len(mc.jobs)} runs: {args.monte_carlo} worlds x {len(mc.jobs) // len(mc.worlds)}"
              " methods")
        return 0
    check_writable(out)
    rows = _run(args, mc.jobs, out)
    if rows is None:
        return 130
    write_monte_carlo(rows, out, _command(args), mc.worlds)
    for method, s in monte_carlo_summary(rows).items():
        print(f"{method}: goals {100 * s['goal_rate']:.0f} %, runs with collisions "
              f"{s['runs_with_collisions']}/{s['runs']}, min CAP distance "
              f"{s['min_distance_cap']}, deadlocks {s['deadlocks']}")
    _report(rows, out, "monte_carlo.md, monte_carlo.json, bench.json, worlds/")
    return 0
