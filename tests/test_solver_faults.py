"""Solver faults: each injected fault falls back along the chain (docs/reliability.md).

Faulty back-ends are registered in the solver registry inside each test (monkeypatch);
every test checks that the fake was really called and compares the answer with the
next back-end solved directly.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from usm_qp.control.allocation import ThrustAllocator
from usm_qp.errors import SolverNotFound, TaskError
from usm_qp.resolutions import HQP, SRMTP, WeightedQP
from usm_qp.resolutions.fallback import SRMTP_DAMPING
from usm_qp.solvers import BACKENDS, Backend, available_solvers, get_backend, solve_qp
from usm_qp.stack import Stack
from usm_qp.tasks import LinearInequality, LinearTask

N = 8
BUDGET_S = 0.05  # per-attempt time budget of the over-budget tests [s]
SLOW_S = 0.1  # how long the slow fake takes per QP [s]


class Fake:
    """A back-end function that fails in one way and counts its calls."""

    def __init__(self, kind: str):
        self.kind, self.calls = kind, 0

    def __call__(self, problem, initvals, **options):
        self.calls += 1
        if self.kind == "error":
            raise RuntimeError("injected failure")
        if self.kind == "no solution":
            return None
        time.sleep(SLOW_S)  # "over budget": right, but late
        return solve_qp(problem, "daqp")


FAULTS = {"error": "error", "no solution": "no solution", "slow": "over budget"}


@pytest.fixture
def fake(monkeypatch):
    """fake(kind, name) registers a faulty back-end ``name`` for this test only."""
    def register(kind: str, name: str = "fake") -> Fake:
        function = Fake(kind)
        monkeypatch.setitem(BACKENDS, name, Backend(name, "", function=function))
        return function
    return register


def mixed_stack(seed: int = 3) -> Stack:
    """An inequality on top that zeta = 0 violates (so a QP runs), then two equalities."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(2, N))
    J = rng.normal(size=(3, N))
    return Stack([LinearInequality(A, [-0.5, -0.5], name="ca"),
                  LinearTask(J, rng.normal(size=3), name="task"),
                  LinearTask(np.eye(N), rng.normal(size=N), name="posture")])


def _budget(kind):
    return BUDGET_S if kind == "slow" else None


@pytest.mark.parametrize("kind", sorted(FAULTS))
@pytest.mark.parametrize("cls", [HQP, WeightedQP])
def test_fault_falls_back_to_next_backend(fake, kind, cls):
    stack = mixed_stack()
    direct = cls(solver="proxqp").solve(stack)  # also warms proxqp up before the budget
    broken = fake(kind)
    res = cls(solver="fake", fallback=("proxqp", "srmtp"), time_budget_s=_budget(kind))
    sol = res.solve(stack)
    assert broken.calls >= 1
    assert sol.info["fallbacks"] == [("fake", FAULTS[kind])]
    assert sol.info["solved_by"] == "proxqp" and not sol.info["over_budget"]
    np.testing.assert_allclose(sol.zeta, direct.zeta, atol=1e-12)
    assert all(lv.status != "solver_failed" for lv in sol.levels)
    assert res.fallback_counts == {("fake", FAULTS[kind]): 1}
    assert res.solved_by == {"proxqp": 1}


@pytest.mark.parametrize("cls", [HQP, WeightedQP])
def test_chain_ends_in_srmtp(fake, cls):
    stack = mixed_stack()
    first, second = fake("error", "fake"), fake("no solution", "fake2")
    sol = cls(solver="fake", fallback=("fake2", "srmtp"), damping=0.0).solve(stack)
    assert first.calls == 1 and second.calls == 1
    assert sol.info["fallbacks"] == [("fake", "error"), ("fake2", "no solution")]
    assert sol.info["solved_by"] == "srmtp"
    np.testing.assert_array_equal(sol.zeta, SRMTP(damping=SRMTP_DAMPING).solve(stack).zeta)


