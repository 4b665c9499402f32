"""The collision-avoidance controller's tick against the sum of its parts timed alone.

    .venv/bin/python benchmarks/closed_loop_parts.py [SCENARIO ...] [--ticks 3000]

Used by ``benchmarks/closed_loop.py``. A closed-loop run of the scenario with the HQP
(velocity dampers) records its states (q, zeta, t) and commanded wrenches tau_c; then, on
those states, in the same process and taking turns tick by tick:

* the **tick**: a fresh controller called as the closed loop calls it,
  ``controller(q, zeta, t, dt)`` (wall time of the call);
* its **parts**, each timed alone on a second fresh controller: kinematics (the state
  update, T(q), M11(q)), collision step (the tick's World query: one for every CA task),
  rows (``Stack.evaluate``), the HQP solve (``solve_levels``) and the allocation of the
  recorded tau_c. The targets (deadlock watch, directional rate cap, heading) are updated
  untimed before the rows, as the tick does.

The ratio median tick / sum of the parts' medians says what the controller adds to its
parts (the targets, the dynamic controller, the joint references, the bookkeeping).
"""

from __future__ import annotations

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

PARTS = ("kinematics", "collision", "rows", "solve", "allocation")


def _recorded(name: str, ticks: int):
    """The scenario (HQP), its robot and a closed-loop log of at most ``ticks`` ticks."""
    s = load_scenario(TASKS_DIR / f"{name}.toml").replace(resolution="hqp")
    dt = 1.0 / s.simulation.control_hz
    s = s.replace(duration_s=min(s.duration_s, ticks * dt))
    robot = load_robot(s)
    q0 = initial_configuration(robot, s)
    sim = build_simulator(robot, s)
    sim.reset(q0)
    log = run(sim, build_controller(robot, s, q0), s.duration_s, dt)
    return s, robot, q0, log, dt


def _parts(ctl, robot, state, q, t, dt, tau_c, out: dict) -> object:
    """Time each part of one tick alone on ``ctl``; returns the updated state."""
    perf = time.perf_counter
    t0 = perf()
    state = robot.state(q, out=state)
    T, _ = ctl.matrices.at(q, state)
    t1 = perf()
    p_e = state.position("end_effector")  # targets: untimed, as in the tick
    ctl._watch(p_e, t, dt)
    ctl._update_targets(p_e, state.position("base"))
    t2 = perf()
    for query in ctl.queries:
        query(state)
    t3 = perf()
    rows = ctl.stack.evaluate(state)
    t4 = perf()
    ctl.resolution.solve_levels(rows)
    t5 = perf()
    ctl.allocator.allocate(T, tau_c)
    t6 = perf()
    for part, seconds in zip(PARTS, (t1 - t0, t3 - t2, t4 - t3, t5 - t4, t6 - t5),
                             strict=True):
        out[part].append(seconds)
    return state


def measure_one(name: str, ticks: int, repeat: int) -> dict:
    """Median tick and part times [us] of scenario ``name`` with the HQP."""
    s, robot, q0, log, dt = _recorded(name, ticks)
    times = {p: [] for p in ("tick", *PARTS)}
    for _ in range(repeat):
        tick_ctl, part_ctl = build_controller(robot, s, q0), build_controller(robot, s, q0)
        state = None
        for k in range(len(log.t)):
            q, zeta, t = log.q[k], log.zeta[k], float(log.t[k])
            t0 = time.perf_counter()
            tick_ctl(q, zeta, t, dt)
            times["tick"].append(time.perf_counter() - t0)
            state = _parts(part_ctl, robot, state, q, t, dt, log.tau_c[k], times)
    medians = {p: float(np.median(v)) * 1e6 for p, v in times.items()}
    medians["sum"] = sum(medians[p] for p in PARTS)
    medians["ratio"] = medians["tick"] / medians["sum"]
    medians["ticks"] = len(log.t)
    return medians


def measure(names, ticks: int, repeat: int) -> dict[str, dict]:
    """:func:`measure_one` for each scenario name."""
    return {name: measure_one(name, ticks, repeat) for name in names}


def table(results: dict[str, dict]) -> str:
    """Markdown: per scenario the median tick, each part, their sum and the ratio [us]."""
    lines = ["| scenario (HQP) | ticks | tick | " + " | ".join(PARTS) + " | sum of parts "
             "| tick / sum |", "|---|---:|---:|" + "---:|" * len(PARTS) + "---:|---:|"]
    for name, m in results.items():
        parts = " | ".join(f"{m[p]:.0f}" for p in PARTS)
        lines.append(f"| {name} | {m['ticks']} | {m['tick']:.0f} | {parts} | {m['sum']:.0f} "
                     f"| {m['ratio']:.2f}x |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Print :func:`table` for the scenarios asked (default: ca_single_tb, ca_course)."""
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", default=["ca_single_tb", "ca_course"])
    parser.add_argument("--ticks", type=int, default=3000,
                        help="ticks of the recorded run (3000: the 30 s of closed_loop.py)")
    parser.add_argument("--repeat", type=int, default=1, help="passes over the states")
    args = parser.parse_args(argv)
    print(table(measure(args.scenarios, args.ticks, args.repeat)))


if __name__ == "__main__":
    main()
