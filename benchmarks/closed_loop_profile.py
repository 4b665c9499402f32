"""Where a closed-loop tick goes: each step of the controller and the physics, timed in the loop.

    .venv/bin/python benchmarks/closed_loop_profile.py [--duration 20]
        [--case ca_single_tb:hqp ...]

Runs each case (scenario:resolution; default: collision avoidance in the obstacle course
and past one obstacle with the HQP, with SRMTP, path following with and without the
configuration controller, station keeping) in the closed loop, with every step of its
tick wrapped in a timer: the kinematic state, T(q) and M11(q), the controller's own steps
(deadlock watch, targets, configuration step), the collision queries, each task's rows,
the resolution, the guidance, the dynamic controller, the allocator, and outside the
tick the simulator's step. It prints per case a Markdown table of median microseconds
per call and calls per tick, in call order, each step indented under the step that calls
it; "other" is, per tick, the controller's whole call less the steps it calls directly
(what no row names: the tick's own arithmetic, its output record, the timers' own cost
of ~0.5 us per wrapped call). The script reads only public names and the controllers'
step methods, so it runs on older checkouts too (``PYTHONPATH=/path/to/old/checkout``):
that is how docs/benchmarks.md compares the profile before and after.
"""

from __future__ import annotations

import argparse
import functools
import time

import numpy as np

from usm_qp.control import path_following
from usm_qp.kinematics import KinematicState
from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario
from usm_qp.scenarios.runner import (
    build_controller,
    build_simulator,
    initial_configuration,
    load_robot,
)
from usm_qp.simulation.runner import run

CASES = ("ca_course:hqp", "ca_single_tb:hqp", "ca_single_tb:srmtp", "pf_spiral_a:srmtp",
         "pf_waypoints_cc_on:srmtp", "pf_waypoints_cc_off:srmtp", "station_keeping:srmtp")
STEPS = ("_watch", "_update_targets", "_kinematics", "_configuration_step")  # if present
TICK = "controller tick (whole call)"
OTHER = "other (in the tick, in no row above)"


class _Timers:
    """Per-label call times, the nesting depth of the wrapped calls, and per tick the
    time of the calls made directly by the controller (depth 1)."""

    def __init__(self):
        self.times: dict[str, list[float]] = {}
        self.depth: dict[str, int] = {}  # label -> nesting depth at its first call
        self.level = 0  # current depth: 1 inside the controller's call
        self.direct = 0.0  # this tick's time in depth-1 calls [s]
        self.in_tick = False  # inside the controller's call
        self.outside: set[str] = set()  # labels called outside the tick (physics)

    def wrap(self, obj, attr: str, label: str) -> None:
        f = getattr(obj, attr)

        @functools.wraps(f)
        def timed(*args, **kwargs):
            if label not in self.times:  # first-call order: parents before children
                self.times[label], self.depth[label] = [], self.level
                if not self.in_tick:
                    self.outside.add(label)
            self.level += 1
            t0 = time.perf_counter()
            try:
                return f(*args, **kwargs)
            finally:
                spent = time.perf_counter() - t0
                self.level -= 1
                self.times[label].append(spent)
                if self.level == 1:
                    self.direct += spent

        setattr(obj, attr, timed)

    def wrap_tick(self, controller) -> None:
        """Time the controller's call (a subclass: ``controller(...)`` looks up the type)."""
        call, timers = type(controller).__call__, self

        def timed_call(ctl, *args):
            timers.times.setdefault(TICK, [])
            timers.depth.setdefault(TICK, 0)
            timers.level, timers.direct, timers.in_tick = 1, 0.0, True
            t0 = time.perf_counter()
            out = call(ctl, *args)
            spent = time.perf_counter() - t0
            timers.level, timers.in_tick = 0, False
            timers.times[TICK].append(spent)
            timers.times.setdefault(OTHER, []).append(spent - timers.direct)
            timers.depth.setdefault(OTHER, 1)
            return out

        controller.__class__ = type(type(controller).__name__, (type(controller),),
                                    {"__call__": timed_call})


