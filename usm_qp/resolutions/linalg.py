"""Compiled small-matrix routines of the cascades (numba, usm_qp.jit).

Every matrix of an IK tick is at most ~14 wide; at that size LAPACK's fixed cost per call
dominates, so the cascades use these: a one-sided Jacobi SVD (:func:`jacobi_svd`), a
Householder QR with the complete Q (:func:`householder_qr`, numba's ``np.linalg.qr`` gives
only the reduced one) and, from both, the SVD of a wide matrix with a basis of its null
space (:func:`svd_wide`, :func:`decompose`). Ranks use one rule everywhere in usm-qp:
singular values above ``RANK_TOL * max(1, sigma_max)`` count. tests/test_kernels.py checks
them against numpy's LAPACK SVD.
"""

from __future__ import annotations

import numpy as np

from usm_qp.jit import jit

RANK_TOL = 1e-9  # singular values below RANK_TOL * max(1, sigma_max) count as zero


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
def householder_qr(B):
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

    A^T = Q1 R (:func:`householder_qr`) and the SVD of the small square R^T = U S W^T
    (:func:`jacobi_svd`) give A = U S (Q1 W)^T.
    """
    Q, R = householder_qr(np.ascontiguousarray(A.T))
    m = R.shape[0]
    U, s, W = jacobi_svd(np.ascontiguousarray(R.T))
    V = Q.copy()
    V[:, :m] = np.ascontiguousarray(Q[:, :m]) @ W
    return U, s, V


@jit
def decompose(A):
    """U (thin), s, Vt (n x n) of A: rows Vt[rank:] are an orthonormal basis of null(A).

    Wide A: :func:`svd_wide`; tall or square: :func:`jacobi_svd`.
    """
    m, n = A.shape
    if m < n:
        U, s, V = svd_wide(A)
    else:
        U, s, V = jacobi_svd(A)
    return U, s, np.ascontiguousarray(V.T)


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
