"""Micro benchmark: per-tick time of kinematics + a 4-level stack, SRMTP vs HQP vs pink.

Every IK case is a named tick ``q -> zeta`` that includes the kinematics (the state is
updated in place, ``robot.state(q, out=state)``, unless the case says "fresh"),
evaluating the stack's rows and solving. The stack, built once as a controller would:
(1) collision-like inequalities (velocity dampers on cap_e, cap_b, cap_r, recomputed
from the state every tick; the one on cap_e blocks part of the end-effector motion, so
HQP really solves a QP and SRMTP activates a row), (2) end-effector position, (3) rear
position, (4) posture. pink solves the equivalent three tasks (no priorities, no
collision rows; its default joint limits) in one weighted QP; its tick is
``Configuration.update`` (its kinematics) + ``solve_ik``. The collision step is
``World.distances`` (3 CAPs + 9 modules vs ``robots/scenes/course.xml``), from an
already computed state, on the configurations of ``benchmarks/collision.py``.

    .venv/bin/python benchmarks/micro.py [--ticks 3000] [--out docs/benchmarks.md]

It rewrites its own section of the page (between the markers of
``benchmarks/micro_report.py``) and leaves the rest as it is.

A new timing is one more entry in ``cases()``. Every case runs in the same process, the
cases taking turns in rounds, so a load change on the machine hits them all alike.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from usm_qp import DEFAULT_ROBOT, Robot
from usm_qp.collision import World
from usm_qp.paths import SCENES_DIR
from usm_qp.resolutions import HQP, SRMTP, WeightedQP
from usm_qp.solvers import available_solvers
from usm_qp.stack import Stack
from usm_qp.tasks import FramePosition, JointPosture, LinearInequality, Task, TaskKind, TaskRows

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
import micro_report  # noqa: E402 - the page's text and tables, beside this script

CAPS = ("cap_e", "cap_b", "cap_r")
Tick = Callable[[object], object]
DAMPER_RATES = np.array([0.05, 0.5, 0.5])  # xi (d - d_s) / (d_i - d_s) per CAP [m/s]
INFLUENCE = 1.0  # d_i of the collision step [m]


@dataclass(frozen=True)
class Case:
    """A named per-tick function, its group and the inputs it is timed on."""

    name: str
    make: Callable[[Robot, dict], Tick]
    group: str  # "kinematics", "srmtp", "hqp", "weighted", "pink", "collision"
    inputs: str = "q"  # "q": IK configurations; "course": states on the obstacle course


def goals(robot: Robot, q: np.ndarray) -> dict:
    """Targets near the current configuration: EE forward-left, rear sideways."""
    state = robot.state(q)
    return {"ee": state.position("end_effector") + [0.3, 0.2, -0.1],
            "rear": state.position("rear") + [0.0, -0.2, 0.1]}


def _damper_jacobian(state, fids, ee_goal) -> np.ndarray:
    """-n^T J_p per CAP (3 x nv): n from the "obstacle" to the CAP.

    cap_e's obstacle sits at ee_goal; cap_b's and cap_r's normals are world -y and +y.
    """
    rows = np.empty((len(fids), state.robot.nv))
    n = state.data.oMf[fids[0]].translation - ee_goal
    n /= np.sqrt(n @ n)
    rows[0] = -n @ state.frame_jacobian(fids[0], "world")[:3]  # -d_dot per unit zeta
    rows[1] = state.frame_jacobian(fids[1], "world")[1]  # n = (0, -1, 0)
    rows[2] = -state.frame_jacobian(fids[2], "world")[1]  # n = (0, 1, 0)
    return rows


class DamperRows(Task):
    """Velocity dampers ``-n^T J_p zeta <= rate`` on the three CAPs, from the state."""

    def __init__(self, robot: Robot, ee_goal: np.ndarray, name: str = "collision"):
        super().__init__(name, TaskKind.INEQUALITY)
        self.ee_goal = np.asarray(ee_goal, dtype=float)
        self.fids = [robot.frame_id(c) for c in CAPS]
        self._lower = np.full(len(CAPS), -np.inf)

    def rows(self, state) -> TaskRows:
        """``-n^T J_p zeta <= DAMPER_RATES`` at ``state``."""
        J = _damper_jacobian(state, self.fids, self.ee_goal)
        return TaskRows(self.name, J, self._lower, DAMPER_RATES, self.kind)


def usm_tick(resolution, diagnostics: bool = False,
             fresh: bool = False) -> Callable[[Robot, dict], Tick]:
    """The usm-qp tick; the resolution's own solve times are kept in ``tick.solve_s``.

    ``fresh``: the tick as written before state reuse: a new ``robot.state(q)`` and a
    new Stack (collision rows as a LinearInequality) every tick.
    """

    def make(robot: Robot, goal: dict) -> Tick:
        ee = FramePosition(robot, "end_effector", goal["ee"], gain=1.0)
        rear = FramePosition(robot, "rear", goal["rear"], gain=1.0)
        posture = JointPosture(robot, gain=0.1)
        stack = Stack([DamperRows(robot, goal["ee"]), ee, rear, posture])
        fids = [robot.frame_id(c) for c in CAPS]
        state = robot.state(robot.neutral())
        solve_s: list[float] = []

        def tick(q):
            if fresh:
                st = robot.state(q)
                rows = LinearInequality(_damper_jacobian(st, fids, goal["ee"]), DAMPER_RATES,
                                        name="collision")
                sol = resolution.solve(Stack([rows, ee, rear, posture]), st)
            else:
                sol = resolution.solve(stack, robot.state(q, out=state))
            if diagnostics:
                sol.levels  # noqa: B018 (computed on first access)
            solve_s.append(sol.time_s)
            return sol.zeta

        tick.solve_s = solve_s
        return tick

    return make


def kinematics_tick(reuse: bool) -> Callable[[Robot, dict], Tick]:
    """Only the kinematics every usm-qp case includes: fresh or updated in place."""

    def make(robot: Robot, goal: dict) -> Tick:
        if not reuse:
            return lambda q: robot.state(q)
        state = robot.state(robot.neutral())
        return lambda q: robot.state(q, out=state)

    return make


def rows_tick(robot: Robot, goal: dict) -> Tick:
    """Kinematics (reused state) + Stack.evaluate of the benchmark stack, no solve."""
    ee = FramePosition(robot, "end_effector", goal["ee"], gain=1.0)
    rear = FramePosition(robot, "rear", goal["rear"], gain=1.0)
    stack = Stack([DamperRows(robot, goal["ee"]), ee, rear, JointPosture(robot, gain=0.1)])
    state = robot.state(robot.neutral())
    return lambda q: stack.evaluate(robot.state(q, out=state))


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


def collision_tick(robot: Robot, goal: dict) -> Tick:
    """One collision step from a computed state: broad + narrow phase + Jacobian rows."""
    world = _course_world()
    return lambda state: world.distances(state, influence=INFLUENCE)


def _course_world() -> World:
    return World.from_mjcf(SCENES_DIR / "course.xml")


def _collision_benchmark():
    spec = importlib.util.spec_from_file_location("collision_benchmark",
                                                  ROOT / "benchmarks" / "collision.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def cases() -> list[Case]:
    """Every timed case; add a row by appending a Case."""
    solvers = available_solvers()
    out = [Case("kinematics, fresh state (robot.state(q))", kinematics_tick(False),
                "kinematics"),
           Case("kinematics, reused state (robot.state(q, out=state))", kinematics_tick(True),
                "kinematics"),
           Case("kinematics + Stack.evaluate (rows, no solve)", rows_tick, "rows"),
           Case("SRMTP (eq. 3.5, damping 1e-3)", usm_tick(SRMTP(damping=1e-3)), "srmtp"),
           Case("SRMTP, fresh state + stack rebuilt per tick",
                usm_tick(SRMTP(damping=1e-3), fresh=True), "srmtp"),
           Case("SRMTP, numpy reference (kernel=\"numpy\")",
                usm_tick(SRMTP(damping=1e-3, kernel="numpy")), "srmtp-reference")]
    out += [Case(f"HQP {s}", usm_tick(HQP(solver=s)), "hqp") for s in solvers]
    if "daqp" in solvers:
        out += [Case("HQP daqp, numpy reference (kernel=\"numpy\")",
                     usm_tick(HQP(solver="daqp", kernel="numpy")), "hqp-reference"),
                Case("HQP daqp, fresh state + stack rebuilt per tick",
                     usm_tick(HQP(solver="daqp"), fresh=True), "hqp-variant"),
                Case("HQP daqp via qpsolvers (no native API)",
                     usm_tick(HQP(solver="daqp", primal_tol=1e-9)), "hqp-variant"),
                Case("HQP daqp, reading .levels diagnostics",
                     usm_tick(HQP(solver="daqp"), diagnostics=True), "hqp-variant"),
                Case("WeightedQP daqp (one QP, like pink)",
                     usm_tick(WeightedQP(solver="daqp")), "weighted")]
    if "proxqp" in solvers:
        out.append(Case("HQP proxqp via qpsolvers (no native API, no warm start)",
                        usm_tick(HQP(solver="proxqp", eps_abs=1e-10, eps_rel=0.0)),
                        "hqp-variant"))
    out.append(Case("collision step (3 CAPs + 9 modules vs course.xml, d_i = 1 m)",
                    collision_tick, "collision", inputs="course"))
    try:
        import pink  # noqa: F401
    except ImportError:
        return out
    out += [Case(f"pink solve_ik {s}", pink_tick(s), "pink")
            for s in ("daqp", "quadprog", "proxqp") if s in solvers]
    return out


def median_ticks(ticks: list[Tick], inputs: list[list], n: int,
                 rounds: int = 10) -> list[float]:
    """Median wall time [s] of one tick per case (``inputs[i]`` feeds ``ticks[i]``); the
    cases take turns in ``rounds`` batches so that a load change hits them all alike."""
    for tick, xs in zip(ticks, inputs, strict=True):  # warm-up (QP workspaces, caches)
        for x in xs[:5]:
            tick(x)
        if hasattr(tick, "solve_s"):
            tick.solve_s.clear()
    times: list[list[float]] = [[] for _ in ticks]
    per_round = max(1, n // rounds)
    perf = time.perf_counter
    for r in range(rounds):
        for tick, xs, out in zip(ticks, inputs, times, strict=True):
            for i in range(per_round):
                x = xs[(r * per_round + i) % len(xs)]
                t0 = perf()
                tick(x)
                out.append(perf() - t0)
    return [float(np.median(t)) for t in times]


def main(argv: list[str] | None = None) -> None:
    """Time every case and write docs/benchmarks.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=3000)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "benchmarks.md")
    args = parser.parse_args(argv)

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
    course = []
    if any(c.inputs == "course" for c in all_cases):
        course_qs = _collision_benchmark().configurations(robot, _course_world(), 20)
        course = [robot.state(q) for q in course_qs]
    ticks = [case.make(robot, goal) for case in all_cases]
    inputs = [course if case.inputs == "course" else qs for case in all_cases]
    medians = median_ticks(ticks, inputs, args.ticks)
    solves = [float(np.median(t.solve_s)) if getattr(t, "solve_s", None) else None
              for t in ticks]
    rows = list(zip(all_cases, medians, solves, strict=True))
    section = micro_report.page(rows, args.ticks)
    print(micro_report.table(rows))
    print(micro_report.targets(rows))
    micro_report.write_section(args.out, section)
    print(f"wrote the micro-benchmark section of {args.out}")


if __name__ == "__main__":
    main()
