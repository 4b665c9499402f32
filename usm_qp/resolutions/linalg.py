"""Small dense linear algebra shared by the resolutions (LAPACK through scipy).

The matrices are tiny (m x 14), so numpy's per-call overhead dominates; these helpers
call LAPACK's dgesvd / dposv directly and fall back to numpy if LAPACK reports an error.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.linalg import lapack

RANK_TOL = 1e-9  # singular values below RANK_TOL * max(1, sigma_max) count as zero


@lru_cache(maxsize=256)
def scaled_eye(m: int, scale: float) -> np.ndarray:
    """scale * I_m, read-only and shared (no allocation on the hot path)."""
    eye = scale * np.eye(m)
    eye.setflags(write=False)
    return eye


def svd(A: np.ndarray, full: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """U, s, Vt of A (``full``: square U and Vt).

    LAPACK's dgesvd: for these small matrices it measured ~7 % faster than dgesdd.
    """
    U, s, Vt, info = lapack.dgesvd(A, compute_uv=1, full_matrices=int(full))
    if info != 0:
        U, s, Vt = np.linalg.svd(A, full_matrices=full)
    return U, s, Vt


def svd_values(A: np.ndarray) -> np.ndarray:
    """Singular values of A, descending."""
    _, s, _, info = lapack.dgesdd(A, compute_uv=0)
    return s if info == 0 else np.linalg.svd(A, compute_uv=False)


def rank_of(s: np.ndarray) -> int:
    """Numerical rank from singular values (descending)."""
    values = s.tolist()  # a few floats: a Python loop beats numpy's per-call cost
    if not values:
        return 0
    s0 = values[0]
    cut = RANK_TOL * (s0 if s0 > 1.0 else 1.0)
    return sum(1 for x in values if x > cut)


def damped_pinv_apply(J: np.ndarray, v: np.ndarray, damping: float) -> np.ndarray:
    """J^dagger v with J^dagger = J^T (J J^T + lambda^2 I)^-1 (thesis eq. 3.3, 3.5).

    ``damping = 0`` gives the exact (minimum-norm) pseudoinverse, singular values below
    RANK_TOL * max(1, sigma_max) treated as zero.
    """
    m = J.shape[0]
    if m == 0:
        return np.zeros(J.shape[1])
    if damping > 0.0:
        if m == 1:  # J J^T + lambda^2 is a positive scalar
            row = J[0]
            return row * (float(v[0]) / (float(row @ row) + damping**2))
        M = J @ J.T
        M += scaled_eye(m, damping**2)
        _, y, info = lapack.dposv(M, v)
        if info != 0:
            y = np.linalg.solve(M, v)
        return y @ J
    U, s, Vt = svd(J, full=False)
    k = rank_of(s)
    return Vt[:k].T @ ((U[:, :k].T @ v) / s[:k])


def lstsq_and_null(A: np.ndarray, r: np.ndarray, damping: float, null: bool = True):
    """One SVD of A: the (damped) least-squares z, a basis of null(A), and rank(A).

    z = argmin ||A z - r||^2 + damping^2 ||z||^2 (the minimum-norm solution when
    damping = 0); the null-space basis uses the exact rank. ``null=False`` skips the
    basis (returned as None; a thin SVD suffices, e.g. for the last level of a stack).
    """
    m, n = A.shape
    if m == 0:
        return np.zeros(n), (np.eye(n) if null else None), 0
    U, s, Vt = svd(A, full=null)
    k = rank_of(s)
    if k < s.shape[0]:
        s = s[:k]
    Ur = r @ (U if U.shape[1] == k else U[:, :k])  # U^T r on the range (slices only if needed)
    y = Ur * (s / (s * s + damping**2)) if damping > 0.0 else Ur / s
    return y @ (Vt if k == Vt.shape[0] else Vt[:k]), (Vt[k:].T if null else None), k


def null_space(A: np.ndarray) -> tuple[np.ndarray, int]:
    """Orthonormal basis of null(A) (columns) and rank(A), by SVD."""
    m, r = A.shape
    if m == 0:
        return np.eye(r), 0
    _, s, Vt = svd(A, full=True)
    k = rank_of(s)
    return Vt[k:].T, k