def _instrument(controller, sim, timers: _Timers) -> list:
    """Wrap every step of a tick that the controller and simulator have; returns the
    (owner, name, original) of module- and class-level wraps, to undo after the run."""
    wrap = timers.wrap
    controller.warm_up = lambda *args: None  # a copy would share the wrapped methods
    timers.wrap_tick(controller)
    undo = []
    wrap(controller.robot, "state", "robot.state (FK + joint Jacobians)")
    matrices = getattr(controller, "matrices", None)
    if matrices is not None:
        wrap(matrices, "at", "matrices.at (T(q), M11(q))")
    undo.append((KinematicState, "thruster_matrix", KinematicState.thruster_matrix))
    wrap(KinematicState, "thruster_matrix", "state.thruster_matrix (T(q))")
    for step in STEPS:
        if hasattr(controller, step):
            wrap(controller, step, f"controller.{step}")
    queries = getattr(controller, "queries", None)
    if queries:
        for i, query in enumerate(list(queries)):
            holder = type("Query", (), {"run": staticmethod(query)})
            wrap(holder, "run", "collision queries (World, self-collision)")
            queries[i] = holder.run
    if hasattr(path_following, "end_references"):
        undo.append((path_following, "end_references", path_following.end_references))
        wrap(path_following, "end_references", "end_references (eq. 4.7-4.9)")
    for name, method in (("guidance", "update"), ("pose_loop", "reference")):
        part = getattr(controller, name, None)
        if part is not None:
            wrap(part, method, f"{name}.{method}")
    if controller.resolution is not None:
        wrap(controller.resolution, "solve", "resolution.solve (rows + solve)")
    stack = getattr(controller, "stack", None)
    if stack is not None:
        wrap(stack, "evaluate", "stack.evaluate (all rows)")
        for level in stack.levels:
            for task in level:
                wrap(task, "rows", f"rows: {task.name}")
    if controller.resolution is not None:
        wrap(controller.resolution, "solve_levels", "resolution.solve_levels")
    for name, method in (("inertia", "matrix"), ("dynamic", "wrench"),
                         ("allocator", "allocate")):
        part = getattr(controller, name, None)
        if part is not None:
            wrap(part, method, f"{name}.{method}")
    wrap(sim, "step", "simulator.step (physics, outside the tick)")
    wrap(sim, "apply_hydrodynamics", "hydrodynamics")
    return undo


def profile(case: str, duration: float) -> tuple[dict, _Timers]:
    """(summary, timers) of one case."""
    name, resolution = case.split(":")
    s = load_scenario(TASKS_DIR / f"{name}.toml").replace(resolution=resolution)
    s = s.replace(duration_s=min(s.duration_s, duration))
    robot = load_robot(s)
    q0 = initial_configuration(robot, s)
    dt = 1.0 / s.simulation.control_hz
    for instrumented in (False, True):  # the first run loads the kernels
        timers, undo = _Timers(), []
        controller, sim = build_controller(robot, s, q0), build_simulator(robot, s)
        sim.reset(q0)
        if instrumented:
            undo = _instrument(controller, sim, timers)
        try:
            log = run(sim, controller, s.duration_s, dt)
        finally:
            for owner, attr, original in undo:
                setattr(owner, attr, original)
    n = len(log.t)
    summary = {"ticks": n, "wall_per_tick_us": log.wall_s / n * 1e6,
               "controller_median_us": float(np.median(log.timing.sum(axis=1))) * 1e6}
    return summary, timers


def table(summary: dict, timers: _Timers) -> str:
    """Markdown: one row per timed step in call order, children indented under their
    caller: the tick's whole call first, then its steps, the rest of the tick (its time
    less that of the steps it calls directly), then what runs outside it (physics)."""
    n = summary["ticks"]
    lines = ["| step (indented: inside the row above) | median per call [us] "
             "| calls per tick |", "|---|---:|---:|"]
    inside = [lb for lb in timers.times if lb not in timers.outside and lb not in (TICK, OTHER)]
    outside = [lb for lb in timers.times if lb in timers.outside]
    labels = [TICK, *inside, OTHER, *outside]
    for label in labels:
        v = timers.times.get(label)
        if not v:
            continue
        depth = timers.depth[label] + (label in timers.outside)  # the tick is depth 1
        indent = "&nbsp;&nbsp;" * max(depth - 1, 0)
        lines.append(f"| {indent}{label} | {np.median(v) * 1e6:.1f} | {len(v) / n:.2f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated seconds")
    parser.add_argument("--case", action="append", help="scenario:resolution (repeatable)")
    args = parser.parse_args(argv)
    for case in args.case or CASES:
        summary, timers = profile(case, args.duration)
        print(f"\n{case}: {summary['ticks']} ticks, {summary['wall_per_tick_us']:.0f} us "
              f"wall per tick, controller median {summary['controller_median_us']:.0f} us\n")
        print(table(summary, timers))


if __name__ == "__main__":
    main()
