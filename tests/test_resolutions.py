"""SRMTP and HQP on random raw stacks (n = 14), against references in plain numpy.

References: eq. 3.5 computed term by term; the recursive null-space solution
(Siciliano-Slotine) for equality stacks; a full-space cascade with explicit equality
constraints (no null-space elimination, no closed-form shortcut) for stacks with
inequalities.
"""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
from hypothesis import given, settings
from hypothesis import strategies as st

from usm_qp.errors import ResolutionError, TaskError
from usm_qp.resolutions import HQP, SRMTP, WeightedQP
from usm_qp.stack import Stack
from usm_qp.tasks import LinearInequality, LinearTask

N = 14
SOLVERS = ["proxqp", "osqp", "daqp", "quadprog", "clarabel", "piqp"]
PINV_RCOND = 1e-9


def pinv(J):
    """Pseudoinverse cutting singular values below 1e-9 * max(1, sigma_max): relative to 1
    for a projected Jacobian that is numerically zero (all sigma ~ 1e-16)."""
    if not J.size:
        return J.T
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    keep = s > PINV_RCOND * max(1.0, s[0])
    return Vt[keep].T @ np.diag(1.0 / s[keep]) @ U[:, keep].T


def random_equality_stack(rng, n_levels=4):
    """Levels of random size, some rank deficient, some conflicting with themselves."""
    levels = []
    for k in range(n_levels):
        m = int(rng.integers(1, 6))
        J = rng.normal(size=(m, N))
        kind = rng.integers(0, 3)
        if kind == 1 and m > 1:  # rank deficient: a row that repeats another, consistent
            J[-1] = 2.0 * J[0]
        v = rng.normal(size=m)
        if kind == 2 and m > 1:  # conflicting: a repeated row with another target
            J[-1] = J[0]
        levels.append(LinearTask(J, v, name=f"L{k}"))
    return Stack(levels)


def eq35(stack, damping=0.0):
    """Thesis eq. 3.5 literally: sum_k N_1..k-1 J_k^+ v_k."""
    zeta, J_aug = np.zeros(N), np.zeros((0, N))
    for lv in stack.evaluate(None):
        Nk = np.eye(N) - pinv(J_aug) @ J_aug
        J, v = lv.J, lv.lower
        Jp = J.T @ np.linalg.inv(J @ J.T + damping**2 * np.eye(len(v))) if damping else pinv(J)
        zeta = zeta + Nk @ Jp @ v
        J_aug = np.vstack([J_aug, J])
    return zeta


def siciliano_slotine(stack):
    """zeta_k = zeta_k-1 + (J_k N_k-1)^+ (v_k - J_k zeta_k-1), N the augmented projector."""
    zeta, J_aug = np.zeros(N), np.zeros((0, N))
    for lv in stack.evaluate(None):
        Nk = np.eye(N) - pinv(J_aug) @ J_aug
        zeta = zeta + pinv(lv.J @ Nk) @ (lv.lower - lv.J @ zeta)
        J_aug = np.vstack([J_aug, lv.J])
    return zeta


def full_space_cascade(stack, solver="quadprog"):
    """Lexicographic cascade in the full zeta space, higher optima as explicit constraints.

    Returns each level's optimal residual (a plain-numpy/qpsolvers reference).
    """
    A_eq, b_eq, G_in, h_in, residuals = [], [], [], [], []
    for lv in stack.evaluate(None):
        E = lv.equality
        JE, vE, JI = lv.J[E], lv.lower[E], lv.J[~E]
        p = JI.shape[0]
        H = np.block([[JE.T @ JE + 1e-9 * np.eye(N), np.zeros((N, p))],
                      [np.zeros((p, N)), np.eye(p)]])
        c = np.concatenate([-JE.T @ vE, np.zeros(p)])
        G = [np.hstack([g, np.zeros((g.shape[0], p))]) for g in G_in]
        h = list(h_in)
        for sign, bound in ((1.0, lv.upper[~E]), (-1.0, -lv.lower[~E])):
            keep = np.isfinite(bound)
            G.append(np.hstack([sign * JI[keep], -sign * np.eye(p)[keep]]))
            h.append(bound[keep])
        A = [np.hstack([a, np.zeros((a.shape[0], p))]) for a in A_eq]
        Gm = np.vstack(G) if G else None
        x = qpsolvers.solve_qp(H, c, Gm, np.concatenate(h) if G else None,
                               np.vstack(A) if A else None, np.concatenate(b_eq) if A else None,
                               solver=solver)
        zeta = x[:N]
        residuals.append(lv.residual(zeta))
        if JE.shape[0]:
            A_eq.append(JE)
            b_eq.append(JE @ zeta)
        if p:
            JIz = JI @ zeta
            up, lo = np.maximum(lv.upper[~E], JIz) + 1e-9, np.minimum(lv.lower[~E], JIz) - 1e-9
            G_in += [JI[np.isfinite(up)], -JI[np.isfinite(lo)]]
            h_in += [up[np.isfinite(up)], -lo[np.isfinite(lo)]]
    return np.array(residuals)


