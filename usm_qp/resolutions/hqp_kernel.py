"""Compiled HQP cascade: a lexicographic cascade with null-space-basis elimination.

The functions :func:`workspace`, :func:`start`, :func:`needs_qp`, :func:`level_qp` and
:func:`accept` have the arguments and results of the same names in
:mod:`usm_qp.resolutions.hqp_reference` (read those first: the maths is there). The
state of a tick lives in a named workspace (:class:`HQPWorkspace`, a numba structref),
the null-space basis kept transposed (rows ``basis[:n_free]`` are the basis vectors, so
every slice stays contiguous); the small SVDs are those of
:mod:`usm_qp.resolutions.linalg`.
"""

from __future__ import annotations

import numpy as np
from numba.core import types
from numba.experimental import structref

from usm_qp.jit import jit
from usm_qp.resolutions.hqp_reference import FEASIBILITY_TOL, MIN_REGULARISATION
from usm_qp.resolutions.linalg import decompose, rank_of


@structref.register
class HQPWorkspaceType(types.StructRef):
    """numba type of :class:`HQPWorkspace`."""

    def preprocess_fields(self, fields):
        """Field types without literal values (numba's structref convention)."""
        return tuple((name, types.unliteral(t)) for name, t in fields)


class HQPWorkspace(structref.StructRefProxy):
    """One tick of the compiled cascade: the packed rows and damping; zeta*; the basis
    (rows ``basis[:n_free]``; ``identity`` while nothing is fixed, which saves the products
with I) of the null space the levels above left; the kept rows
    ``kept[:n_kept]`` with their bounds; per-level ranks; and the open ``level``: its
    ``candidate``, ``next_basis[:n_next]`` and, for its QP, ``A``, ``r`` and ``mu``.
    Built by :func:`start`, read and written by the kernels."""


structref.define_boxing(HQPWorkspaceType, HQPWorkspace)
_VECTOR, _MATRIX = types.float64[::1], types.float64[:, ::1]
_WORKSPACE = HQPWorkspaceType([
    ("J", _MATRIX), ("lower", _VECTOR), ("upper", _VECTOR), ("equality", types.boolean[::1]),
    ("offsets", types.int64[::1]), ("damping", types.float64),
    ("zeta", _VECTOR), ("basis", _MATRIX), ("n_free", types.int64),
    ("identity", types.boolean),
    ("candidate", _VECTOR), ("next_basis", _MATRIX), ("n_next", types.int64),
    ("kept", _MATRIX), ("kept_lower", _VECTOR), ("kept_upper", _VECTOR),
    ("n_kept", types.int64), ("ranks", types.int64[::1]),
    ("level", types.int64), ("A", _MATRIX), ("r", _VECTOR), ("mu", types.float64),
])


@jit
def workspace(m, nv):
    """A workspace for stacks of up to m rows of width nv (reused across ticks)."""
    ws = structref.new(_WORKSPACE)
    ws.basis, ws.next_basis, ws.candidate = np.empty((nv, nv)), np.empty((nv, nv)), np.empty(nv)
    ws.kept, ws.kept_lower, ws.kept_upper = np.empty((m, nv)), np.empty(m), np.empty(m)
    ws.J, ws.lower, ws.upper = np.empty((0, nv)), np.empty(0), np.empty(0)
    ws.equality, ws.offsets = np.empty(0, np.bool_), np.zeros(1, np.int64)
    ws.zeta, ws.ranks, ws.A, ws.r = np.empty(nv), np.empty(0, np.int64), np.empty((0, nv)), \
        np.empty(0)
    return ws


@jit
def start(ws, J, lower, upper, equality, offsets, damping, zeta, ranks):
    """A new tick: zeta = 0, the basis is I (nothing fixed yet), no kept rows. ``zeta``
    (nv,) and ``ranks`` (L,) receive the tick's results."""
    ws.J, ws.lower, ws.upper, ws.equality, ws.offsets = J, lower, upper, equality, offsets
    ws.damping, ws.zeta, ws.ranks = damping, zeta, ranks
    zeta[:] = 0.0
    ranks[:] = 0
    nv = J.shape[1]
    ws.basis[:] = 0.0
    for i in range(nv):
        ws.basis[i, i] = 1.0
    ws.n_free, ws.n_next, ws.identity, ws.n_kept, ws.level = nv, nv, True, 0, -1


@jit
def _equality_rows(ws, a, b):
    """Rows a..b of the level with ``equality``: J_E and v_E."""
    r = 0
    for i in range(a, b):
        if ws.equality[i]:
            r += 1
    J_E, v_E = np.empty((r, ws.J.shape[1])), np.empty(r)
    j = 0
    for i in range(a, b):
        if ws.equality[i]:
            J_E[j], v_E[j] = ws.J[i], ws.lower[i]
            j += 1
    return J_E, v_E


@jit
def _project(ws, A):
    """A Z: rows of A in the coordinates of the basis."""
    if ws.identity:
        return A.copy()
    return A @ np.ascontiguousarray(ws.basis[:ws.n_free]).T


@jit
def _expand(ws, z):
    """Z z: a step in the basis' coordinates as a step in zeta."""
    if ws.identity:
        return z.copy()
    return np.ascontiguousarray(ws.basis[:ws.n_free]).T @ z


