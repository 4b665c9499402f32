"""Where a closed-loop tick goes: each step of the controller and the physics, timed in the loop.

    .venv/bin/python benchmarks/closed_loop_profile.py [--duration 20]
        [--case ca_single_tb:hqp ...]

Runs each case (scenario:resolution; default: collision avoidance with the HQP and with
SRMTP, path following with and without the configuration controller, station keeping)
in the closed loop, with every step of its tick wrapped in a timer: the controller's own
methods, the stack's tasks, the resolution, M11, the dynamic controller, the allocator,
the simulator's step and its hydrodynamics. It prints per case a table of median
microseconds per call and calls per tick. The timers add ~0.3 us per wrapped call. The
script reads only public names and the controllers' step methods, so it runs on older
checkouts too (``PYTHONPATH=/path/to/old/checkout``): that is how docs/benchmarks.md
compares the profile before and after.
"""

from __future__ import annotations

import argparse
import collections
import functools
import time

import numpy as np

from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario
from usm_qp.scenarios.runner import (
    build_controller,
    build_simulator,
    initial_configuration,
    load_robot,
)
from usm_qp.simulation.runner import run

CASES = ("ca_single_tb:hqp", "ca_single_tb:srmtp", "pf_waypoints_cc_on:srmtp",
         "pf_waypoints_cc_off:srmtp", "station_keeping:srmtp")
STEPS = ("_watch", "_update_targets", "_kinematics", "_configuration_step")  # if present


def _wrap(obj, attr: str, label: str, times: dict) -> None:
    f = getattr(obj, attr)

    @functools.wraps(f)
    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        out = f(*args, **kwargs)
        times[label].append(time.perf_counter() - t0)
        return out

    setattr(obj, attr, timed)


def _instrument(controller, sim, times: dict) -> None:
    """Wrap every step of a tick that the controller and simulator have."""
    controller.warm_up = lambda *args: None  # a copy would share the wrapped methods
    for step in STEPS:
        if hasattr(controller, step):
            _wrap(controller, step, f"controller.{step}", times)
    stack = getattr(controller, "stack", None)
    if stack is not None:
        _wrap(stack, "evaluate", "stack.evaluate (all rows)", times)
        for level in stack.levels:
            for task in level:
                _wrap(task, "rows", f"  rows: {task.name}", times)
    if controller.resolution is not None:
        for name in ("solve", "solve_levels"):
            _wrap(controller.resolution, name, f"resolution.{name}", times)
    for name in ("guidance", "dynamic", "allocator", "inertia"):
        part = getattr(controller, name, None)
        method = {"guidance": "update", "dynamic": "wrench", "allocator": "allocate",
                  "inertia": "matrix"}[name]
        if part is not None:
            _wrap(part, method, f"{name}.{method}", times)
    _wrap(controller.robot, "state", "robot.state (kinematics)", times)
    _wrap(sim, "step", "simulator.step (physics)", times)
    _wrap(sim, "apply_hydrodynamics", "  hydrodynamics", times)


def profile(case: str, duration: float) -> tuple[dict, dict]:
    """(summary, {label: per-call times}) of one case."""
    name, resolution = case.split(":")
    s = load_scenario(TASKS_DIR / f"{name}.toml").replace(resolution=resolution)
    s = s.replace(duration_s=min(s.duration_s, duration))
    robot = load_robot(s)
    q0 = initial_configuration(robot, s)
    dt = 1.0 / s.simulation.control_hz
    for instrumented in (False, True):  # the first run loads the kernels
        times = collections.defaultdict(list)
        controller, sim = build_controller(robot, s, q0), build_simulator(robot, s)
        sim.reset(q0)
        if instrumented:
            _instrument(controller, sim, times)
        log = run(sim, controller, s.duration_s, dt)
    n = len(log.t)
    summary = {"ticks": n, "wall_per_tick_us": log.wall_s / n * 1e6,
               "controller_median_us": float(np.median(log.timing.sum(axis=1))) * 1e6}
    return summary, times


def table(summary: dict, times: dict) -> str:
    n = summary["ticks"]
    lines = ["| step | median per call [us] | calls per tick |", "|---|---:|---:|"]
    for label, v in sorted(times.items(), key=lambda kv: -np.median(kv[1]) * len(kv[1])):
        lines.append(f"| {label} | {np.median(v) * 1e6:.1f} | {len(v) / n:.2f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated seconds")
    parser.add_argument("--case", action="append", help="scenario:resolution (repeatable)")
    args = parser.parse_args(argv)
    for case in args.case or CASES:
        summary, times = profile(case, args.duration)
        print(f"\n{case}: {summary['ticks']} ticks, {summary['wall_per_tick_us']:.0f} us "
              f"wall per tick, controller median {summary['controller_median_us']:.0f} us\n")
        print(table(summary, times))


if __name__ == "__main__":
    main()