def random_mixed_stack(rng):
    """Inequality levels feasible at every level (b >= A zeta_f for a point zeta_f that
    meets the equality levels exactly) between equality levels, ending in a posture."""
    zeta_f = rng.normal(size=N)
    A = rng.normal(size=(3, N))
    b = np.maximum(A @ zeta_f, 0.0) + rng.uniform(0.0, 0.5, 3)  # zeta = 0 and zeta_f meet it
    levels = [LinearInequality(A, b, name="ca")]
    for k in range(3):
        m = int(rng.integers(2, 5))
        J = rng.normal(size=(m, N))
        levels.append(LinearTask(J, J @ zeta_f, name=f"eq{k}"))
        A = rng.normal(size=(2, N))
        levels.append(LinearInequality(A, A @ zeta_f + rng.uniform(0, 0.1, 2), name=f"in{k}"))
    levels.append(LinearTask(np.eye(N), rng.normal(size=N), name="posture"))
    return Stack(levels)


def lex_leq(a, b, tol=1e-6):
    for x, y in zip(a, b, strict=True):
        if x < y - tol:
            return True
        if x > y + tol:
            return False
    return True


@pytest.mark.parametrize("seed", range(12))
def test_equality_stacks_match_references(seed):
    rng = np.random.default_rng(seed)
    stack = random_equality_stack(rng)
    hqp = HQP(solver="daqp", damping=0.0).solve(stack, None)
    srmtp = SRMTP(damping=0.0).solve(stack, None)
    np.testing.assert_allclose(hqp.zeta, siciliano_slotine(stack), atol=1e-8)
    np.testing.assert_allclose(srmtp.zeta, eq35(stack), atol=1e-8)
    np.testing.assert_allclose(SRMTP(damping=0.1).solve(stack, None).zeta, eq35(stack, 0.1),
                               atol=1e-8)
    J1 = stack.evaluate(None)[0].J  # the top level is met identically by both
    np.testing.assert_allclose(J1 @ hqp.zeta, J1 @ srmtp.zeta, atol=1e-9)
    assert hqp.levels[0].residual == pytest.approx(srmtp.levels[0].residual, abs=1e-9)
    assert lex_leq(hqp.residuals, srmtp.residuals)
    assert [lv.slacked for lv in hqp.levels] == [r > 1e-6 for r in hqp.residuals]


@settings(max_examples=30, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), n_levels=st.integers(1, 6),
       damping=st.sampled_from([0.0, 0.05]))
def test_random_equality_stacks_property(seed, n_levels, damping):
    """Hypothesis: any equality stack; HQP = Siciliano-Slotine, SRMTP = eq. 3.5."""
    stack = random_equality_stack(np.random.default_rng(seed), n_levels)
    np.testing.assert_allclose(SRMTP(damping=damping).solve(stack, None).zeta,
                               eq35(stack, damping), atol=1e-8)
    hqp = HQP(solver="daqp").solve(stack, None)
    np.testing.assert_allclose(hqp.zeta, siciliano_slotine(stack), atol=1e-8)
    assert lex_leq(hqp.residuals, SRMTP(damping=0.0).solve(stack, None).residuals)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("resolution", [HQP(solver="quadprog"), SRMTP(damping=0.0)],
                         ids=["hqp", "srmtp"])
def test_no_level_worsens_a_higher_one(seed, resolution):
    """HQP on any stack; SRMTP on equality stacks (its activation rule lets a lower level
    switch on a higher inequality row, which then binds the levels in between)."""
    rng = np.random.default_rng(100 + seed)
    mixed = seed % 2 == 0 and isinstance(resolution, HQP)
    stack = random_mixed_stack(rng) if mixed else random_equality_stack(rng, 5)
    full = resolution.solve(stack, None)
    for k in range(1, len(stack)):
        head = resolution.solve(Stack(stack.levels[:k]), None)
        for j in range(k):
            assert full.levels[j].residual <= head.levels[j].residual + 1e-7


@pytest.mark.parametrize("seed", range(6))
def test_mixed_stacks_lexicographic_optimum(seed):
    rng = np.random.default_rng(200 + seed)
    stack = random_mixed_stack(rng)
    ref = full_space_cascade(stack)
    srmtp = SRMTP(damping=0.0).solve(stack, None)
    zetas = {}
    for solver in SOLVERS:
        sol = HQP(solver=solver, damping=0.0).solve(stack, None)
        np.testing.assert_allclose(sol.residuals, ref, atol=2e-6, err_msg=solver)
        # feasible inequalities hold at every level; equalities too (zeta_f meets them)
        assert np.all(sol.residuals[:-1] < 2e-6), solver
        assert not any(lv.slacked for lv in sol.levels[:-1])
        assert lex_leq(sol.residuals, srmtp.residuals)
        zetas[solver] = sol.zeta
    for solver, zeta in zetas.items():  # the posture level makes zeta unique
        np.testing.assert_allclose(zeta, zetas["quadprog"], atol=1e-5, err_msg=solver)


