"""Compiled cascades of SRMTP (thesis eq. 3.5) and of the HQP (SPEC 5.2), see usm_qp.jit.

Both work on a *packed* stack (:func:`usm_qp.stack.packed`): every level's rows stacked in priority
order, ``lower <= J zeta <= upper``, a per-row equality flag and the level offsets.
Null-space bases are kept transposed (``Zt``, rows = basis vectors, ``N = Zt^T Zt``) so
that every slice stays contiguous; ``nz = -1`` stands for the identity (nothing fixed
yet). Ranks use the same rule as everywhere in usm-qp: singular values above
RANK_TOL * max(1, sigma_max) count.
"""

from __future__ import annotations

import numpy as np

from usm_qp.jit import jit, monotonic

RANK_TOL = 1e-9  # singular values below RANK_TOL * max(1, sigma_max) count as zero
FEASIBILITY_TOL = 1e-9  # HQP: a candidate this close to feasible skips the QP
MIN_REGULARISATION = 1e-10  # HQP: mu when damping == 0, relative to 1 + ||J_E Z||^2

# HQP integer state (``iv``): next level, nz, kept rows, "zeta is still zero", the
# pending level's basis size and QP size (nz, slack rows); ranks from RANKS on.
K, NZ, NK, ZERO, NB, QN, QP, RANKS = 0, 1, 2, 3, 4, 5, 6, 8


# -- shared helpers ----------------------------------------------------------------------
@jit
def rank_of(s):
    """Numerical rank from singular values (descending)."""
    if s.size == 0:
        return 0
    cut = RANK_TOL * max(1.0, s[0])
    k = 0
    for x in s:
        if x > cut:
            k += 1
    return k


@jit
def _rows(J, values, eq, active, bound, a, b):
    """Level rows a..b that count as equalities: equality rows (at ``values``) and
    activated inequality rows (at ``bound``)."""
    r = 0
    for i in range(a, b):
        if eq[i] or active[i]:
            r += 1
    Jk = np.empty((r, J.shape[1]))
    vk = np.empty(r)
    j = 0
    for i in range(a, b):
        if eq[i] or active[i]:
            Jk[j] = J[i]
            vk[j] = values[i] if eq[i] else bound[i]
            j += 1
    return Jk, vk


@jit
def damped_pinv_apply(Jk, vk, damping):
    """J^dagger v, J^dagger = J^T (J J^T + lambda^2 I)^-1 (thesis eq. 3.3, 3.5); exact
    minimum-norm pseudoinverse (rank cut above) when ``damping = 0``."""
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
    U, s, Vt = decompose(Jk, False)
    k = rank_of(s)
    y = (np.ascontiguousarray(U[:, :k]).T @ vk) / s[:k]
    return np.ascontiguousarray(Vt[:k]).T @ y


@jit
def _householder_qr(B):
    """Complete QR of a tall B (n x m, m <= n) by Householder reflections: Q (n x n,
    orthogonal) and R (m x m, upper triangular) with B = Q[:, :m] R.

    numba's np.linalg.qr gives only the reduced Q; the complement Q[:, m:] is the null
    space of B^T that the cascades need.
    """
    n, m = B.shape
    R = B.copy()
    Q = np.eye(n)
    v = np.empty(n)
    for j in range(m):
        norm = 0.0
        for i in range(j, n):
            norm += R[i, j] * R[i, j]
        norm = np.sqrt(norm)
        if norm == 0.0:
            continue
        alpha = -norm if R[j, j] >= 0.0 else norm
        vv = 0.0
        for i in range(j, n):
            v[i] = R[i, j]
        v[j] -= alpha
        for i in range(j, n):
            vv += v[i] * v[i]
        beta = 2.0 / vv
        for c in range(j, m):  # R <- H_j R
            d = 0.0
            for i in range(j, n):
                d += v[i] * R[i, c]
            d *= beta
            for i in range(j, n):
                R[i, c] -= d * v[i]
        for row in range(n):  # Q <- Q H_j
            d = 0.0
            for i in range(j, n):
                d += Q[row, i] * v[i]
            d *= beta
            for i in range(j, n):
                Q[row, i] -= d * v[i]
    out = np.zeros((m, m))
    for i in range(m):
        for c in range(i, m):
            out[i, c] = R[i, c]
    return Q, out


