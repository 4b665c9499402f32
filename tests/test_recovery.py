"""No silent skips: a level whose back-end fails is recovered, in the documented order,
and a back-end that answers NaN or an infeasible point has failed (docs/solvers.md).

Faulty back-ends are registered inside each test (monkeypatch); each test checks that
the fake really ran and compares the recovered answer with an independent computation.
"""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers

from usm_qp.resolutions import HQP, hqp_reference, recovery
from usm_qp.resolutions.recovery import activation_solve
from usm_qp.solvers import BACKENDS, Backend, solve_qp
from usm_qp.stack import Stack
from usm_qp.tasks import LinearInequality, LinearTask

N = 8


def blocked_stack(seed: int = 5) -> Stack:
    """Inequalities that zeta = 0 violates (a QP at level 0), then two equality levels."""
    rng = np.random.default_rng(seed)
    return Stack([LinearInequality(rng.normal(size=(3, N)), [-0.4, -0.3, 0.2], name="ca"),
                  LinearTask(rng.normal(size=(3, N)), rng.normal(size=3), name="task"),
                  LinearTask(np.eye(N), rng.normal(size=N), name="posture")])


class Fake:
    """A back-end that answers badly in one way (or well, when ``retry`` settings)."""

    def __init__(self, kind: str):
        self.kind, self.calls = kind, 0

    def __call__(self, problem, initvals, **options):
        self.calls += 1
        x = solve_qp(problem, "quadprog")
        if options.get("cold"):
            return x
        if self.kind == "nan":
            return np.full_like(x, np.nan)
        if self.kind == "infeasible" and problem.G is not None:  # row 0 beyond its bound
            g = problem.G[0]
            return x + (problem.h[0] - g @ x + 1.0) * g / (g @ g)
        raise RuntimeError("injected failure")


@pytest.fixture
def fake(monkeypatch):
    def register(kind: str, name: str = "fake", retry: dict | None = None) -> Fake:
        function = Fake(kind)
        monkeypatch.setitem(BACKENDS, name, Backend(name, "", retry=retry, function=function))
        return function
    return register


@pytest.mark.parametrize("kind", ["nan", "infeasible"])
def test_a_bad_answer_is_a_failure(fake, kind):
    broken = fake(kind)
    sol = HQP(solver="fake").solve(blocked_stack(), None)
    assert broken.calls >= 1
    assert sol.degraded and {d.reason for d in sol.degraded} == {"invalid answer"}
    assert {d.recovery for d in sol.degraded} == {"daqp"}
    np.testing.assert_allclose(sol.zeta, HQP(solver="daqp").solve(blocked_stack(), None).zeta,
                               atol=1e-10)
    assert np.all(np.isfinite(sol.zeta))


def test_cold_retry_comes_first(fake):
    """A back-end whose retry settings work: answered by itself, recorded as a retry."""
    broken = fake("error", retry={"cold": True})
    hqp = HQP(solver="fake")
    sol = hqp.solve(blocked_stack(), None)
    assert broken.calls >= 2 and sol.degraded
    assert {(d.backend, d.reason, d.recovery) for d in sol.degraded} == {
        ("fake", "error", "cold retry")}
    np.testing.assert_allclose(sol.zeta, HQP(solver="quadprog").solve(blocked_stack(), None)
                               .zeta, atol=1e-10)
    assert hqp.diagnostics()["recovered_by"] == {"cold retry": len(sol.degraded)}


def test_activation_rule_last(fake, monkeypatch):
    """Neither the back-end nor the next one: the level QP by the activation rule, which
    here is computed by hand on the reference cascade and compared."""
    fake("error")
    fake("error", "fake2")
    monkeypatch.setattr(recovery, "RECOVERY_SOLVERS", ("fake2",))
    stack = blocked_stack()
    sol = HQP(solver="fake").solve(stack, None)
    assert {d.recovery for d in sol.degraded} == {"activation"}
    rows = stack.evaluate(None)
    zeta, ranks = np.empty(N), np.empty(len(rows), dtype=np.int64)
    ws = hqp_reference.workspace(rows.dim, N)
    hqp_reference.start(ws, rows.J, rows.lower, rows.upper, rows.equality, rows.offsets,
                        0.0, zeta, ranks)
    for k in range(len(rows)):
        if hqp_reference.needs_qp(ws, k):
            hqp_reference.accept(ws, activation_solve(*hqp_reference.level_qp(ws)))
    np.testing.assert_allclose(sol.zeta, zeta, atol=1e-8)
    assert sol.levels[0].status == "recovered"
    assert sol.levels[0].residual < 1e-8  # the activated rows hold: level 0 is met


@pytest.mark.parametrize("seed", range(20))
def test_activation_solve_where_it_is_exact(seed):
    """A strictly convex QP with box rows around its unconstrained minimiser: the
    activation rule's answer is feasible, and optimal whenever the rows it activated are
    the optimal active set (checked against quadprog's optimum by its objective)."""
    rng = np.random.default_rng(seed)
    n = 6
    M = rng.normal(size=(n, n))
    H, c = M @ M.T + 0.1 * np.eye(n), rng.normal(size=n)
    free = np.linalg.solve(H, -c)
    C = np.eye(n)
    lower, upper = free - rng.uniform(-0.5, 1.0, n), free + rng.uniform(-0.5, 1.0, n)
    lower, upper = np.minimum(lower, upper), np.maximum(lower, upper)
    x = activation_solve(H, c, C, lower, upper)
    assert np.all(x >= lower - 1e-9) and np.all(x <= upper + 1e-9)
    exact = qpsolvers.solve_qp(H, c, np.vstack([C, -C]), np.concatenate([upper, -lower]),
                               solver="quadprog")

    def objective(v):
        return 0.5 * v @ H @ v + c @ v

    assert objective(x) >= objective(exact) - 1e-9  # never better than the optimum
    def bounds_met(v):  # which rows sit at which bound
        return np.abs(v - lower) < 1e-9, np.abs(v - upper) < 1e-9
    if all(np.array_equal(a, b) for a, b in zip(bounds_met(x), bounds_met(exact),
                                                strict=True)):
        np.testing.assert_allclose(x, exact, atol=1e-8)


def test_recover_false_raises_instead(fake):
    """What a Fallback asks of its entries but the last: the failure, with its level."""
    from usm_qp.resolutions.base import LevelQPError

    fake("error")
    with pytest.raises(LevelQPError, match="level 0") as e:
        HQP(solver="fake").solve_levels(blocked_stack().evaluate(None), recover=False)
    assert e.value.level == 0 and e.value.name == "ca" and e.value.reason == "error"