def test_last_in_chain_reports_its_failure(fake):
    """Nothing left to try: the last attempt answers like a resolution without a chain."""
    stack = mixed_stack()
    fake("error", "fake")
    last = fake("no solution", "fake2")
    sol = HQP(solver="fake", fallback=("fake2",)).solve(stack)
    assert last.calls >= 1 and sol.info["solved_by"] == "fake2"
    assert sol.levels[0].status == "solver_failed"


def test_no_chain_keeps_the_old_behaviour(fake):
    broken = fake("error")
    sol = HQP(solver="fake").solve(mixed_stack())
    assert broken.calls >= 1 and "fallbacks" not in sol.info
    assert sol.levels[0].status == "solver_failed"
    weighted = WeightedQP(solver="fake").solve(mixed_stack())
    np.testing.assert_array_equal(weighted.zeta, np.zeros(N))
    assert {lv.status for lv in weighted.levels} == {"solver_failed"}


def test_budget_alone_keeps_a_late_answer(fake):
    stack = mixed_stack()
    fake("slow")
    sol = HQP(solver="fake", time_budget_s=BUDGET_S).solve(stack)
    assert sol.info["over_budget"] and sol.info["fallbacks"] == []
    np.testing.assert_allclose(sol.zeta, HQP(solver="daqp").solve(stack).zeta, atol=1e-12)


def test_fallback_arguments_are_checked(fake):
    fake("error")
    assert "fake" in available_solvers() and get_backend("fake").function is not None
    with pytest.raises(TaskError, match="srmtp"):
        HQP(solver="daqp", fallback=("srmtp", "proxqp"))
    with pytest.raises(SolverNotFound, match="nosuch"):
        HQP(solver="daqp", fallback=("nosuch",))
    with pytest.raises(TaskError, match="time_budget_s"):
        WeightedQP(solver="daqp", fallback=("proxqp",), time_budget_s=-1.0)
    sol = HQP(solver="fake", fallback=(HQP(solver="quadprog"),)).solve(mixed_stack())
    assert sol.info["solved_by"] == "quadprog"


@pytest.mark.parametrize("kind", ["error", "no solution"])
def test_allocator_degrades_to_pinv_and_clip(fake, robot, kind):
    fake(kind)
    q = robot.neutral()
    q[7:] = np.radians([20, -10, 15, 5, -20, 10, -5, 15])
    T = robot.thruster_matrix(q)
    tau = np.array([150.0, 10.0, -5.0, 0.0, 3.0, 2.0])  # beyond the thrust limits
    allocator = ThrustAllocator("qp", solver="fake")
    result = allocator.allocate(T, tau)
    reference = ThrustAllocator("pinv")
    np.testing.assert_array_equal(result.u, np.clip(reference.pinv(T, tau), -40.0, 40.0))
    assert result.fallback == f"fake: {kind}" and allocator.fallbacks == {f"fake: {kind}": 1}
    feasible = allocator.allocate(T, T @ np.full(7, 5.0))  # exact, no QP needed
    assert feasible.fallback is None and feasible.error < 1e-9


def test_closed_loop_keeps_running_on_fallbacks(fake):
    from usm_qp.paths import TASKS_DIR
    from usm_qp.scenarios import load_scenario
    from usm_qp.scenarios.runner import run_scenario

    broken = fake("error")
    scenario = load_scenario(TASKS_DIR / "thruster_failure.toml",
                             sets=["resolution=\"weighted\"", "resolution_solver=\"fake\"",
                                   "resolution_fallback=[\"proxqp\"]", "duration_s=2.0",
                                   "faults.thrusters=[]"])
    result = run_scenario(scenario)
    ticks = len(result.log.t)
    assert ticks == 200 and broken.calls == ticks
    fallbacks = result.metrics["solver_fallbacks"]
    assert fallbacks["count"] == ticks and fallbacks["by_reason"] == {"error": ticks}
    assert fallbacks["by_backend"] == {"fake": ticks} and fallbacks["solved_by"] == {
        "proxqp": ticks}
    assert np.isfinite(result.log.q).all()