@jit
def jacobi_svd(A):
    """Thin SVD of a tall A (m x n, m >= n) by one-sided Jacobi rotations (Hestenes):
    U (m x n), s (n,) descending, V (n x n) with A = U diag(s) V^T.

    For the matrices of a tick (n <= ~14) this is a few microseconds less than LAPACK's
    gesdd, whose fixed cost dominates at that size, and it is at least as accurate (the
    singular values to high relative accuracy). Columns of U for zero singular values
    are zero (only U[:, :rank] is ever read).
    """
    m, n = A.shape
    W = np.ascontiguousarray(A.T)  # rows of W = columns of A, orthogonalised in place
    Vt = np.eye(n)  # rows = columns of V
    norms = np.empty(n)
    tol = 4.0 * m * 2.220446049250313e-16
    for _ in range(60):  # sweeps; quadratic convergence: ~5-8 in practice
        for j in range(n):
            acc = 0.0
            for i in range(m):
                acc += W[j, i] * W[j, i]
            norms[j] = acc
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                gamma = 0.0
                for i in range(m):
                    gamma += W[p, i] * W[q, i]
                if gamma == 0.0 or abs(gamma) <= tol * np.sqrt(norms[p] * norms[q]):
                    continue
                rotated = True
                zeta = (norms[q] - norms[p]) / (2.0 * gamma)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                c = 1.0 / np.sqrt(1.0 + t * t)
                sn = c * t
                for i in range(m):
                    wp, wq = W[p, i], W[q, i]
                    W[p, i] = c * wp - sn * wq
                    W[q, i] = sn * wp + c * wq
                for i in range(n):
                    vp, vq = Vt[p, i], Vt[q, i]
                    Vt[p, i] = c * vp - sn * vq
                    Vt[q, i] = sn * vp + c * vq
                norms[p] -= t * gamma
                norms[q] += t * gamma
        if not rotated:
            break
    s = np.empty(n)
    for j in range(n):
        acc = 0.0
        for i in range(m):
            acc += W[j, i] * W[j, i]
        s[j] = np.sqrt(acc)
    order = np.argsort(-s)
    Us, Vs, ss = np.zeros((m, n)), np.empty((n, n)), s[order]
    for j in range(n):
        row = order[j]
        Vs[:, j] = Vt[row]
        if ss[j] > 0.0:
            Us[:, j] = W[row] / ss[j]
    return Us, ss, Vs


@jit
def svd_wide(A):
    """U (m x m), s (m,), V (n x n) of a wide A (m < n) with A = U diag(s) V[:, :m]^T and
    V[:, m:] spanning the rest of R^n (so V[:, rank:] is an orthonormal basis of null(A)).

    A^T = Q1 R (:func:`_householder_qr`) and the SVD of the small square R^T = U S W^T
    (:func:`jacobi_svd`) give A = U S (Q1 W)^T.
    """
    Q, R = _householder_qr(np.ascontiguousarray(A.T))
    m = R.shape[0]
    U, s, W = jacobi_svd(np.ascontiguousarray(R.T))
    V = Q.copy()
    V[:, :m] = np.ascontiguousarray(Q[:, :m]) @ W
    return U, s, V


@jit
def decompose(A, full):
    """U (thin), s, Vt (n x n) of A: rows Vt[rank:] are an orthonormal basis of null(A).

    Wide A: :func:`svd_wide`; tall or square: :func:`jacobi_svd` (``full`` is kept for
    the callers' intent: V is always square, U always thin, which is all they read).
    """
    m, n = A.shape
    if m < n:
        U, s, V = svd_wide(A)
    else:
        U, s, V = jacobi_svd(A)
    return U, s, np.ascontiguousarray(V.T)


@jit
def _project(Zt, nz, A):
    """A Z (A itself when Z is the identity)."""
    if nz < 0:
        return A.copy()
    return A @ np.ascontiguousarray(Zt[:nz]).T


@jit
def _expand(Zt, nz, z):
    """Z z (z itself when Z is the identity)."""
    if nz < 0:
        return z.copy()
    return np.ascontiguousarray(Zt[:nz]).T @ z


