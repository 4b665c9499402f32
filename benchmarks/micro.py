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

A new timing is one more entry in ``cases()``. Every case runs in the same process, the
cases taking turns in rounds, so a load change on the machine hits them all alike.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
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

    kind = TaskKind.INEQUALITY

    def __init__(self, robot: Robot, ee_goal: np.ndarray, name: str = "collision"):
        self.name, self.ee_goal = name, np.asarray(ee_goal, dtype=float)
        self.fids = [robot.frame_id(c) for c in CAPS]
        self._lower = np.full(len(CAPS), -np.inf)

    def rows(self, state=None) -> TaskRows:
        """``-n^T J_p zeta <= DAMPER_RATES`` at ``state``."""
        J = _damper_jacobian(state, self.fids, self.ee_goal)
        return TaskRows.trusted(self.name, J, self._lower, DAMPER_RATES, self.kind)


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
                usm_tick(SRMTP(damping=1e-3), fresh=True), "srmtp")]
    out += [Case(f"HQP {s}", usm_tick(HQP(solver=s)), "hqp") for s in solvers]
    if "daqp" in solvers:
        out += [Case("HQP daqp, fresh state + stack rebuilt per tick",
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


def targets(rows: list[tuple[Case, float, float | None]]) -> str:
    """Issue 3 and 4's acceptance checks, read off the same run."""
    def best(group):
        found = [(t, s, c) for c, t, s in rows if c.group == group]
        return min(found, key=lambda x: x[0]) if found else None

    lines = []
    pink, hqp, srmtp, coll = best("pink"), best("hqp"), best("srmtp"), best("collision")
    if pink and hqp:
        ratio = hqp[0] / pink[0]
        lines.append(f"- Issue 3, HQP <= 1.0x pink: best HQP ({hqp[2].name}) "
                     f"{1e6 * hqp[0]:.1f} us per tick vs {pink[2].name} {1e6 * pink[0]:.1f} us"
                     f" = {ratio:.2f}x: {'met' if ratio <= 1.0 else 'missed'}.")
    if srmtp:
        t, s, _ = srmtp
        lines.append(f"- Issue 3, SRMTP <= 50 us: the solve (Solution.time_s) {1e6 * s:.1f} us "
                     f"({'met' if s <= 50e-6 else 'missed'}); the full tick (kinematics + rows"
                     f" + solve) {1e6 * t:.1f} us ({'met' if t <= 50e-6 else 'missed'}).")
    if coll:
        lines.append(f"- Issue 4, collision step <= 30 us: {1e6 * coll[0]:.1f} us "
                     f"({'met' if coll[0] <= 30e-6 else 'missed'}).")
    kin, rows_ = best("kinematics"), best("rows")
    if kin and rows_ and hqp and srmtp:
        lines.append(
            f"- Where an IK tick goes: kinematics {1e6 * kin[0]:.1f} us (reused state), "
            f"kinematics + rows {1e6 * rows_[0]:.1f} us, HQP solve {1e6 * hqp[1]:.1f} us, "
            f"SRMTP solve {1e6 * srmtp[1]:.1f} us; the HQP tick costs "
            f"{1e6 * (hqp[0] - rows_[0] - hqp[1]):.1f} us more than kinematics + rows + "
            "solve timed apart (Solution bookkeeping, and more Python code per tick than "
            "stays hot in the CPU caches).")
    return "\n".join(lines)


WHY = """## What dominates, and what was done about it

Every matrix here is at most 14 wide, so in numpy a tick was a few dozen calls whose
cost is their ~1 us call overhead, not their arithmetic (this page before the compiled
kernels: HQP daqp 127.8 us = 1.31x pink, SRMTP 120.2 us, collision step 56 us; before
the capsule broad phase: collision step 30.2 us). The hot paths now run compiled (numba,
`usm_qp/jit.py`), one call per tick or per QP:

- **SRMTP** (`usm_qp/resolutions/kernels.py: srmtp_solve`): the whole eq. 3.5 cascade
  with the eq. 4.19 activation restart in one call. The augmented projectors are kept as
  matrices, N_k = N_(k-1) - R R^T with R an orthonormal basis of the row space of
  J_k N_(k-1), from a one-sided Jacobi SVD of the (14 x 3) transpose: ~1 us, where
  LAPACK's gesdd costs ~2 us of fixed overhead even on a 3 x 3 and ~4 us on 3 x 13.
- **HQP** (`hqp_step`): the cascade runs compiled and returns only to hand a level's QP
  to the back-end (here one daqp call, at the end-effector level that the collision row
  blocks) and resume. Null-space bases: Householder QR of J^T (complete Q) and a Jacobi
  SVD of the small triangle; the posture level's 8 x 8 rank-7 least squares is a Jacobi
  SVD (~6 us; gesdd ~9 us).
- **Rows**: `Stack.evaluate` packs every task's rows in one concatenation (J, then both
  bounds) with the per-shape layout (equality flags, level offsets) cached; LevelRows are
  built only when read (reports, the weighted QP). FramePosition and JointPosture build
  their rows in one step.
- **Collision step** (`usm_qp/collision/kernels.py`): the broad phase (bounding sphere
  vs AABB, then the collider's capsule vs the obstacle geom's bounding capsule, a
  segment-segment distance) writes Pinocchio's active-pair mask directly, and hands Coal
  only pairs truly within d_i here (372 for 372 on these configurations; the sphere-AABB
  test alone handed 447); one `gather` kernel reads Coal's results in place (the verified
  memory map), fixes degenerate normals and writes every field of `Distances`, Jacobian
  rows included, into one array. What is left is Coal's narrow phase,
  `pin.computeDistances` on ~19 pairs: ~1 us per capsule-cylinder GJK at tolerance 1e-9,
  GJK started from the shapes' bounding-box centres (deterministic; Pinocchio's default
  cached guesses made a repeated configuration read twice as fast but the answers depend
  on what ran before). Without any pair within d_i the step costs ~4.5 us; the figures
  behind these lines: `benchmarks/collision_facts.py`, docs/collision.md.
- **Not used**: the eigenvalues of the Gram matrix J J^T (they square the condition
  number, so the rank cut at 1e-9 sigma_max cannot be read off them) and LAPACK's
  `dgelsy` (its rank cut is relative and estimated, unlike RANK_TOL * max(1, sigma_max)
  on singular values). The Jacobi and Householder routines are checked against numpy's
  SVD in tests/test_kernels.py."""


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} logical cores (shared, noisy), Python "
            f"{platform.python_version()}, numpy {np.__version__}")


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
    text, checks = table(rows), targets(rows)
    print(text)
    print(checks)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        "# Micro benchmark: one IK tick\n\n"
        f"Median over {args.ticks} ticks per case, every case in the same run, taking turns "
        f"in 10 rounds, on {_machine()}. Single-threaded BLAS is not forced; numbers "
        "move by +-10 % between runs on this machine, compare rows of one table only.\n\n"
        "**What is measured.** 'median per tick' is the whole tick `q -> zeta`: the "
        "kinematics (`robot.state(q, out=state)`, i.e. FK + every joint Jacobian, updated "
        "in place), evaluating the stack's rows (`Stack.evaluate`), and the resolution. "
        "'of which solve' is the resolution's own time (`Solution.time_s`), without "
        "kinematics and row building; per-level diagnostics are computed only when "
        "`.levels` is read. The stack: collision-like inequalities (3 velocity-damper rows "
        "from the state, one of which blocks the end effector, so HQP solves a QP and "
        "SRMTP activates a row), end-effector position, rear position, posture. pink "
        "(`Configuration.update` + `solve_ik`) solves the same three equality tasks as one "
        "weighted QP (no collision rows, its default joint limits). 'fresh state + stack "
        "rebuilt' is the tick as the previous version of this script wrote it (a new "
        "`robot.state(q)`, whose `createData` alone costs ~25 us, and a new Stack per "
        "tick). The collision step is `World.distances(state, influence=1.0)` for 3 CAPs + "
        "9 module capsules against the 8 cylinders of `robots/scenes/course.xml`, from an "
        "already computed state, on the 20 configurations of `benchmarks/collision.py` "
        "(broad phase, Coal narrow phase, Jacobian rows).\n\n"
        f"{text}\n\n## Targets (issues 3 and 4), from this run\n\n{checks}\n\n"
        f"{WHY}\n\n"
        "Regenerate with:\n\n    .venv/bin/python benchmarks/micro.py\n"
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
