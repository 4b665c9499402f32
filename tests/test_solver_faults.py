"""Solver faults: each injected fault falls back along a Fallback chain, or is recovered
without one (docs/solvers.md).

Faulty back-ends are registered in the solver registry inside each test (monkeypatch);
every test checks that the fake was really called and compares the answer with the
next back-end solved directly.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from usm_qp.control.allocation import ThrustAllocator
from usm_qp.errors import ResolutionError, SolverNotFound
from usm_qp.resolutions import HQP, SRMTP, Fallback, WeightedQP
from usm_qp.resolutions.fallback import SRMTP_DAMPING, fallback_chain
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


def chain(cls, first: str, *rest, damping=None, budget_s=None) -> Fallback:
    """Fallback([cls(first), cls(rest[0]), ...]); "srmtp" entries are SRMTP()."""
    kwargs = {} if damping is None else {"damping": damping}
    entries = [SRMTP(damping=SRMTP_DAMPING) if name == "srmtp" else cls(solver=name, **kwargs)
               for name in (first, *rest)]
    return Fallback(entries, budget_s=budget_s)


@pytest.mark.parametrize("kind", sorted(FAULTS))
@pytest.mark.parametrize("cls", [HQP, WeightedQP])
def test_fault_falls_back_to_next_backend(fake, kind, cls):
    stack = mixed_stack()
    direct = cls(solver="proxqp").solve(stack, None)  # also warms proxqp up before the budget
    broken = fake(kind)
    res = chain(cls, "fake", "proxqp", "srmtp", budget_s=_budget(kind))
    sol = res.solve(stack, None)
    assert broken.calls >= 1
    assert sol.info["fallbacks"] == [("fake", FAULTS[kind])]
    assert sol.info["solved_by"] == "proxqp" and not sol.info["over_budget"]
    np.testing.assert_allclose(sol.zeta, direct.zeta, atol=1e-12)
    assert all(lv.status != "recovered" for lv in sol.levels)
    assert [(d.backend, d.reason, d.recovery) for d in sol.degraded] == [
        ("fake", FAULTS[kind], "proxqp")]
    diagnostics = res.diagnostics()
    assert diagnostics["fallbacks"] == {"fake": {FAULTS[kind]: 1}}
    assert diagnostics["answered_by"] == {"proxqp": 1}
    assert diagnostics["degraded_by_reason"] == {FAULTS[kind]: 1}
    assert diagnostics["entries"][1]["ticks"] == 1 and diagnostics["ticks"] == 1


@pytest.mark.parametrize("cls", [HQP, WeightedQP])
def test_chain_ends_in_srmtp(fake, cls):
    stack = mixed_stack()
    first, second = fake("error", "fake"), fake("no solution", "fake2")
    sol = chain(cls, "fake", "fake2", "srmtp", damping=0.0).solve(stack, None)
    assert first.calls == 1 and second.calls == 1
    assert sol.info["fallbacks"] == [("fake", "error"), ("fake2", "no solution")]
    assert sol.info["solved_by"] == "srmtp"
    np.testing.assert_array_equal(sol.zeta, SRMTP(damping=SRMTP_DAMPING).solve(stack, None).zeta)


def test_last_in_chain_recovers(fake):
    """Nothing left to try: the last entry answers with its own recovery (next back-end)."""
    stack = mixed_stack()
    fake("error", "fake")
    last = fake("no solution", "fake2")
    sol = Fallback([HQP(solver="fake"), HQP(solver="fake2")]).solve(stack, None)
    assert last.calls >= 1 and sol.info["solved_by"] == "fake2"
    assert sol.levels[0].status == "recovered"
    assert [(d.backend, d.reason, d.recovery) for d in sol.degraded][:2] == [
        ("fake", "error", "fake2"), ("fake2", "no solution", "daqp")]
    np.testing.assert_allclose(sol.zeta, HQP(solver="daqp").solve(stack, None).zeta,
                               atol=1e-12)


def test_no_chain_recovers_instead_of_skipping(fake):
    broken = fake("error")
    hqp = HQP(solver="fake")
    sol = hqp.solve(mixed_stack(), None)
    assert broken.calls >= 1 and "fallbacks" not in sol.info
    assert sol.levels[0].status == "recovered"
    assert (sol.degraded[0].level, sol.degraded[0].reason, sol.degraded[0].recovery) == (
        0, "error", "daqp")
    np.testing.assert_allclose(sol.zeta, HQP(solver="daqp").solve(mixed_stack(), None).zeta,
                               atol=1e-12)
    diagnostics = hqp.diagnostics()
    assert diagnostics["degraded_ticks"] == 1 and diagnostics["degraded_by_reason"] == {
        "error": 1}
    assert diagnostics["recovered_by"]["daqp"] == len(sol.degraded)
    weighted = WeightedQP(solver="fake")
    answer = weighted.solve(mixed_stack(), None)
    np.testing.assert_allclose(answer.zeta,
                               WeightedQP(solver="daqp").solve(mixed_stack(), None).zeta,
                               atol=1e-10)
    assert {lv.status for lv in answer.levels} == {"recovered"}
    assert weighted.diagnostics()["degraded_by_reason"] == {"error": 1}


def test_budget_alone_keeps_a_late_answer(fake):
    stack = mixed_stack()
    fake("slow")
    sol = Fallback([HQP(solver="fake")], budget_s=BUDGET_S).solve(stack, None)
    assert sol.info["over_budget"] and sol.info["fallbacks"] == []
    np.testing.assert_allclose(sol.zeta, HQP(solver="daqp").solve(stack, None).zeta,
                               atol=1e-12)


def test_fallback_arguments_are_checked(fake):
    fake("error")
    assert "fake" in available_solvers() and get_backend("fake").function is not None
    with pytest.raises(ResolutionError, match="srmtp"):
        Fallback([HQP(solver="daqp"), SRMTP(), HQP(solver="proxqp")])
    with pytest.raises(SolverNotFound, match="nosuch"):
        fallback_chain(HQP(solver="daqp"), ["nosuch"], HQP)
    with pytest.raises(ResolutionError, match="budget_s"):
        Fallback([WeightedQP(solver="daqp"), WeightedQP(solver="proxqp")], budget_s=-1.0)
    with pytest.raises(ResolutionError, match="at least one"):
        Fallback([])
    with pytest.raises(ResolutionError, match="entry 1 is not a Resolution"):
        Fallback([HQP(solver="daqp"), "proxqp"])
    hqp = HQP(solver="daqp")
    with pytest.raises(ResolutionError, match="listed twice"):
        Fallback([hqp, hqp])
    with pytest.raises(ResolutionError, match="list of resolutions"):
        Fallback(hqp)
    sol = Fallback([HQP(solver="fake"), HQP(solver="quadprog")]).solve(mixed_stack(), None)
    assert sol.info["solved_by"] == "quadprog"


def test_fallback_chain_builds_the_scenario_form(fake):
    """fallback_chain: the resolution alone without entries, else a Fallback."""
    first = HQP(solver="daqp")
    assert fallback_chain(first, [], HQP) is first
    fake("error")
    res = fallback_chain(HQP(solver="fake"), ["quadprog", "srmtp"], HQP, damping=0.0,
                         budget_s=0.5)
    assert isinstance(res, Fallback) and res.label == "fake>quadprog>srmtp"
    assert res.budget_s == 0.5 and res.resolutions[-1].damping == SRMTP_DAMPING
    assert res.solve(mixed_stack(), None).info["solved_by"] == "quadprog"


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