@jit
def _shrink(Zt, nz, Vt, k, out):
    """out[:n] = (Z null(A Z))^T from the full SVD's Vt of A Z and its rank k; n."""
    n = Vt.shape[0] - k
    if nz < 0:
        out[:n] = Vt[k:]
    else:
        out[:n] = np.ascontiguousarray(Vt[k:]) @ np.ascontiguousarray(Zt[:nz])
    return n


# -- SRMTP ----------------------------------------------------------------------------
@jit
def _violations(J, lo, hi, eq, active, bound, a, b, zeta, tol):
    """Activate the inactive inequality rows a..b that zeta violates by more than tol
    (at the violated bound); whether any was."""
    hit = False
    for i in range(a, b):
        if eq[i] or active[i]:
            continue
        x = np.dot(J[i], zeta)
        if x > hi[i] + tol or x < lo[i] - tol:
            hit = True
            active[i] = True
            bound[i] = hi[i] if x > hi[i] + tol else lo[i]
    return hit


@jit
def row_space(A):
    """An orthonormal basis (columns, n x rank) of A's row space and rank(A), by the
    one-sided Jacobi SVD of A^T (A is m x n; of A itself when m > n)."""
    m, n = A.shape
    if m <= n:
        Ut, s, _ = jacobi_svd(np.ascontiguousarray(A.T))  # A^T = Ut S W^T
        k = rank_of(s)
        return np.ascontiguousarray(Ut[:, :k]), k
    _, s, V = jacobi_svd(A)
    k = rank_of(s)
    return np.ascontiguousarray(V[:, :k]), k


@jit
def srmtp_solve(J, lo, hi, eq, offs, damping, tol, clock):
    """Thesis eq. 3.5 with the activation rule of eq. 4.19 (usm_qp.resolutions.srmtp).

    The augmented projectors are kept as matrices, N_k = N_(k-1) - R R^T with R an
    orthonormal basis of the row space of J_k N_(k-1) (eq. 3.5's N_12..k: the projector
    onto the null space of every level's rows so far). Returns zeta, ranks (-1: the last
    level's, left to the reports), per-level times [s], the activated rows, the number of
    passes, and the projector before the last level (empty when it is the identity).
    """
    m, nv = J.shape
    L = offs.size - 1
    active = np.zeros(m, np.bool_)
    bound = np.zeros(m)
    has_in = np.zeros(L, np.bool_)
    for j in range(L):
        for i in range(offs[j], offs[j + 1]):
            if not eq[i]:
                has_in[j] = True
    terms = np.zeros((L, nv))  # J_k^+ v_k: depends on level k's own rows only
    fresh = np.zeros(L, np.bool_)
    zetas = np.zeros((L + 1, nv))  # zeta and N before each level
    Ns = np.zeros((L + 1, nv, nv))
    identity = np.zeros(L + 1, np.bool_)  # N is still the identity
    identity[0] = True
    ranks = np.zeros(L, np.int64)
    times = np.zeros(L)
    k, passes = 0, 1
    while k < L:
        t0 = monotonic(clock)
        Jk, vk = _rows(J, lo, eq, active, bound, offs[k], offs[k + 1])
        zeta = zetas[k].copy()
        if Jk.shape[0]:
            if not fresh[k]:
                terms[k] = damped_pinv_apply(Jk, vk, damping)
                fresh[k] = True
            zeta += terms[k] if identity[k] else Ns[k] @ terms[k]  # N J^+ v
        times[k] += monotonic(clock) - t0
        hit = -1
        for j in range(k + 1):  # eq. 4.19: the highest level with a violated row
            if has_in[j] and _violations(J, lo, hi, eq, active, bound, offs[j],
                                         offs[j + 1], zeta, tol):
                hit = j
                break
        if hit >= 0:  # recompute from level `hit` down (the prefix above it stands)
            fresh[hit] = False
            k = hit
            passes += 1
            continue
        t0 = monotonic(clock)
        Ns[k + 1] = Ns[k]
        identity[k + 1] = identity[k]
        if Jk.shape[0] and k < L - 1:
            JN = Jk if identity[k] else Jk @ Ns[k]
            R, ranks[k] = row_space(JN)
            if ranks[k]:
                if identity[k]:
                    Ns[k + 1] = np.eye(nv)
                    identity[k + 1] = False
                Ns[k + 1] -= R @ R.T
        elif Jk.shape[0]:
            ranks[k] = -1  # a diagnostic only: the reports compute it when read
        zetas[k + 1] = zeta
        times[k] += monotonic(clock) - t0
        k += 1
    N_last = np.zeros((0, nv)) if identity[L - 1] else Ns[L - 1].copy()
    return zetas[L].copy(), ranks, times, active, passes, N_last


