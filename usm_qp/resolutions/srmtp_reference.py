"""SRMTP in plain numpy: thesis eq. 3.5 with the activation rule of eq. 4.19.

The readable reference of the compiled :mod:`usm_qp.resolutions.srmtp_kernel`: the same
function, arguments and results, written with numpy's LAPACK the way the thesis writes it
(``SRMTP(kernel="numpy")`` runs it; tests/test_reference_kernels.py checks that both
agree; benchmarks/micro.py times both). It reads a stack's packed rows
(:class:`usm_qp.stack.StackRows`): ``lower <= J zeta <= upper``, a per-row ``equality``
flag and the level ``offsets``.
"""

from __future__ import annotations

import time

import numpy as np

from usm_qp.resolutions.linalg import RANK_TOL


def rank(s: np.ndarray) -> int:
    """Numerical rank from singular values: those above RANK_TOL * max(1, sigma_max)."""
    return int(np.sum(s > RANK_TOL * max(1.0, s[0]))) if s.size else 0


def damped_pinv(J: np.ndarray, damping: float) -> np.ndarray:
    """J^# = J^T (J J^T + lambda^2 I)^-1 (thesis eq. 3.3 with damping, Chiaverini 1997);
    the Moore-Penrose pseudoinverse (rank cut of :func:`rank`) when lambda = 0."""
    if not J.size:
        return J.T.copy()
    if damping > 0.0:
        return J.T @ np.linalg.inv(J @ J.T + damping**2 * np.eye(J.shape[0]))
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    r = rank(s)
    return Vt[:r].T @ np.diag(1.0 / s[:r]) @ U[:, :r].T


def null_space_projector(J_aug: np.ndarray) -> np.ndarray:
    """N = I - J_aug^+ J_aug: the projector onto the null space of the stacked rows J_aug
    (thesis eq. 3.5's augmented N_12..k)."""
    return np.eye(J_aug.shape[1]) - damped_pinv(J_aug, 0.0) @ J_aug


def srmtp_cascade(J, lower, upper, equality, offsets, damping, activation_tol):
    """zeta = sum_k N_1..k-1 J_k^# v_k (thesis eq. 3.5), inequality rows by eq. 4.19.

    Level k's rows J_k, v_k are its equality rows (at their targets) and its activated
    inequality rows (at the violated bound). After each level the inactive rows of levels
    1..k are checked against zeta; on the highest level with a row violated by more than
    ``activation_tol`` those rows are activated and the cascade restarts there.

    Returns (zeta, ranks, times, active, passes, N_last): per level the rank of
    J_k N_1..k-1 (-1 for the last level, left to the reports) and its time [s]; the
    activated rows (m,) bool; the number of passes; N_1..L-1 (empty when it is I).
    """
    nv, L = J.shape[1], len(offsets) - 1
    active, bound = np.zeros(J.shape[0], dtype=bool), np.zeros(J.shape[0])
    ranks, times = np.zeros(L, dtype=np.int64), np.zeros(L)
    zetas, projectors = [np.zeros(nv)], [np.eye(nv)]  # zeta and N_1..k-1 before level k
    k, passes = 0, 1
    while k < L:
        t0 = time.perf_counter()
        Jk, vk = _level_rows(J, lower, equality, active, bound, offsets, k)
        zeta = zetas[k] + projectors[k] @ damped_pinv(Jk, damping) @ vk
        times[k] += time.perf_counter() - t0
        hit = _activate(J, lower, upper, equality, offsets, active, bound, k, zeta,
                        activation_tol)
        if hit >= 0:  # recompute from the violated level down
            del zetas[hit + 1:], projectors[hit + 1:]
            k, passes = hit, passes + 1
            continue
        t0 = time.perf_counter()
        ranks[k] = -1 if k == L - 1 else _rank_of(Jk @ projectors[k])
        J_aug = np.vstack([_level_rows(J, lower, equality, active, bound, offsets, j)[0]
                           for j in range(k + 1)])
        projectors.append(null_space_projector(J_aug))
        zetas.append(zeta)
        times[k] += time.perf_counter() - t0
        k += 1
    N_last = projectors[L - 1] if np.any(ranks[:L - 1] > 0) else np.zeros((0, nv))
    return zetas[L], ranks, times, active, passes, N_last


def _rank_of(A: np.ndarray) -> int:
    return rank(np.linalg.svd(A, compute_uv=False)) if A.size else 0


def _level_rows(J, lower, equality, active, bound, offsets, k):
    """Level k's rows that count as equalities: J_k and v_k (targets, activated bounds)."""
    rows = np.arange(offsets[k], offsets[k + 1])
    use = rows[equality[rows] | active[rows]]
    return J[use], np.where(equality[use], lower[use], bound[use])


def _activate(J, lower, upper, equality, offsets, active, bound, k, zeta, tol) -> int:
    """Eq. 4.19: activate the violated inactive rows of the highest level j <= k that has
    one (at the violated bound); j, or -1 when no row is violated."""
    Jz = J @ zeta
    for j in range(k + 1):
        rows = np.arange(offsets[j], offsets[j + 1])
        free = rows[~equality[rows] & ~active[rows]]
        over, under = Jz[free] > upper[free] + tol, Jz[free] < lower[free] - tol
        if over.any() or under.any():
            bound[free[over]], bound[free[under]] = upper[free[over]], lower[free[under]]
            active[free[over | under]] = True
            return j
    return -1
