"""Closed-loop benchmark: each shipped scenario against bare MuJoCo physics on its model.

    .venv/bin/python benchmarks/closed_loop.py [--repeat 3] [--duration 30]
        [--scenario NAME ...] [--out docs/benchmarks.md]

For every shipped scenario (SRMTP as shipped; the collision-avoidance ones also with the
HQP), in one process, the cases taking turns in ``--repeat`` rounds so that a load change
hits them all alike:

* **bare physics**: ``mj_step`` alone on the scenario's own MuJoCo model (robot, scene,
  added mass), after each closed-loop tick from that tick's state, as many steps as the
  tick made (:class:`BarePhysics`, an on-tick callback whose time the closed loop leaves
  out); its real-time factor is physics_dt / (time per step);
* **closed loop**: :func:`usm_qp.simulation.runner.run` of the scenario's controller and
  simulator for at most ``--duration`` simulated seconds (collision avoidance ends at its
  goal); real-time factor = simulated time / ``RunLog.wall_s``; the controller's split is
  the median of ``ControlOutput.timing``; 'physics + loop' is the mean wall time per
  tick outside the controller's timed parts (wall_s minus the sum of every tick's
  ``ControlOutput.timing``, over the ticks), beside bare physics per tick;
* **ratio** = closed-loop RTF / bare-physics RTF, the share of the wall time that MuJoCo
  itself needs (1.0: the controller, hydrodynamics and loop cost nothing).

Then the collision-avoidance controller's tick against the sum of its parts, each timed
alone on the states of a closed-loop run (``benchmarks/closed_loop_parts.py``). The
figures, medians over the rounds, are printed and written between the markers of the
page (``closed_loop_report.py``).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from usm_qp.control.controllers import TIMING_PARTS
from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario
from usm_qp.scenarios.runner import (
    build_controller,
    build_faults,
    build_simulator,
    initial_configuration,
    load_robot,
)
from usm_qp.simulation.runner import run

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
import closed_loop_parts  # noqa: E402 - beside this script
import closed_loop_report  # noqa: E402


@dataclass
class Case:
    """One scenario and resolution, with its measurements of every round."""

    name: str
    resolution: str
    scenario: object = None
    robot: object = None
    rtf: list[float] = field(default_factory=list)
    bare_rtf: list[float] = field(default_factory=list)
    split_us: list[np.ndarray] = field(default_factory=list)  # TIMING_PARTS medians
    controller_us: list[float] = field(default_factory=list)  # median tick's controller
    loop_us: list[float] = field(default_factory=list)  # mean wall per tick - controller
    bare_tick_us: list[float] = field(default_factory=list)  # bare physics per tick
    simulated_s: float = 0.0

    @property
    def label(self) -> str:
        return f"{self.name} ({self.resolution})"

    def ratios(self) -> list[float]:
        return [a / b for a, b in zip(self.rtf, self.bare_rtf, strict=True)]


def cases(names: list[str] | None, duration: float) -> list[Case]:
    """Every shipped scenario (or ``names``), capped at ``duration`` simulated seconds;
    collision avoidance with SRMTP and the HQP, the rest as shipped."""
    out = []
    for path in sorted(TASKS_DIR.glob("*.toml")):
        if names and path.stem not in names:
            continue
        base = load_scenario(path)
        base = base.replace(duration_s=min(base.duration_s, duration))
        resolutions = [base.resolution]
        if base.control.mode == "collision_avoidance":
            resolutions = ["srmtp", "hqp"]
        robot = load_robot(base)
        q0 = initial_configuration(robot, base)
        stack = build_controller(robot, base, q0).resolution is not None
        for res in resolutions:
            out.append(Case(path.stem, res if stack else "-", base.replace(resolution=res),
                            robot))
    return out


class BarePhysics:
    """On-tick callback: after each closed-loop tick, ``mj_step`` alone from the same state
    on a second MjData of the same model, as many steps as the tick made (timed; the
    closed loop's ``wall_s`` leaves callbacks out), so both see the same states and the
    same machine load."""

    name = "bare_physics"

    def __init__(self, sim, steps_per_tick: int):
        self.model, self.data = sim.model, mujoco.MjData(sim.model)
        self.steps = steps_per_tick
        self.seconds = 0.0
        self.count = 0

    def __call__(self, tick) -> None:
        d, live = self.data, tick.sim.data
        d.qpos[:], d.qvel[:], d.ctrl[:], d.act[:] = live.qpos, live.qvel, live.ctrl, live.act
        d.time = live.time
        step, m = mujoco.mj_step, self.model
        t0 = time.perf_counter()
        for _ in range(self.steps):
            step(m, d)
        self.seconds += time.perf_counter() - t0
        self.count += self.steps

    def rtf(self) -> float:
        """physics_dt / (time per mj_step)."""
        return self.model.opt.timestep * self.count / self.seconds


def closed_loop(case: Case) -> None:
    """One closed-loop run of the case, bare physics beside it; appends its figures."""
    s, robot = case.scenario, case.robot
    q0 = initial_configuration(robot, s)
    controller = build_controller(robot, s, q0)
    sim = build_simulator(robot, s)
    sim.reset(q0)
    dt = 1.0 / s.simulation.control_hz
    bare = BarePhysics(sim, max(1, round(dt / sim.model.opt.timestep)))
    log = run(sim, controller, s.duration_s, dt, faults=build_faults(robot, s), on_tick=bare)
    n = len(log.t)
    case.simulated_s = n * dt
    case.rtf.append(n * dt / log.wall_s)
    case.bare_rtf.append(bare.rtf())
    case.split_us.append(np.median(log.timing, axis=0) * 1e6)
    controller = log.timing.sum(axis=1)
    case.controller_us.append(float(np.median(controller)) * 1e6)
    # both means: a median controller tick against the mean wall per tick would count
    # the controller's slow ticks (its distribution's tail) as loop time
    case.loop_us.append((log.wall_s - float(controller.sum())) / n * 1e6)
    case.bare_tick_us.append(dt / case.bare_rtf[-1] * 1e6)


def measure(all_cases: list[Case], repeat: int) -> None:
    """``repeat`` rounds; in each, every case's closed loop with bare physics beside it."""
    for case in all_cases:  # warm-up: compiled kernels, caches (not measured)
        warm = case.scenario.replace(duration_s=min(0.5, case.scenario.duration_s))
        closed_loop(Case(case.name, case.resolution, warm, case.robot))
    for r in range(repeat):
        for case in all_cases:
            closed_loop(case)
            print(f"round {r + 1}/{repeat} {case.label}: ratio {case.ratios()[-1]:.3f} "
                  f"(RTF {case.rtf[-1]:.1f} / bare {case.bare_rtf[-1]:.0f})", flush=True)


def main(argv: list[str] | None = None) -> None:
    """Measure, print, and write the page section."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="rounds (medians over them)")
    parser.add_argument("--duration", type=float, default=30.0,
                        help="simulated seconds per closed-loop run, at most")
    parser.add_argument("--scenario", action="append", help="only these (repeatable)")
    parser.add_argument("--parts-ticks", type=int, default=1500,
                        help="ticks of the CA tick-vs-parts measurement (0: skip it)")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "benchmarks.md")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    all_cases = cases(args.scenario, args.duration)
    measure(all_cases, args.repeat)
    parts = (closed_loop_parts.measure(("ca_single_tb", "ca_course"), args.parts_ticks,
                                       args.repeat) if args.parts_ticks > 0 else {})
    section = closed_loop_report.page(all_cases, parts, args, time.perf_counter() - started)
    print(section)
    if not args.no_write and not args.scenario:
        closed_loop_report.write_section(args.out, section)
        print(f"wrote the closed-loop section of {args.out}")


__all__ = ["TIMING_PARTS", "Case", "main"]

if __name__ == "__main__":
    main()
