"""The compiled cascades equal their plain-numpy references (same functions, same data).

Seeded random stacks: rank-deficient and conflicting equality levels, inequality levels
at the top and in the middle (some that bind, some infeasible), zero-row levels, damping
0 and > 0. SRMTP: :func:`srmtp_kernel.srmtp_cascade` against
:func:`srmtp_reference.srmtp_cascade` (zeta, ranks, activated rows, passes, projector).
HQP: the whole cascade through ``HQP(kernel="compiled")`` and ``HQP(kernel="numpy")`` on
the same exact active-set back-end, and level by level the optimal values of the QPs
(daqp: its proximal iterations are exact where mu = 1e-10 leaves quadprog ~1e-6).
"""

from __future__ import annotations

import numpy as np
import pytest

from usm_qp.resolutions import (
    HQP,
    SRMTP,
    hqp_kernel,
    hqp_reference,
    srmtp_kernel,
    srmtp_reference,
)
from usm_qp.resolutions.workspace import QPWorkspace
from usm_qp.stack import Stack
from usm_qp.tasks import LinearInequality, LinearTask

N = 14


def random_stack(rng: np.random.Generator) -> Stack:
    """4-6 levels mixing equality levels (rank-deficient, conflicting, empty) and
    inequality levels (binding, infeasible pairs), ending in a partial posture."""
    levels = []
    for k in range(int(rng.integers(4, 7))):
        m = int(rng.integers(0 if k == 1 else 1, 6))
        J = rng.normal(size=(m, N))
        if rng.random() < 0.5:
            if m > 1:
                J[-1] = J[0] * rng.choice([1.0, 2.0])  # rank deficient (or conflicting)
            levels.append(LinearTask(J, 3.0 * rng.normal(size=m), name=f"eq{k}"))
        else:
            b = rng.uniform(-0.5, 0.5, m)
            if m > 1 and rng.random() < 0.3:
                J[1], b[:2] = -J[0], -1.0  # an infeasible pair: a slack
            levels.append(LinearInequality(J, b, name=f"in{k}"))
    levels.append(LinearTask(np.eye(N)[:10], rng.normal(size=10), name="posture"))
    return Stack(levels)


CASES = [(seed, damping) for seed in range(30) for damping in (0.0, 0.05)]


@pytest.mark.parametrize(("seed", "damping"), CASES)
def test_srmtp_kernel_equals_reference(seed, damping):
    rows = random_stack(np.random.default_rng(seed)).evaluate(None)
    args = (rows.J, rows.lower, rows.upper, rows.equality, rows.offsets, damping, 1e-9)
    zeta, ranks, _, active, passes, N_last = srmtp_kernel.srmtp_cascade(*args)
    zeta_ref, ranks_ref, _, active_ref, passes_ref, N_ref = \
        srmtp_reference.srmtp_cascade(*args)
    np.testing.assert_allclose(zeta, zeta_ref, atol=1e-8 * (1 + np.abs(zeta_ref).max()))
    np.testing.assert_array_equal(ranks, ranks_ref)
    np.testing.assert_array_equal(active, active_ref)
    assert passes == passes_ref
    assert N_last.shape == N_ref.shape
    np.testing.assert_allclose(N_last, N_ref, atol=1e-9)


@pytest.mark.parametrize(("seed", "damping"), CASES)
def test_srmtp_resolution_runs_either_kernel(seed, damping):
    stack = random_stack(np.random.default_rng(seed))
    fast = SRMTP(damping=damping).solve(stack, None)
    ref = SRMTP(damping=damping, kernel="numpy").solve(stack, None)
    np.testing.assert_allclose(fast.zeta, ref.zeta, atol=1e-8 * (1 + np.abs(ref.zeta).max()))
    assert [lv.rank for lv in fast.levels] == [lv.rank for lv in ref.levels]
    assert [lv.active for lv in fast.levels] == [lv.active for lv in ref.levels]


@pytest.mark.parametrize(("seed", "damping"), CASES)
def test_hqp_kernel_equals_reference(seed, damping):
    stack = random_stack(np.random.default_rng(seed))
    fast = HQP(solver="quadprog", damping=damping).solve(stack, None)
    ref = HQP(solver="quadprog", damping=damping, kernel="numpy").solve(stack, None)
    scale = 1.0 + np.abs(ref.zeta).max()
    np.testing.assert_allclose(fast.residuals, ref.residuals, atol=1e-7 * scale)
    np.testing.assert_allclose(fast.zeta, ref.zeta, atol=1e-6 * scale)
    assert [lv.rank for lv in fast.levels] == [lv.rank for lv in ref.levels]
    assert not fast.degraded and not ref.degraded


@pytest.mark.parametrize(("seed", "damping"), CASES[:20])
def test_hqp_level_qps_have_the_same_optima(seed, damping):
    """Level by level: the same decisions (closed form or QP) and the same optimal value
    of each QP (its bases may differ by a rotation, its optimum may not)."""
    rows = random_stack(np.random.default_rng(seed)).evaluate(None)
    solver = QPWorkspace("daqp")
    outputs = []
    for cascade in (hqp_kernel, hqp_reference):
        zeta, ranks = np.empty(N), np.empty(len(rows), dtype=np.int64)
        ws = cascade.workspace(rows.dim, N)
        cascade.start(ws, rows.J, rows.lower, rows.upper, rows.equality, rows.offsets,
                      damping, zeta, ranks)
        record = []
        for k in range(len(rows)):
            if cascade.needs_qp(ws, k):
                H, c, C, lo, hi = cascade.level_qp(ws)
                x = solver.solve(H, c, C, lo, hi)
                record.append((k, 0.5 * x @ H @ x + c @ x))
                cascade.accept(ws, x)
        outputs.append((record, zeta, ranks))
    (fast, zeta, ranks), (ref, zeta_ref, ranks_ref) = outputs
    assert [k for k, _ in fast] == [k for k, _ in ref]
    for (_, value), (_, value_ref) in zip(fast, ref, strict=True):
        assert value == pytest.approx(value_ref, rel=1e-7, abs=1e-9)
    np.testing.assert_array_equal(ranks, ranks_ref)
    np.testing.assert_allclose(zeta, zeta_ref, atol=1e-6 * (1 + np.abs(zeta_ref).max()))
