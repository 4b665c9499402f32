"""Micro benchmark: per-tick time of kinematics + a 4-level stack, SRMTP vs HQP vs pink.

Each case is a named tick ``q -> zeta`` that includes the kinematics (``robot.state``),
building the rows and solving. The stack: (1) collision-like inequalities as raw
``LinearInequality`` rows (velocity dampers on cap_e, cap_b, cap_r; the one on cap_e
blocks part of the end-effector motion, so HQP really solves QPs), (2) end-effector
position, (3) rear position, (4) posture. pink solves the equivalent three tasks (no
priorities, no collision rows; its default joint limits) in one weighted QP.

    .venv/bin/python benchmarks/micro.py [--ticks 300] [--out docs/benchmarks.md]

A new timing (e.g. with real collision distances) is one more entry in ``cases()``.
"""

from __future__ import annotations

import argparse
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from usm_qp import DEFAULT_ROBOT, Robot
from usm_qp.resolutions import HQP, SRMTP, WeightedQP
from usm_qp.solvers import available_solvers
from usm_qp.stack import Stack
from usm_qp.tasks import FramePosition, JointPosture, LinearInequality

ROOT = Path(__file__).resolve().parents[1]
CAPS = ("cap_e", "cap_b", "cap_r")
Tick = Callable[[np.ndarray], np.ndarray]
DAMPER_RATES = np.array([0.05, 0.5, 0.5])  # xi (d - d_s) / (d_i - d_s) per CAP [m/s]


@dataclass(frozen=True)
class Case:
    """A named per-tick function and what it is compared against."""

    name: str
    make: Callable[[Robot, dict], Tick]
    group: str  # "kinematics", "usm-qp" or "pink"


def goals(robot: Robot, q: np.ndarray) -> dict:
    """Targets near the current configuration: EE forward-left, rear sideways."""
    state = robot.state(q)
    return {"ee": state.position("end_effector") + [0.3, 0.2, -0.1],
            "rear": state.position("rear") + [0.0, -0.2, 0.1]}


def collision_rows(state, ee_goal) -> LinearInequality:
    """Velocity dampers n^T J_p zeta >= -xi (d - d_s) / (d_i - d_s), one per CAP."""
    robot = state.robot
    rows = np.empty((len(CAPS), robot.nv))
    for i, cap in enumerate(CAPS):
        fid = robot.frame_id(cap)
        p = state.data.oMf[fid].translation
        n = p - ee_goal if cap == "cap_e" else np.array([0.0, (-1.0) ** i, 0.0])
        n = n / np.linalg.norm(n)  # from the "obstacle" to the CAP
        rows[i] = -n @ state.frame_jacobian(fid, "world")[:3]  # -d_dot per unit zeta
    return LinearInequality(rows, DAMPER_RATES, name="collision")


def usm_tick(resolution, diagnostics: bool = False) -> Callable[[Robot, dict], Tick]:
    """The usm-qp tick; its resolution's own solve times are kept in ``tick.solve_s``."""

    def make(robot: Robot, goal: dict) -> Tick:
        ee = FramePosition(robot, "end_effector", goal["ee"], gain=1.0)
        rear = FramePosition(robot, "rear", goal["rear"], gain=1.0)
        posture = JointPosture(robot, gain=0.1)
        solve_s: list[float] = []

        def tick(q):
            state = robot.state(q)
            stack = Stack([collision_rows(state, goal["ee"]), ee, rear, posture])
            sol = resolution.solve(stack, state)
            if diagnostics:
                sol.levels  # noqa: B018 (computed on first access)
            solve_s.append(sol.time_s)
            return sol.zeta

        tick.solve_s = solve_s
        return tick

    return make


def kinematics_tick(robot: Robot, goal: dict) -> Tick:
    """Only robot.state(q): the kinematics every usm-qp case includes."""
    return lambda q: robot.state(q).q


def pink_tick(solver: str) -> Callable[[Robot, dict], Tick]:
    """pink's tick: Configuration.update (its kinematics) + solve_ik on the three tasks."""
    def make(robot: Robot, goal: dict) -> Tick:
        import pinocchio as pin
        from pink import Configuration, solve_ik
        from pink.tasks import FrameTask, PostureTask

        config = Configuration(robot.model, robot.model.createData(), robot.neutral())
        ee = FrameTask("end_effector", position_cost=1.0, orientation_cost=0.0)
        rear = FrameTask("rear", position_cost=1.0, orientation_cost=0.0)
        posture = PostureTask(cost=1e-2)
        ee.set_target(pin.SE3(np.eye(3), goal["ee"]))
        rear.set_target(pin.SE3(np.eye(3), goal["rear"]))
        posture.set_target(robot.neutral())
        tasks = [ee, rear, posture]

        def tick(q):
            config.update(q)  # pink's forward kinematics
            return solve_ik(config, tasks, dt=1.0, solver=solver, safety_break=False)

        return tick

    return make


