"""Simulation benchmark: real-time factor, controller time, memory, physics-step profile.

    .venv/bin/python benchmarks/simulation.py [--repeat 3] [--write-docs]

Runs tasks/station_keeping.toml (QP and pinv allocation), drift and surge, profiles one
physics step (MuJoCo vs hydrodynamics), and with --write-docs replaces the results block
of docs/simulation.md and writes docs/figures/station_keeping.png.
"""

from __future__ import annotations

import argparse
import platform
import re
import timeit
from pathlib import Path

import numpy as np

from usm_qp import DEFAULT_ROBOT, Robot
from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario, run_scenario
from usm_qp.scenarios.metrics import peak_rss_mb
from usm_qp.simulation import Simulator

PROJECT_ROOT = Path(__file__).resolve().parents[1]

DOC = PROJECT_ROOT / "docs" / "simulation.md"
FIGURE = PROJECT_ROOT / "docs" / "figures" / "station_keeping.png"


def profile_step(robot: Robot, n: int = 3000) -> dict[str, float]:
    """Microseconds per call: one MuJoCo step, the hydrodynamic wrench (compiled and its
    numpy reference), one 10 ms tick."""
    sim = Simulator(robot)
    sim.reset(robot.neutral())
    sim.step(0.1, np.full(7, 10.0))
    m, d = sim.model, sim.data
    import mujoco

    reference = Simulator(robot, kernel="numpy")
    reference.reset(robot.neutral())
    reference.step(0.1, np.full(7, 10.0))
    us = {
        "mj_step": timeit.timeit(lambda: mujoco.mj_step(m, d), number=n) / n * 1e6,
        "hydrodynamics (compiled)": timeit.timeit(lambda: sim.apply_hydrodynamics(0.002),
                                                  number=n) / n * 1e6,
        "hydrodynamics (numpy reference)": timeit.timeit(
            lambda: reference.apply_hydrodynamics(0.002), number=n) / n * 1e6,
    }
    sim5 = Simulator(robot, hydro_substeps=5)
    sim5.reset(robot.neutral())
    us["tick (5 steps, hydro 500 Hz)"] = timeit.timeit(
        lambda: sim.step(0.01, np.zeros(7)), number=n // 5) / (n // 5) * 1e6
    us["tick (5 steps, hydro 100 Hz)"] = timeit.timeit(
        lambda: sim5.step(0.01, np.zeros(7)), number=n // 5) / (n // 5) * 1e6
    return us


def run_all(robot: Robot, repeat: int) -> list[tuple[str, dict]]:
    """Each scenario ``repeat`` times; keeps the fastest run (least disturbed by other jobs)."""
    rows = []
    for name, method in (("station_keeping", "qp"), ("station_keeping", "pinv"),
                         ("drift", None), ("surge", None)):
        s = load_scenario(TASKS_DIR / f"{name}.toml")
        if method:
            s = s.replace(allocation=s.allocation.replace(method=method))
        runs = [run_scenario(s, robot) for _ in range(repeat)]
        best = max(runs, key=lambda r: r.metrics["realtime_factor"])
        rows.append((f"{name} ({s.allocation.method})" if method else name, best))
    return rows


def table(rows, profile) -> str:
    lines = ["| scenario | RTF | controller median / p95 [us] | kinematics / solve / "
             "allocation [us] | saturation | result |", "|---|---|---|---|---|---|"]
    for label, r in rows:
        m, c = r.metrics, r.metrics["controller_time_us"]
        extra = ", ".join(f"{k} = {v:.4g}" for k, v in m.items()
                          if k.endswith(("_m", "_deg", "_mps")))
        split = c["split"]
        lines.append(f"| {label} | {m['realtime_factor']:.1f} | {c['median']:.0f} / "
                     f"{c['p95']:.0f} | {split['kinematics']:.0f} / {split['solve']:.0f} / "
                     f"{split['allocation']:.0f} | {m['saturation_fraction']:.1%} | {extra} |")
    lines += ["", f"Peak RSS of the benchmark process: {peak_rss_mb():.0f} MB.", "",
              "Physics profile (us per call): " + ", ".join(
                  f"{k} {v:.1f}" for k, v in profile.items()) + ".", "",
              f"Machine: {platform.processor() or platform.machine()}, Python "
              f"{platform.python_version()}; best of the repeated runs (the machine is "
              "shared with other jobs; under load the RTF drops by up to a third)."]
    return "\n".join(lines)


def write_figure(result) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    log = result.log
    err = np.linalg.norm(log.q[:, :3] - log.q[0, :3], axis=1) * 100
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    a.plot(log.t, err)
    a.axhline(5.0, color="r", linestyle=":")
    a.set(ylabel="position error [cm]", title="station keeping, 0.2 m/s current at 45 deg")
    for j in range(log.thrust.shape[1]):
        b.plot(log.t, log.thrust[:, j], label=f"{j + 1}")
    b.set(xlabel="t [s]", ylabel="thrust [N]")
    b.legend(ncol=7, fontsize="small", title="thruster", loc="center right")
    fig.tight_layout()
    FIGURE.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIGURE, dpi=90)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write-docs", action="store_true")
    parser.add_argument("--repeat", type=int, default=3, help="runs per scenario (best kept)")
    args = parser.parse_args()
    robot = Robot.from_mjcf(DEFAULT_ROBOT)
    rows = run_all(robot, args.repeat)
    profile = profile_step(robot)
    text = table(rows, profile)
    print(text)
    if args.write_docs:
        doc = DOC.read_text()
        block = f"<!-- bench:start -->\n{text}\n<!-- bench:end -->"
        DOC.write_text(re.sub(r"<!-- bench:start -->.*<!-- bench:end -->", block, doc,
                              flags=re.S))
        write_figure(rows[0][1])
        print(f"updated {DOC} and {FIGURE}")


if __name__ == "__main__":
    main()
