"""The README's main job on a cold kernel cache against a warm one, and where a cold
start spends its compile time.

Each repeat points ``NUMBA_CACHE_DIR`` at a new empty folder and runs the README's first
command (``usm-qp run tasks/ca_single_tb.toml --resolution hqp``) twice in new
processes: the first run compiles every kernel it uses (cold), the second loads them all
from that cache (warm). It prints the wall time of each whole command (medians of the
repeats), their ratio, and what each run printed as its realtime factor and controller
median, so that a compile counted inside the timed loop would show as a cold run
slower than its warm twin. One more cold run, in this process with numba's compile
events recorded, gives the compile time per kernel and checks that nothing is compiled
inside the timed loop (after ``usm_qp.simulation.runner._warm_up``, before the loop
returns; the metrics computed after it compile their own kernels, e.g. the self-distance
series' ``self_gather``).

    .venv/bin/python benchmarks/cold_start.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
JOB = ["run", "tasks/ca_single_tb.toml", "--resolution", "hqp"]
HEADLINE = re.compile(r"realtime factor ([\d.]+), controller (\d+) us")


def _usm_qp() -> str:
    """The usm-qp command of this Python's environment."""
    beside = Path(sys.executable).with_name("usm-qp")
    return str(beside) if beside.exists() else "usm-qp"


def timed_run(cache: Path, out: Path) -> dict:
    """One ``usm-qp run`` of the job in a new process on the kernel cache ``cache``."""
    env = os.environ | {"NUMBA_CACHE_DIR": str(cache)}
    start = time.perf_counter()
    done = subprocess.run([_usm_qp(), *JOB, "--out", str(out)], cwd=ROOT, env=env,
                          capture_output=True, text=True, check=True)
    wall = time.perf_counter() - start
    said = done.stdout + done.stderr
    match = HEADLINE.search(said)
    notices = [line for line in said.splitlines() if "compiling the numerical kernels" in line]
    return {"wall_s": wall, "rtf": float(match[1]), "controller_us": int(match[2]),
            "notice_lines": len(notices)}


def _median(rows: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in rows)


def compare(repeats: int) -> None:
    """Cold and warm runs, ``repeats`` of each, side by side; print the table."""
    cold, warm = [], []
    with tempfile.TemporaryDirectory(prefix="usm-qp-cold-") as folder:
        for i in range(repeats):
            cache = Path(folder) / f"cache{i}"
            cold.append(timed_run(cache, Path(folder) / f"cold{i}"))
            warm.append(timed_run(cache, Path(folder) / f"warm{i}"))
    print(f"`usm-qp {' '.join(JOB)}`, {repeats} repeats, medians (load average "
          f"{os.getloadavg()[0]:.1f} at the end):\n")
    print("| kernel cache | wall of the command [s] | realtime factor | controller median [us] "
          "| compile notice lines |")
    print("|---|---:|---:|---:|---:|")
    for name, rows in (("cold (empty NUMBA_CACHE_DIR)", cold), ("warm (same cache, next run)",
                                                                 warm)):
        print(f"| {name} | {_median(rows, 'wall_s'):.1f} | {_median(rows, 'rtf'):.1f} | "
              f"{_median(rows, 'controller_us'):.0f} | "
              f"{max(r['notice_lines'] for r in rows)} |")
    pairs = ", ".join(f"{c['wall_s']:.1f} / {w['wall_s']:.1f}"
                      for c, w in zip(cold, warm, strict=True))
    print(f"\ncold / warm wall: {_median(cold, 'wall_s') / _median(warm, 'wall_s'):.2f}x "
          f"(each repeat, cold / warm: {pairs} s)")


def profile() -> None:
    """One cold run in this process (the caller set an empty NUMBA_CACHE_DIR): print the
    compile time of each kernel and the compiles after the warm-up."""
    from numba.core import event

    from usm_qp.cli import main
    from usm_qp.scenarios import runner as scenario_runner
    from usm_qp.simulation import runner

    class Compiles(event.Listener):
        def __init__(self):
            self.open, self.top, self.callees = [], [], {}
            self.after_warm_up, self.warm = [], False

        def on_start(self, ev):
            self.open.append(time.perf_counter())

        def on_end(self, ev):
            seconds = time.perf_counter() - self.open.pop()
            f = getattr(ev.data["dispatcher"], "py_func", None)
            name = f"{f.__module__}.{f.__qualname__}" if f else str(ev.data["dispatcher"])
            if self.open:  # a callee, also counted in its caller's time
                self.callees[name] = self.callees.get(name, 0.0) + seconds
                return
            self.top.append((seconds, name))
            if self.warm:
                self.after_warm_up.append(name)

    compiles = Compiles()
    warm_up, loop = runner._warm_up, scenario_runner.run

    def recorded_warm_up(*args, **kwargs):
        warm_up(*args, **kwargs)
        compiles.warm = True  # the timed loop starts

    def recorded_loop(*args, **kwargs):
        try:
            return loop(*args, **kwargs)
        finally:
            compiles.warm = False  # the loop has ended: the metrics' own kernels follow

    runner._warm_up, scenario_runner.run = recorded_warm_up, recorded_loop
    with tempfile.TemporaryDirectory() as out, contextlib.redirect_stdout(io.StringIO()), \
            event.install_listener("numba:compile", compiles):
        main([*JOB, "--out", str(Path(out) / "run")])
    print(f"\ncompile time per kernel on a cold cache (one run, {len(compiles.top)} "
          "kernels, each with the callees it compiled):\n")
    print("| kernel | compile [s] |\n|---|---:|")
    for seconds, name in sorted(compiles.top, reverse=True):
        print(f"| `{name.removeprefix('usm_qp.')}` | {seconds:.1f} |")
    print(f"| **total** | **{sum(s for s, _ in compiles.top):.1f}** |")
    print("\nthe callees that took longest to compile (with their own callees; every "
          "signature):\n")
    print("| callee | compile [s] |\n|---|---:|")
    for name, seconds in sorted(compiles.callees.items(), key=lambda kv: -kv[1])[:12]:
        print(f"| `{name.removeprefix('usm_qp.')}` | {seconds:.1f} |")
    print(f"\nkernels compiled inside the timed loop (after the warm-up, before the loop "
          f"returned): {len(compiles.after_warm_up)} {compiles.after_warm_up or ''}")


def main() -> None:
    """The comparison, then the profile in a new process on a new empty cache."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--profile", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.profile:
        profile()
        return
    compare(args.repeats)
    sys.stdout.flush()
    with tempfile.TemporaryDirectory(prefix="usm-qp-cold-") as cache:
        subprocess.run([sys.executable, __file__, "--profile"], cwd=ROOT, check=True,
                       env=os.environ | {"NUMBA_CACHE_DIR": cache}, stderr=subprocess.DEVNULL)


if __name__ == "__main__":
    main()