def cases() -> list[Case]:
    """Every timed case; add a row by appending a Case."""
    out = [Case("kinematics only (robot.state)", kinematics_tick, "kinematics"),
           Case("SRMTP (eq. 3.5, damping 1e-3)", usm_tick(SRMTP(damping=1e-3)), "usm-qp")]
    solvers = available_solvers()
    out += [Case(f"HQP {s}", usm_tick(HQP(solver=s)), "usm-qp") for s in solvers]
    out.append(Case("HQP proxqp via qpsolvers (no native API, no warm start)",
                    usm_tick(HQP(solver="proxqp", eps_abs=1e-10, eps_rel=0.0)), "usm-qp"))
    out.append(Case("HQP daqp via qpsolvers (no native API)",
                    usm_tick(HQP(solver="daqp", primal_tol=1e-9)), "usm-qp"))
    out.append(Case("HQP daqp, reading .levels diagnostics",
                    usm_tick(HQP(solver="daqp"), diagnostics=True), "usm-qp"))
    out.append(Case("WeightedQP daqp (one QP, like pink)", usm_tick(WeightedQP(solver="daqp")),
                    "usm-qp"))
    try:
        import pink  # noqa: F401
    except ImportError:
        return out
    out += [Case(f"pink solve_ik {s}", pink_tick(s), "pink")
            for s in ("daqp", "quadprog", "proxqp") if s in solvers]
    return out


def median_ticks(ticks: list[Tick], qs: list[np.ndarray], n: int, rounds: int = 10) -> list[float]:
    """Median wall time [s] of one tick per case; the cases take turns in ``rounds``
    batches so that a load change on the machine hits them all alike."""
    for tick in ticks:  # warm-up (first QP workspaces, caches)
        for q in qs[:5]:
            tick(q)
    times: list[list[float]] = [[] for _ in ticks]
    per_round = max(1, n // rounds)
    for r in range(rounds):
        for tick, out in zip(ticks, times, strict=True):
            for i in range(per_round):
                q = qs[(r * per_round + i) % len(qs)]
                t0 = time.perf_counter()
                tick(q)
                out.append(time.perf_counter() - t0)
    return [float(np.median(t)) for t in times]


def table(rows: list[tuple[Case, float, float | None]]) -> str:
    """The Markdown table: median tick, its solve part, ratio to the fastest pink case."""
    pink = [t for c, t, _ in rows if c.group == "pink"]
    ref = min(pink) if pink else None
    lines = ["| case | median per tick [us] | of which solve [us] | vs best pink |",
             "|---|---:|---:|---:|"]
    for case, t, solve in rows:
        ratio = f"{t / ref:.2f}x" if ref else "-"
        solve_us = f"{1e6 * solve:.1f}" if solve is not None else "-"
        lines.append(f"| {case.name} | {1e6 * t:.1f} | {solve_us} | {ratio} |")
    return "\n".join(lines)


def main() -> None:
    """Time every case and write docs/benchmarks.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=300)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "benchmarks.md")
    args = parser.parse_args()

    robot = Robot.from_mjcf(DEFAULT_ROBOT)
    rng = np.random.default_rng(2018)
    q0 = robot.neutral()
    q0[7:] = rng.uniform(-0.3, 0.3, robot.n_joints)
    goal = goals(robot, q0)
    qs = []
    for _ in range(20):  # small perturbations around q0, as in a control loop
        q = q0.copy()
        q[7:] += rng.uniform(-0.02, 0.02, robot.n_joints)
        qs.append(q)
    all_cases = cases()
    ticks = [case.make(robot, goal) for case in all_cases]
    medians = median_ticks(ticks, qs, args.ticks)
    solves = [float(np.median(t.solve_s)) if getattr(t, "solve_s", None) else None
              for t in ticks]
    rows = list(zip(all_cases, medians, solves, strict=True))
    text = table(rows)
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        "# Micro benchmark: one IK tick\n\n"
        "Kinematics (robot.state) + building the rows + solving, median over "
        f"{args.ticks} ticks, on {platform.processor() or platform.machine()} "
        f"(Python {platform.python_version()}). Stack: collision-like inequalities "
        "(3 velocity-damper rows, one active), end-effector position, rear position, "
        "posture. pink solves the same three equality tasks as one weighted QP "
        "(no collision rows, its default joint limits). 'of which solve' is the "
        "resolution's own time (Solution.time_s), without kinematics and row building; "
        "per-level diagnostics are computed only when `.levels` is read.\n\n"
        f"{text}\n\nRegenerate with:\n\n    .venv/bin/python benchmarks/micro.py\n"
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