@pytest.mark.parametrize("solver", SOLVERS)
def test_infeasible_level_is_slacked_not_fatal(solver):
    rng = np.random.default_rng(7)
    a = rng.normal(size=N)
    impossible = LinearInequality(np.vstack([a, -a]), [-1.0, -1.0], name="impossible")
    J = rng.normal(size=(3, N))
    stack = Stack([LinearTask(J, np.ones(3), name="top"), impossible,
                   LinearTask(np.eye(N), np.zeros(N), name="posture")])
    sol = HQP(solver=solver).solve(stack, None)
    top, mid, low = sol.levels
    assert not top.slacked and top.residual < 1e-7
    assert mid.slacked and mid.status == "slacked"
    assert mid.residual == pytest.approx(np.sqrt(2.0), rel=1e-4)  # a^T zeta = 0: both off by 1
    assert low.slacked  # posture cannot be met with the top level
    assert set(mid.active) == {0, 1}


def test_srmtp_activates_violated_rows():
    """Eq. 4.19 at velocity level: a violated level-1 row enters at its bound."""
    e = np.eye(N)
    stack = Stack([LinearInequality(e[:1], [0.2], name="limit"),
                   LinearTask(e[:2], [1.0, 1.0], name="goal")])
    sol = SRMTP(damping=0.0).solve(stack, None)
    np.testing.assert_allclose(sol.zeta[:2], [0.2, 1.0], atol=1e-12)
    assert sol.levels[0].active == (0,) and sol.levels[0].residual < 1e-12
    assert sol.info["passes"] == 2
    free = SRMTP(damping=0.0).solve(Stack([LinearInequality(e[:1], [5.0], name="limit"),
                                           LinearTask(e[:2], [1.0, 1.0], name="goal")]),
                                    None)
    assert free.levels[0].active == () and free.info["passes"] == 1


def test_weighted_qp_baseline_trades_levels():
    rng = np.random.default_rng(3)
    stack = random_equality_stack(rng)
    sol = WeightedQP(solver="daqp", weights=[1e6, 1e3, 1, 1e-3]).solve(stack, None)
    hqp = HQP(solver="daqp").solve(stack, None)
    assert lex_leq(hqp.residuals, sol.residuals)
    assert sol.levels[0].residual == pytest.approx(hqp.levels[0].residual, abs=1e-2)


def test_zero_row_levels_are_legal():
    empty = LinearTask(np.zeros((0, N)), np.zeros(0), name="inactive")
    stack = Stack([empty, LinearTask(np.eye(N)[:2], [1.0, 2.0], name="goal")])
    for res in (SRMTP(damping=0.0), HQP("daqp")):
        sol = res.solve(stack, None)
        np.testing.assert_allclose(sol.zeta[:2], [1.0, 2.0])
        assert sol.levels[0].dim == 0 and sol.levels[0].rank == 0


def test_state_stack_on_the_eely(robot, rng):
    from usm_qp.tasks import FramePosition, JointPosture, JointsOnly

    state = robot.state(robot.random_configuration(rng, margin=0.2))
    stack = Stack([FramePosition(robot, "end_effector", state.position("end_effector") + 0.1),
                   JointsOnly(FramePosition(robot, "rear", state.position("rear") - 0.1)),
                   JointPosture(robot)])
    for res in (SRMTP(damping=0.0), HQP("proxqp")):
        sol = res.solve(stack, state)
        assert sol.zeta.shape == (robot.nv,)
        assert sol.levels[0].residual < 1e-8


@pytest.mark.parametrize("bad", [-1.0, np.nan, np.inf])
def test_bad_damping(bad):
    with pytest.raises(ResolutionError, match="damping"):
        SRMTP(damping=bad)
    with pytest.raises(ResolutionError, match="damping"):
        HQP(damping=bad)
    with pytest.raises(TaskError, match="solve\\(\\) needs a Stack"):
        SRMTP().solve([LinearTask(np.eye(2), [0, 0])], None)


@pytest.mark.parametrize("solver", SOLVERS)
def test_resolutions_copy_and_pickle_after_solving(solver):
    """A resolution that has solved (workspaces, warm starts) copies and pickles, and the
    copy gives the same answer."""
    import copy
    import pickle

    stack = random_mixed_stack(np.random.default_rng(9))
    for res in (HQP(solver=solver), SRMTP(damping=0.0), WeightedQP(solver=solver)):
        first = res.solve(stack, None).zeta
        for clone in (copy.deepcopy(res), pickle.loads(pickle.dumps(res))):
            np.testing.assert_allclose(clone.solve(stack, None).zeta, first, atol=1e-7,
                                       err_msg=f"{res.name} {solver}")