@jit
def _candidate(ws, k):
    """Level k's damped least-squares candidate and the next basis Z null(J_E Z) (when
    the level fixes directions); it keeps A = J_E Z and r = v_E - J_E zeta* for its QP."""
    n = ws.n_free
    J_E, v_E = _equality_rows(ws, ws.offsets[k], ws.offsets[k + 1])
    ws.candidate[:] = ws.zeta
    if J_E.shape[0] == 0 or n == 0:  # nothing fixed: the basis stays
        ws.n_next, ws.ranks[k] = n, 0
        ws.A, ws.r = np.zeros((0, n)), np.zeros(0)
        return
    A, r = _project(ws, J_E), v_E - J_E @ ws.zeta
    U, s, Vt = decompose(A)
    rank = rank_of(s)
    y = np.ascontiguousarray(U[:, :rank]).T @ r
    lam2 = ws.damping * ws.damping
    for i in range(rank):
        y[i] *= s[i] / (s[i] * s[i] + lam2)  # 1 / s without damping
    ws.candidate += _expand(ws, np.ascontiguousarray(Vt[:rank]).T @ y)
    ws.n_next = n - rank
    if rank == 0 or k == ws.offsets.size - 2:  # nothing fixed, or no level below
        pass
    elif ws.identity:
        ws.next_basis[:n - rank] = Vt[rank:]
    else:
        ws.next_basis[:n - rank] = np.ascontiguousarray(Vt[rank:]) @ ws.basis[:n]
    ws.ranks[k] = rank
    ws.A, ws.r = A, r


@jit
def _feasible(ws, a, b, zeta):
    """The level's inequality rows and every kept row hold at zeta (FEASIBILITY_TOL)."""
    tol = FEASIBILITY_TOL
    for i in range(a, b):
        if not ws.equality[i]:
            x = np.dot(ws.J[i], zeta)
            if x < ws.lower[i] - tol or x > ws.upper[i] + tol:
                return False
    for i in range(ws.n_kept):
        x = np.dot(ws.kept[i], zeta)
        if x < ws.kept_lower[i] - tol or x > ws.kept_upper[i] + tol:
            return False
    return True


@jit
def _close(ws, k, zeta):
    """Level k ends at zeta: the next basis, and its inequality rows kept within
    [min(lower, J zeta), max(upper, J zeta)] (relaxed by the round-off below)."""
    ws.zeta[:] = zeta
    if ws.n_next < ws.n_free:  # the level fixed directions: the smaller basis
        ws.basis, ws.next_basis = ws.next_basis, ws.basis
        ws.identity = False
    ws.n_free = ws.n_next
    for i in range(ws.offsets[k], ws.offsets[k + 1]):
        if ws.equality[i]:
            continue
        x = np.dot(ws.J[i], zeta)
        relax = FEASIBILITY_TOL * (1.0 + abs(x))
        ws.kept[ws.n_kept] = ws.J[i]
        ws.kept_lower[ws.n_kept] = min(ws.lower[i], x) - relax
        ws.kept_upper[ws.n_kept] = max(ws.upper[i], x) + relax
        ws.n_kept += 1


@jit
def needs_qp(ws, k):
    """Open level k: its closed-form candidate closes it when feasible (False); else its
    QP is needed (True), built by :func:`level_qp`. See hqp_reference.needs_qp."""
    _candidate(ws, k)
    ws.level = k
    if ws.n_free == 0 or _feasible(ws, ws.offsets[k], ws.offsets[k + 1], ws.candidate):
        _close(ws, k, ws.candidate)
        return False
    ws.mu = ws.damping * ws.damping
    if ws.mu == 0.0:
        ws.mu = MIN_REGULARISATION * (1.0 + np.sum(ws.A * ws.A))
    return True


@jit
def level_qp(ws):
    """(H, c, C, lower, upper) of the open level's QP in x = [z; w]: min 1/2 x^T H x +
    c^T x s.t. lower <= C x <= upper (hqp_reference.level_qp)."""
    n, k = ws.n_free, ws.level
    rows = np.array([i for i in range(ws.offsets[k], ws.offsets[k + 1])
                     if not ws.equality[i]], dtype=np.int64)
    p, q = rows.size, ws.n_kept
    H, c = np.zeros((n + p, n + p)), np.zeros(n + p)
    H[:n, :n] = ws.A.T @ ws.A
    c[:n] = -(ws.A.T @ ws.r)
    for i in range(n):
        H[i, i] += ws.mu
    for j in range(p):
        H[n + j, n + j] = 1.0
    C, lower, upper = np.zeros((p + q, n + p)), np.empty(p + q), np.empty(p + q)
    for j in range(p):
        i = rows[j]
        Jz = np.dot(ws.J[i], ws.zeta)
        C[j, :n] = _project(ws, ws.J[i:i + 1])[0]
        C[j, n + j] = -1.0
        lower[j], upper[j] = ws.lower[i] - Jz, ws.upper[i] - Jz
    if q:
        C[p:, :n] = _project(ws, np.ascontiguousarray(ws.kept[:q]))
    for j in range(q):
        Cz = np.dot(ws.kept[j], ws.zeta)
        lower[p + j] = min(ws.kept_lower[j] - Cz, 0.0)
        upper[p + j] = max(ws.kept_upper[j] - Cz, 0.0)
    return H, c, C, lower, upper


@jit
def accept(ws, x):
    """Close the open level at zeta* + Z z, x = [z; w] its QP's solution
    (hqp_reference.accept)."""
    _close(ws, ws.level, ws.zeta + _expand(ws, np.ascontiguousarray(x[:ws.n_free])))
