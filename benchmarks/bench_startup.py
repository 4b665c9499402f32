"""What a bench run costs before its first tick, and what the warmed forkserver saves.

``usm-qp bench`` forks every run from a forkserver that has imported usm-qp and made a
few ticks of each kind of run (usm_qp/bench/forkserver_warmup.py), so a run starts with
the compiled kernels loaded. This script runs the same short jobs twice, each time in a
new process: with a server that only imports usm-qp (every run loads its kernels on its
first call, inside its timed loop) and with the warmed server; it prints the median
wall time per run and the median realtime factor the rows report.

    .venv/bin/python benchmarks/bench_startup.py [--runs 12] [--duration 0.5]
"""

from __future__ import annotations

import argparse
import io
import statistics
import subprocess
import sys
import time


def measure(preload: str, runs: int, duration: float) -> None:
    """One variant, in this (fresh) process: print total, median wall_s, median RTF."""
    from usm_qp.bench import execute, plan_scenario, run_bench

    execute.PRELOAD = (preload,)
    jobs = [j for j in plan_scenario("ca_single_tb", backends=["daqp"],
                                     duration_s=duration).jobs]
    jobs = (jobs * (runs // len(jobs) + 1))[:runs]
    start = time.perf_counter()
    rows = run_bench(jobs, workers=1, stream=io.StringIO())
    total = time.perf_counter() - start
    ok = [r for r in rows if r["status"] == "ok"]
    print(f"| {preload} | {len(ok)}/{len(rows)} | {total:.1f} | "
          f"{statistics.median(r['wall_s'] for r in ok):.2f} | "
          f"{statistics.median(r['realtime_factor'] for r in ok):.1f} |", flush=True)


def main() -> None:
    """Both variants side by side, each in a new Python process."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=12)
    parser.add_argument("--duration", type=float, default=0.5, help="simulated s per run")
    parser.add_argument("--measure", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.measure:
        measure(args.measure, args.runs, args.duration)
        return
    print(f"{args.runs} runs of ca_single_tb ({args.duration:g} s simulated each), one "
          "worker, a new process per run:\n")
    print("| forkserver preload | ok | total [s] | median wall_s [s] | median RTF |")
    print("|---|---:|---:|---:|---:|")
    for preload in ("usm_qp.bench.jobs", "usm_qp.bench.forkserver_warmup"):
        subprocess.run([sys.executable, __file__, "--measure", preload, "--runs",
                        str(args.runs), "--duration", str(args.duration)], check=True)


if __name__ == "__main__":
    main()
