"""Compiled SRMTP cascade: thesis eq. 3.5 with the activation rule of eq. 4.19.

:func:`srmtp_cascade` has the arguments and results of
:func:`usm_qp.resolutions.srmtp_reference.srmtp_cascade` (read that one first) and
runs the whole tick in one call. The augmented projectors are kept as matrices and updated as
N_k = N_k-1 - R R^T, with R an orthonormal basis of the row space of J_k N_k-1 (the same
projector as eq. 3.5's N_12..k = I - J_aug^+ J_aug, without re-inverting the stacked
rows), from the one-sided Jacobi SVD of :mod:`usm_qp.resolutions.linalg`.
"""

from __future__ import annotations

import numpy as np

from usm_qp.jit import jit, monotonic
from usm_qp.resolutions.linalg import decompose, rank_of, row_space


@jit
def damped_pinv_apply(Jk, vk, damping):
    """J^# v with J^# = J^T (J J^T + lambda^2 I)^-1 (thesis eq. 3.3, 3.5); the minimum-
    norm pseudoinverse (rank cut of rank_of) when ``damping = 0``."""
    m, n = Jk.shape
    if m == 0:
        return np.zeros(n)
    if damping > 0.0:
        if m == 1:  # J J^T + lambda^2 is a positive scalar
            row = Jk[0]
            return row * (vk[0] / (np.dot(row, row) + damping * damping))
        M = Jk @ Jk.T
        for i in range(m):
            M[i, i] += damping * damping
        return Jk.T @ np.linalg.solve(M, vk)
    U, s, Vt = decompose(Jk)
    k = rank_of(s)
    y = (np.ascontiguousarray(U[:, :k]).T @ vk) / s[:k]
    return np.ascontiguousarray(Vt[:k]).T @ y


@jit
def _level_rows(J, lower, equality, active, bound, a, b):
    """Rows a..b that count as equalities: equality rows (at their targets) and
    activated inequality rows (at their violated bound)."""
    r = 0
    for i in range(a, b):
        if equality[i] or active[i]:
            r += 1
    Jk, vk = np.empty((r, J.shape[1])), np.empty(r)
    j = 0
    for i in range(a, b):
        if equality[i] or active[i]:
            Jk[j] = J[i]
            vk[j] = lower[i] if equality[i] else bound[i]
            j += 1
    return Jk, vk


@jit
def _activate(J, lower, upper, equality, active, bound, a, b, zeta, tol):
    """Eq. 4.19 on rows a..b: activate the inactive inequality rows that zeta violates by
    more than tol, at the violated bound; whether any was."""
    hit = False
    for i in range(a, b):
        if equality[i] or active[i]:
            continue
        x = np.dot(J[i], zeta)
        if x > upper[i] + tol or x < lower[i] - tol:
            hit = True
            active[i] = True
            bound[i] = upper[i] if x > upper[i] + tol else lower[i]
    return hit


@jit
def _highest_violated(J, lower, upper, equality, offsets, active, bound, k, zeta, tol):
    """The highest level j <= k with a violated inactive row (those activated), or -1."""
    for j in range(k + 1):
        if _activate(J, lower, upper, equality, active, bound, offsets[j], offsets[j + 1],
                     zeta, tol):
            return j
    return -1


@jit
def _shrink_projector(N, identity, Jk):
    """N_k from N_k-1 and level k's rows: N - R R^T (R: row space of J_k N); rank, and
    whether N_k is still the identity."""
    JN = Jk if identity else Jk @ N
    R, rank = row_space(JN)
    if rank == 0:
        return N, 0, identity
    out = np.eye(N.shape[0]) if identity else N.copy()
    return out - R @ R.T, rank, False


@jit
def srmtp_cascade(J, lower, upper, equality, offsets, damping, activation_tol):
    """Thesis eq. 3.5 with eq. 4.19; the arguments and results of
    :func:`usm_qp.resolutions.srmtp_reference.srmtp_cascade`."""
    m, nv = J.shape
    L = offsets.size - 1
    active, bound = np.zeros(m, np.bool_), np.zeros(m)
    ranks, times = np.zeros(L, np.int64), np.zeros(L)
    zetas, Ns = np.zeros((L + 1, nv)), np.zeros((L + 1, nv, nv))  # before each level
    identity = np.zeros(L + 1, np.bool_)  # N before level k is still I
    identity[0] = True
    k, passes = 0, 1
    while k < L:
        t0 = monotonic()
        Jk, vk = _level_rows(J, lower, equality, active, bound, offsets[k], offsets[k + 1])
        term = damped_pinv_apply(Jk, vk, damping)
        zeta = zetas[k] + (term if identity[k] else Ns[k] @ term)
        times[k] += monotonic() - t0
        hit = _highest_violated(J, lower, upper, equality, offsets, active, bound, k, zeta,
                                activation_tol)
        if hit >= 0:  # recompute from the violated level down
            k, passes = hit, passes + 1
            continue
        t0 = monotonic()
        if k < L - 1:
            Ns[k + 1], ranks[k], identity[k + 1] = _shrink_projector(Ns[k], identity[k], Jk)
        else:
            ranks[k] = -1  # a diagnostic only: the reports compute it when read
        zetas[k + 1] = zeta
        times[k] += monotonic() - t0
        k += 1
    N_last = np.zeros((0, nv)) if identity[L - 1] else Ns[L - 1].copy()
    return zetas[L].copy(), ranks, times, active, passes, N_last