# -- HQP ----------------------------------------------------------------------------
def hqp_workspace(m: int, nv: int, L: int) -> tuple[np.ndarray, ...]:
    """The cascade's state for m rows, nv columns and L levels (reused across ticks,
    reset by :func:`hqp_step` at the start of each): ints, zeta, Zt, the pending level's
    basis, kept rows ([C | l | u | l - tol | u + tol] per row), per-level times and
    failures."""
    return (np.zeros(RANKS + L, np.int64), np.zeros(nv), np.zeros((nv, nv)),
            np.zeros((nv, nv)), np.zeros((m, nv + 4)), np.zeros(2 * L))


@jit
def _holds(kept, nk, nv, cand):
    """Whether cand meets every kept row (within FEASIBILITY_TOL)."""
    for i in range(nk):
        x = np.dot(kept[i, :nv], cand)
        if x < kept[i, nv + 2] or x > kept[i, nv + 3]:
            return False
    return True


@jit
def _within(J, lo, hi, eq, a, b, cand):
    """The level's inequality rows hold at cand (within FEASIBILITY_TOL)."""
    for i in range(a, b):
        if not eq[i]:
            x = np.dot(J[i], cand)
            if x < lo[i] - FEASIBILITY_TOL or x > hi[i] + FEASIBILITY_TOL:
                return False
    return True


@jit
def _keep(kept, nk, nv, J, lo, hi, eq, a, b, cand):
    """Keep the level's inequality rows within [min(lower, J zeta), max(upper, J zeta)];
    the new number of kept rows."""
    tol = FEASIBILITY_TOL
    for i in range(a, b):
        if eq[i]:
            continue
        z = np.dot(J[i], cand)
        relax = tol * (1.0 + abs(z))
        lower = (lo[i] if lo[i] <= z else z) - relax
        upper = (hi[i] if hi[i] >= z else z) + relax
        kept[nk, :nv] = J[i]
        kept[nk, nv] = lower
        kept[nk, nv + 1] = upper
        kept[nk, nv + 2] = lower - tol
        kept[nk, nv + 3] = upper + tol
        nk += 1
    return nk


@jit
def _qp(J, lo, hi, eq, a, b, A, r, kept, nk, nv, zeta, zero, Zt, nz, mu):
    """The level's QP in x = [z; w] (slack w per inequality row; none without them):
    min 1/2 ||A z - r||^2 + 1/2 ||w||^2 + 1/2 mu ||z||^2 subject to the level's rows
    (with w) and the kept rows, all relative to zeta (z = 0 is feasible)."""
    n = A.shape[1]
    p = 0
    for i in range(a, b):
        if not eq[i]:
            p += 1
    C_kept = _project(Zt, nz, np.ascontiguousarray(kept[:nk, :nv]))
    H = np.zeros((n + p, n + p))
    H[:n, :n] = A.T @ A
    c = np.zeros(n + p)
    c[:n] = -(A.T @ r)
    for i in range(n):
        H[i, i] += mu
    for i in range(p):
        H[n + i, n + i] = 1.0
    C = np.zeros((p + nk, n + p))
    lower = np.empty(p + nk)
    upper = np.empty(p + nk)
    j = 0
    for i in range(a, b):
        if eq[i]:
            continue
        Jz = 0.0 if zero else np.dot(J[i], zeta)
        C[j, :n] = _project(Zt, nz, J[i:i + 1])[0]
        C[j, n + j] = -1.0
        lower[j] = lo[i] - Jz
        upper[j] = hi[i] - Jz
        j += 1
    for i in range(nk):
        Cz = 0.0 if zero else np.dot(kept[i, :nv], zeta)
        C[p + i, :n] = C_kept[i]
        lower[p + i] = min(kept[i, nv] - Cz, 0.0)
        upper[p + i] = max(kept[i, nv + 1] - Cz, 0.0)
    return H, c, C, lower, upper, p


