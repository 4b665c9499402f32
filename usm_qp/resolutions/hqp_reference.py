"""The HQP in plain numpy: a lexicographic cascade with null-space-basis elimination.

Level k (thesis eq. 3.5's priority order; Kanoun et al. 2011, Escande et al. 2014)
minimises its own residual while keeping every higher level's optimum: equality rows
through the null-space basis Z of the levels above (zeta = zeta* + Z z), inequality rows
as kept rows within the values they reached. This module is the readable reference of
the compiled :mod:`usm_qp.resolutions.hqp_kernel`: the same five functions
(:func:`workspace`, :func:`start`, :func:`needs_qp`, :func:`level_qp`, :func:`accept`),
arguments and results, written with numpy's LAPACK (``HQP(kernel="numpy")`` runs it;
tests/test_reference_kernels.py checks that both agree; benchmarks/micro.py times both).
The resolution loops over the levels::

    ws = workspace(m, nv)                     # reused while the stack fits
    start(ws, J, lower, upper, equality, offsets, damping, zeta, ranks)
    for k in range(L):
        if needs_qp(ws, k):                   # False: closed form, level k is done
            accept(ws, solve(*level_qp(ws)))  # solve: a back-end
    # zeta and ranks now hold the tick's results
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from usm_qp.resolutions.srmtp_reference import rank

FEASIBILITY_TOL = 1e-9  # a candidate this close to feasible skips the QP
MIN_REGULARISATION = 1e-10  # mu when damping == 0, relative to 1 + ||J_E Z||^2


@dataclass
class HQPWorkspace:
    """The cascade's state during one tick: the rows, zeta*_k-1 and per-level ranks (the
    caller's result arrays), the basis Z_k-1 (columns) of the null space the levels above
    left, the rows they keep (C zeta within [lo, hi]), and the open level: its
    closed-form candidate, next basis, and A = J_E Z, r = v_E - J_E zeta* and mu for its
    QP."""

    J: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    lower: np.ndarray = field(default_factory=lambda: np.zeros(0))
    upper: np.ndarray = field(default_factory=lambda: np.zeros(0))
    equality: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    offsets: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.int64))
    damping: float = 0.0
    zeta: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ranks: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    Z: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    kept: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    kept_lower: np.ndarray = field(default_factory=lambda: np.zeros(0))
    kept_upper: np.ndarray = field(default_factory=lambda: np.zeros(0))
    level: int = -1
    candidate: np.ndarray | None = None
    next_basis: np.ndarray | None = None
    A: np.ndarray | None = None
    r: np.ndarray | None = None
    mu: float = 0.0


def workspace(m: int, nv: int) -> HQPWorkspace:
    """A workspace for stacks of up to m rows of width nv."""
    return HQPWorkspace()


def start(ws: HQPWorkspace, J, lower, upper, equality, offsets, damping, zeta,
          ranks) -> None:
    """A new tick: zeta = 0, Z = I (nothing fixed yet), no kept rows. ``zeta`` (nv,) and
    ``ranks`` (L,) receive the tick's results."""
    nv = J.shape[1]
    ws.J, ws.lower, ws.upper, ws.equality, ws.offsets = J, lower, upper, equality, offsets
    ws.damping, ws.zeta, ws.ranks = damping, zeta, ranks
    zeta[:], ranks[:] = 0.0, 0
    ws.Z, ws.kept = np.eye(nv), np.zeros((0, nv))
    ws.kept_lower, ws.kept_upper, ws.level = np.zeros(0), np.zeros(0), -1


def needs_qp(ws: HQPWorkspace, k: int) -> bool:
    """Open level k: the damped least-squares candidate of its equality rows in the null
    space of the levels above; when it meets the level's inequality rows and the kept
    rows it is the level's optimum, closes the level and this returns False. Otherwise
    the level needs its QP (:func:`level_qp`) and this returns True."""
    rows = np.arange(ws.offsets[k], ws.offsets[k + 1])
    eq = rows[ws.equality[rows]]
    A, r = ws.J[eq] @ ws.Z, ws.lower[eq] - ws.J[eq] @ ws.zeta
    if A.size:
        U, s, Vt = np.linalg.svd(A)
    else:  # no equality rows, or no freedom left
        U, s, Vt = np.zeros((eq.size, 0)), np.zeros(0), np.eye(ws.Z.shape[1])
    ws.ranks[k] = n_rank = rank(s)
    gain = s[:n_rank] / (s[:n_rank] ** 2 + ws.damping**2)  # 1 / s without damping
    ws.level, ws.A, ws.r = k, A, r
    ws.candidate = ws.zeta + ws.Z @ Vt[:n_rank].T @ (gain * (U[:, :n_rank].T @ r))
    ws.next_basis = ws.Z @ Vt[n_rank:].T  # Z_k = Z_k-1 null(A): level k's optimum kept
    if ws.Z.shape[1] == 0 or _feasible(ws, rows[~ws.equality[rows]], ws.candidate):
        _close(ws, k, ws.candidate)
        return False
    ws.mu = ws.damping**2 or MIN_REGULARISATION * (1.0 + np.sum(A * A))
    return True


