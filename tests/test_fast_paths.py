"""The compiled fast paths of the closed loop against independent numpy computations:
the thrust allocation's kernels (thesis eq. 3.13, the saturated QP's exact step), M11(q)
(CRBA plus the axial added mass, against a per-module placement loop) and the reuse rule
of T(q) and M11(q)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from usm_qp.checks import clip_into
from usm_qp.control.added_mass import BaseInertia
from usm_qp.control.allocation import ThrustAllocator
from usm_qp.control.allocation_kernel import damped_allocation, exact_allocation_in_bounds
from usm_qp.control.controllers import BaseMatrices, Controller, WarmUpWarning
from usm_qp.errors import ControlError

U_MAX = 40.0


def _thruster_matrices(robot, rng):
    """T(q) straight (rank 5: no roll), bent, random, and with failed thrusters (fewer
    columns than wrench rows)."""
    bent = robot.neutral()
    bent[7:] = np.radians([30.0, 20.0, -30.0, 20.0, 30.0, -20.0, 30.0, 20.0])[:robot.n_joints]
    Ts = [robot.thruster_matrix(q) for q in
          (robot.neutral(), bent, robot.random_configuration(rng))]
    return Ts + [np.ascontiguousarray(Ts[1][:, [0, 2, 3, 5, 6]]), Ts[2][:, :2].copy()]


def _exact_reference(T, tau, min_sv):
    """Demand along T's strong left singular directions, its minimum-norm solution, and
    whether that solution reproduces the demand (numpy's LAPACK SVD and pinv)."""
    U, s, _ = np.linalg.svd(T)
    s = np.concatenate((s, np.zeros(U.shape[1] - len(s))))
    strong = U[:, s >= min_sv] if min_sv > 0 else U
    demand = strong @ (strong.T @ tau)
    u = np.linalg.pinv(T, rcond=1e-9) @ demand
    return demand, u, np.abs(T @ u - demand).max() <= 1e-9


@pytest.mark.parametrize("damping", [0.05, 0.5])
def test_damped_allocation_is_eq_3_13_clipped(robot, rng, damping):
    for T in _thruster_matrices(robot, rng):
        m = T.shape[1]
        lb, ub = -rng.uniform(10, U_MAX, m), rng.uniform(10, U_MAX, m)
        for _ in range(50):
            tau = rng.normal(size=6) * 40
            u = np.empty(m)
            damped_allocation(T, tau, damping, lb, ub, u)
            ref = np.clip(T.T @ np.linalg.solve(T @ T.T + damping**2 * np.eye(6), tau), lb, ub)
            np.testing.assert_allclose(u, ref, rtol=0, atol=1e-10)


def _random_ranked_matrices(rng, count: int = 400):
    """Seeded random T (6 x m, m from 1 to 10) of every rank from 1 to 6: products of
    6 x r and r x m Gaussian factors (rank r exactly, T T^T singular for r < 6) and
    full-rank Gaussian T, each scaled by a random factor between 0.01 and 100."""
    for k in range(count):
        rank = 1 + k % 6
        m = int(rng.integers(rank, 11))
        T = rng.normal(size=(6, rank)) @ rng.normal(size=(rank, m))
        yield T * 10.0 ** rng.uniform(-2, 2), rank


def _damped_by_svd(T, damping):
    """sum_i s_i / (s_i^2 + damping^2) v_i u_i^T: eq. 3.13 written through numpy's SVD,
    numpy's Moore-Penrose pinv at damping 0 (independent of T T^T and of its rank)."""
    if damping == 0.0:
        return np.linalg.pinv(T, rcond=1e-9)
    U, s, Vt = np.linalg.svd(T, full_matrices=False)
    return Vt.T @ np.diag(s / (s**2 + damping**2)) @ U.T


@pytest.mark.parametrize("damping", [0.0, 1e-3, 0.05, 1.0])
def test_pinv_allocation_is_eq_3_13_for_any_rank(robot, rng, damping):
    """The compiled kernel (where it answers) and ThrustAllocator("pinv") against eq. 3.13
    by SVD, and at damping 0 against numpy's pinv (the minimum-norm least-squares answer,
    also np.linalg.lstsq's), on rank-deficient and full-rank T (the straight Eely's T has
    rank 5), with limits that bind and without; both kernel answers are exercised."""
    matrices = [(T, None) for T in _thruster_matrices(robot, rng)]
    seen = {True: 0, False: 0}
    for T, _ in matrices + list(_random_ranked_matrices(rng)):
        m = T.shape[1]
        tau = rng.normal(size=6) * 20
        unclipped = _damped_by_svd(T, damping) @ tau
        scale = 1.0 + np.abs(unclipped).max()
        if damping == 0.0:
            lstsq = np.linalg.lstsq(T, tau, rcond=1e-9)[0]
            np.testing.assert_allclose(unclipped, lstsq, rtol=0, atol=1e-9 * scale)
        for limit in (np.inf, 0.5 * np.abs(unclipped).max() + 1e-3):
            lb, ub = -np.full(m, limit), np.full(m, limit)
            reference = np.clip(unclipped, lb, ub)
            u = np.empty(m)
            ok = damped_allocation(T, tau, damping, lb, ub, u)
            seen[ok] += 1
            if ok:
                np.testing.assert_allclose(u, reference, rtol=0, atol=1e-8 * scale)
            alloc = ThrustAllocator("pinv", u_max=1e300 if limit == np.inf else limit,
                                    damping=damping)
            np.testing.assert_allclose(alloc.allocate(T, tau).u, reference, rtol=0,
                                       atol=1e-8 * scale)
    assert seen[True] > 100
    if damping == 0.0:
        assert seen[False] > 100  # singular T T^T: the SVD route answered


@pytest.mark.parametrize("min_sv", [0.0, 0.01, 0.3])
def test_exact_fast_path_is_the_minimum_norm_solution_in_bounds(robot, rng, min_sv):
    """True exactly when the minimum-norm solution of the filtered demand reproduces it
    within the bounds, and then u is that solution; demands inside and outside the
    bounds, in and out of T's range (a straight USM has no roll)."""
    seen = {True: 0, False: 0}
    for T in _thruster_matrices(robot, rng):
        m = T.shape[1]
        lb, ub = -np.full(m, U_MAX), np.full(m, U_MAX)
        for k in range(60):
            tau = T @ rng.uniform(-1.3 * U_MAX, 1.3 * U_MAX, m)
            if k % 3 == 0:
                tau = tau + rng.normal(size=6) * 0.5  # leaves T's range (when rank < 6)
            demand, u_ref, exact = _exact_reference(T, tau, min_sv)
            inside = exact and bool(np.all(u_ref >= lb) and np.all(u_ref <= ub))
            if exact and np.min(np.minimum(u_ref - lb, ub - u_ref)) > -1e-9 and not inside:
                continue  # on a bound to round-off: either answer is right
            u = np.empty(m)
            ok = exact_allocation_in_bounds(T, tau, min_sv, lb, ub, u)
            assert ok == inside
            seen[ok] += 1
            if ok:
                np.testing.assert_allclose(u, u_ref, rtol=0, atol=1e-9 * (1 + np.abs(u_ref).max()))
                np.testing.assert_allclose(T @ u, demand, rtol=0, atol=1e-9)
    assert seen[True] > 20 and seen[False] > 20  # both answers were exercised


def test_allocator_fast_path_gives_the_cascades_answer(robot, rng):
    """ThrustAllocator("qp") with min_singular_value: where the fast path answers, its u is
    the numpy cascade's (authority, then exact_allocation) to 1e-8 (that cascade's fast
    step uses a 1e-6-damped inverse, not the exact pseudoinverse)."""
    from usm_qp.control.saturated_qp import Factors, exact_allocation

    alloc = ThrustAllocator("qp", u_max=U_MAX, min_singular_value=0.01)
    fast = 0
    for T in _thruster_matrices(robot, rng)[:3]:
        lb, ub = alloc.limits(T.shape[1])
        for _ in range(40):
            tau = T @ rng.uniform(-U_MAX, U_MAX, T.shape[1])
            result = alloc.allocate(T, tau)
            f = Factors(T)
            U, s, _ = f.svd()
            s = np.concatenate((s, np.zeros(6 - len(s))))
            weak = U[:, s < 0.01]
            u_ref, used_qp = exact_allocation(f, tau - weak @ (weak.T @ tau), lb, ub, "daqp")
            if not result.used_qp and not used_qp:
                fast += 1
                np.testing.assert_allclose(result.u, u_ref, rtol=0, atol=1e-8)
    assert fast > 30


def _m11_by_placements(inertia: BaseInertia, q):
    """M11 from the CRBA plus sum_i c_i j_i^T j_i with j_i = [x_i; p_i x x_i] from the
    module placements in the base frame (the formula the compiled path replaced)."""
    M = pin.crba(inertia.model, inertia.data, q, pin.Convention.WORLD)[:6, :6].copy()
    base = inertia.data.oMi[1]
    for c, jid, lever in zip(inertia.axial, inertia.joint_ids, inertia.levers, strict=True):
        rel = base.actInv(inertia.data.oMi[jid])
        x, p = rel.rotation[:, 0], rel.act(lever)
        j = np.concatenate((x, np.cross(p, x)))
        M += c * np.outer(j, j)
    return M


@pytest.mark.parametrize("which", ["eely.xml", "usm7.xml"])
def test_m11_axial_rows_from_joint_jacobians_equal_the_placement_formula(rng, which):
    from usm_qp import Robot
    from usm_qp.paths import ROBOTS_DIR

    r = Robot.from_mjcf(ROBOTS_DIR / which)
    inertia = BaseInertia(r)
    for _ in range(5):
        q = r.random_configuration(rng)
        np.testing.assert_allclose(inertia.matrix(q), _m11_by_placements(inertia, q),
                                   rtol=0, atol=1e-12)


def test_base_matrices_reuse_only_within_the_tolerance(robot, rng):
    q = robot.random_configuration(rng)
    exact, loose = BaseMatrices(robot), BaseMatrices(robot, reuse_tol=1e-3)
    for m in (exact, loose):
        T, M11 = m.at(q, robot.state(q))
        np.testing.assert_array_equal(T, robot.thruster_matrix(q))
        np.testing.assert_array_equal(M11, BaseInertia(robot).matrix(q))
    moved = q.copy()
    moved[7] += 5e-4  # within 1e-3 rad, not zero
    moved[:3] += 1.0  # the base pose plays no part
    state = robot.state(moved)
    assert exact.at(moved, state)[0] is not T  # recomputed: a joint changed
    np.testing.assert_allclose(exact.at(moved, state)[0], robot.thruster_matrix(moved))
    assert loose.fresh(moved) and loose.at(moved, state)[0] is loose.at(q, None)[0]
    moved[8] += 2e-3
    assert not loose.fresh(moved)
    with pytest.raises(ControlError, match="reuse_tol"):
        BaseMatrices(robot, reuse_tol=-1.0)


def test_clip_into_is_np_clip_in_place_or_into_out(rng):
    """clip_into against np.clip: per-element and scalar limits, NaN kept, limits that
    bind on both sides; in place by default, or into ``out`` leaving x as it was."""
    for _ in range(200):
        x = rng.normal(size=8) * 3
        x[rng.integers(8)] = np.nan
        lower = -rng.uniform(0, 2, 8) if rng.random() < 0.5 else -1.0
        upper = rng.uniform(0, 2, 8) if rng.random() < 0.5 else 1.5
        expected = np.clip(x, lower, upper)
        before = x.copy()
        out = np.empty(8)
        assert clip_into(x, lower, upper, out=out) is out
        np.testing.assert_array_equal(out, expected)
        np.testing.assert_array_equal(x, before)
        assert clip_into(x, lower, upper) is x
        np.testing.assert_array_equal(x, expected)


class _Counting(Controller):
    """Counts its ticks, and all instances' in ``calls``; ``uncopyable`` holds an object
    deepcopy refuses (a generator)."""

    calls = 0

    def __init__(self, uncopyable: bool):
        self.ticks = 0
        self.thing = (i for i in range(1)) if uncopyable else [0]

    def __call__(self, q, zeta, t, dt):
        self.ticks += 1
        _Counting.calls += 1


def test_warm_up_ticks_a_copy_or_says_in_one_warning_why_it_cannot():
    """A copyable controller is warmed up on a copy (its own state untouched, no
    warning); one that cannot be copied is left untouched and a WarmUpWarning names the
    controller and the reason, instead of skipping in silence."""
    import warnings

    ok, bad = _Counting(False), _Counting(True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ok.warm_up(None, None, 0.0, 0.1)
    assert ok.ticks == 0 and _Counting.calls == 1  # the copy ticked
    with pytest.warns(WarmUpWarning) as record:
        bad.warm_up(None, None, 0.0, 0.1)
    assert len(record) == 1
    message = str(record[0].message)
    assert "_Counting.warm_up: skipped" in message and "generator" in message
    assert "\n" not in message and bad.ticks == 0 and _Counting.calls == 1