@jit
def hqp_step(J, lo, hi, eq, offs, damping, start, x, failed, iv, zeta, Zt, basis, kept,
             fv, clock):
    """Run the cascade from level iv[K] until a level needs a QP or the stack ends.

    ``start``: a new tick (the workspace is reset, zeta = 0). Otherwise the previous
    call stopped at a QP and is resumed with its solution ``x`` (or ``failed``: the
    level keeps the zeta above it). Returns (level waiting for a QP or
    -1 when done, H, c, C, lower, upper); the QP is min 1/2 x^T H x + c^T x subject to
    lower <= C x <= upper.
    """
    nv = J.shape[1]
    L = offs.size - 1
    if start:
        iv[:] = 0
        iv[NZ], iv[ZERO], iv[QN] = -1, 1, -1
        zeta[:] = 0.0
        fv[:] = 0.0
    k = iv[K]
    no_active = np.zeros(J.shape[0], np.bool_)  # the HQP activates no rows (_rows)
    if iv[QN] >= 0 and k < L:  # resume the level that waited for a QP
        t0 = monotonic(clock)
        if failed:
            fv[L + k] = 1.0
        else:
            zeta += _expand(Zt, iv[NZ], x[:iv[QN]])
            iv[ZERO] = 0
        _finish(J, lo, hi, eq, offs, k, L, iv, zeta, Zt, basis, kept)
        fv[k] += monotonic(clock) - t0
        k += 1
    iv[QN] = -1
    while k < L:
        t0 = monotonic(clock)
        a, b = offs[k], offs[k + 1]
        nz = iv[NZ]
        width = nv if nz < 0 else nz
        last = k == L - 1
        n_eq = 0
        for i in range(a, b):
            if eq[i]:
                n_eq += 1
        cand = zeta.copy()
        iv[NB] = -1
        if n_eq and width:
            Jk, vk = _rows(J, lo, eq, no_active, lo, a, b)  # the equality rows
            A = _project(Zt, nz, Jk)
            r = vk if iv[ZERO] else vk - Jk @ zeta
            U, s, Vt = decompose(A, not last)
            rank = rank_of(s)
            y = np.ascontiguousarray(U[:, :rank]).T @ r
            if damping > 0.0:
                y *= s[:rank] / (s[:rank] * s[:rank] + damping * damping)
            else:
                y /= s[:rank]
            cand += _expand(Zt, nz, np.ascontiguousarray(Vt[:rank]).T @ y)
            iv[RANKS + k] = rank
            if not last:
                iv[NB] = _shrink(Zt, nz, Vt, rank, basis)
        else:
            A, r = np.zeros((0, width)), np.zeros(0)
            iv[RANKS + k] = 0
        has_in = n_eq < b - a
        need_qp = width > 0 and (has_in or iv[NK] > 0) and not (
            _within(J, lo, hi, eq, a, b, cand) and _holds(kept, iv[NK], nv, cand))
        if need_qp:
            mu = damping * damping
            if mu == 0.0:
                mu = MIN_REGULARISATION * (1.0 + np.sum(A * A))
            H, c, C, lower, upper, p = _qp(J, lo, hi, eq, a, b, A, r, kept, iv[NK], nv,
                                           zeta, iv[ZERO] == 1, Zt, nz, mu)
            iv[K], iv[QN], iv[QP] = k, width, p
            fv[k] += monotonic(clock) - t0
            return k, H, c, C, lower, upper
        if n_eq and width:
            zeta[:] = cand
            iv[ZERO] = 0
        _finish(J, lo, hi, eq, offs, k, L, iv, zeta, Zt, basis, kept)
        fv[k] += monotonic(clock) - t0
        k += 1
    iv[K] = L
    return -1, np.zeros((0, 0)), np.zeros(0), np.zeros((0, 0)), np.zeros(0), np.zeros(0)


@jit
def _finish(J, lo, hi, eq, offs, k, L, iv, zeta, Zt, basis, kept):
    """After level k: the next basis (its equality rows fixed) and its kept rows."""
    if k == L - 1:
        return
    nb = iv[NB]
    if nb >= 0:
        Zt[:nb] = basis[:nb]
        iv[NZ] = nb
    iv[NK] = _keep(kept, iv[NK], J.shape[1], J, lo, hi, eq, offs[k], offs[k + 1], zeta)