def level_qp(ws: HQPWorkspace):
    """The open level's QP in x = [z; w] (slack w per inequality row), zeta = zeta* + Z z::

        minimise   1/2 ||A z - r||^2 + 1/2 ||w||^2 + 1/2 mu ||z||^2
        subject to lower_I <= J_I (zeta* + Z z) - w <= upper_I
                   kept rows within their bounds at zeta* + Z z

    with A = J_E Z, r = v_E - J_E zeta*, mu = damping^2 (or MIN_REGULARISATION (1 +
    ||A||^2) without damping), relative to zeta* (z = 0 is feasible for the kept rows).
    Returns (H, c, C, lower, upper) of min 1/2 x^T H x + c^T x s.t. lower <= C x <= upper.
    """
    rows = np.arange(ws.offsets[ws.level], ws.offsets[ws.level + 1])
    ineq = rows[~ws.equality[rows]]
    n, p = ws.Z.shape[1], ineq.size
    H = np.zeros((n + p, n + p))
    H[:n, :n] = ws.A.T @ ws.A + ws.mu * np.eye(n)
    H[n:, n:] = np.eye(p)
    c = np.concatenate([-ws.A.T @ ws.r, np.zeros(p)])
    Jz, Cz = ws.J[ineq] @ ws.zeta, ws.kept @ ws.zeta
    C = np.block([[ws.J[ineq] @ ws.Z, -np.eye(p)],
                  [ws.kept @ ws.Z, np.zeros((len(Cz), p))]])
    lower = np.concatenate([ws.lower[ineq] - Jz, np.minimum(ws.kept_lower - Cz, 0.0)])
    upper = np.concatenate([ws.upper[ineq] - Jz, np.maximum(ws.kept_upper - Cz, 0.0)])
    return H, c, C, lower, upper


def accept(ws: HQPWorkspace, x: np.ndarray) -> None:
    """Close the open level at zeta* + Z z, x = [z; w] the solution of its QP."""
    _close(ws, ws.level, ws.zeta + ws.Z @ x[:ws.Z.shape[1]])


def _feasible(ws: HQPWorkspace, ineq: np.ndarray, zeta: np.ndarray) -> bool:
    """The level's inequality rows and every kept row hold at zeta (FEASIBILITY_TOL)."""
    Jz, Cz = ws.J[ineq] @ zeta, ws.kept @ zeta
    tol = FEASIBILITY_TOL
    return bool(np.all(Jz >= ws.lower[ineq] - tol) and np.all(Jz <= ws.upper[ineq] + tol)
                and np.all(Cz >= ws.kept_lower - tol) and np.all(Cz <= ws.kept_upper + tol))


def _close(ws: HQPWorkspace, k: int, zeta: np.ndarray) -> None:
    """Level k ends at zeta; its optimum is fixed for the levels below: Z <- Z null(A),
    and each inequality row kept within [min(lower, J zeta), max(upper, J zeta)], so no
    lower level worsens it (relaxed by the round-off of the levels below)."""
    ws.zeta[:], ws.Z = zeta, ws.next_basis
    rows = np.arange(ws.offsets[k], ws.offsets[k + 1])
    ineq = rows[~ws.equality[rows]]
    Jz = ws.J[ineq] @ zeta
    relax = FEASIBILITY_TOL * (1.0 + np.abs(Jz))
    ws.kept = np.vstack([ws.kept, ws.J[ineq]])
    ws.kept_lower = np.concatenate([ws.kept_lower, np.minimum(ws.lower[ineq], Jz) - relax])
    ws.kept_upper = np.concatenate([ws.kept_upper, np.maximum(ws.upper[ineq], Jz) + relax])
