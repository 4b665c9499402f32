"""Compiled fast paths of the thrust allocation (thesis eq. 3.13, and the saturated QP's
exact step), one call per allocation.

In numpy a 6 x 7 allocation is a dozen calls of ~1-3 us each (a full SVD alone ~20 us)
for a few hundred flops, and the closed loop allocates every tick on a new T(q). The
readable forms are :meth:`usm_qp.control.allocation.ThrustAllocator.pinv` (then
``np.clip``) and ``ThrustAllocator._authority`` followed by
:func:`usm_qp.control.saturated_qp.exact_allocation`; tests/test_fast_paths.py checks
these kernels against them and against numpy's SVD.

* :func:`damped_allocation`: u = clip(T^T (T T^T + lambda^2 I)^-1 tau, lb, ub), the
  thesis' damped pseudoinverse, by a Cholesky solve of the 6 x 6 system. A pivot below
  PIVOT_TOL x trace(T T^T + lambda^2 I) means the system is singular to round-off (lambda
  0 on a rank-deficient T, or T nearly so): then it returns False and the caller takes
  the reference's SVD (the Moore-Penrose pseudoinverse at lambda 0). Shipped dampings
  (lambda^2 above ~1e-5 trace(T T^T)) stay well clear of the floor.
* :func:`exact_allocation_in_bounds`: the QP method's step (a): the demand without its
  components along left singular directions of T weaker than ``min_singular_value``,
  then the exact minimum-norm solution T^+ demand; True when that solution reproduces
  the demand (to EXACT_TOL) and lies within the bounds (then no QP is needed), else
  False and the caller takes the numpy route (SVD, QPs). The singular directions come
  from a Jacobi eigendecomposition of the Gram matrix T T^T. Its squared condition
  number cannot resolve singular values below ~1e-8 sigma_max, so directions below
  GRAM_RANK_TOL are left out; a demand with a component along one fails the exact test
  and goes the numpy way, so a returned True is always an exact, in-bounds answer.

Plain loops only (no LAPACK, no sorting): every kernel compiles in well under a second.
"""

from __future__ import annotations

import math

import numpy as np

from usm_qp.jit import jit

EXACT_TOL = 1e-9  # max |T u - demand| of an exact allocation (saturated_qp.exact_allocation)
GRAM_RANK_TOL = 1e-12  # eigenvalues of T T^T below this x the largest count as zero
PIVOT_TOL = 1e-7  # a Cholesky pivot below this x the trace: singular to round-off


@jit
def _cholesky_solve(M, b, y):
    """y = M^-1 b for a symmetric positive definite M (n x n), by Cholesky; False when a
    pivot falls below PIVOT_TOL x trace(M) (M singular, or too near it to round-off)."""
    n = M.shape[0]
    floor = 0.0
    for j in range(n):
        floor += M[j, j]
    floor *= PIVOT_TOL
    L = np.zeros((n, n))
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > floor:
            return False
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            acc = M[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = acc / L[j, j]
    for i in range(n):  # L y = b, then L^T y = y
        acc = b[i]
        for k in range(i):
            acc -= L[i, k] * y[k]
        y[i] = acc / L[i, i]
    for i in range(n - 1, -1, -1):
        acc = y[i]
        for k in range(i + 1, n):
            acc -= L[k, i] * y[k]
        y[i] = acc / L[i, i]
    return True


@jit
def _gram(T, damping):
    """T T^T + damping^2 I (n x n)."""
    n, m = T.shape
    G = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            acc = 0.0
            for k in range(m):
                acc += T[i, k] * T[j, k]
            G[i, j] = G[j, i] = acc
        G[i, i] += damping * damping
    return G


@jit
def damped_allocation(T, tau, damping, lb, ub, u):
    """u (m,) = clip(T^T (T T^T + damping^2 I)^-1 tau, lb, ub) (thesis eq. 3.13);
    False (u untouched) when T T^T + damping^2 I is singular to round-off (damping 0 on a
    rank-deficient T): the caller then takes the SVD route."""
    n, m = T.shape
    y = np.empty(n)
    if not _cholesky_solve(_gram(T, damping), tau, y):
        return False
    for j in range(m):
        acc = 0.0
        for i in range(n):
            acc += T[i, j] * y[i]
        u[j] = min(max(acc, lb[j]), ub[j])
    return True


@jit
def _symmetric_eigen(G):
    """Eigenvalues w (n,) and eigenvectors (columns of V) of a symmetric G (cyclic
    Jacobi rotations)."""
    n = G.shape[0]
    A, V = G.copy(), np.eye(n)
    for _ in range(50):
        off, scale = 0.0, 0.0
        for p in range(n):
            scale += A[p, p] * A[p, p]
            for q in range(p + 1, n):
                off += A[p, q] * A[p, q]
        if off <= 1e-32 * scale:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                if A[p, q] == 0.0:
                    continue
                theta = (A[q, q] - A[p, p]) / (2.0 * A[p, q])
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):  # A <- A J (columns p, q), then J^T A (rows p, q)
                    akp, akq = A[k, p], A[k, q]
                    A[k, p], A[k, q] = c * akp - s * akq, s * akp + c * akq
                for k in range(n):
                    apk, aqk = A[p, k], A[q, k]
                    A[p, k], A[q, k] = c * apk - s * aqk, s * apk + c * aqk
                for k in range(n):
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p], V[k, q] = c * vkp - s * vkq, s * vkp + c * vkq
    w = np.empty(n)
    for p in range(n):
        w[p] = A[p, p]
    return w, V


@jit
def exact_allocation_in_bounds(T, tau, min_singular_value, lb, ub, u):
    """Step (a) of the QP allocation into u (m,): True when the exact minimum-norm
    solution of the demand (weak directions dropped) lies within [lb, ub]."""
    n, m = T.shape
    w, Z = _symmetric_eigen(_gram(T, 0.0))  # T T^T = Z diag(sigma^2) Z^T
    cut = GRAM_RANK_TOL * max(1.0, w.max())
    floor = min_singular_value * min_singular_value
    y = np.zeros(n)  # (T T^T)^+ demand, demand = the strong part of tau
    demand = np.zeros(n)
    for j in range(n):
        if min_singular_value > 0.0 and w[j] < floor:
            continue  # a weak direction: dropped from the demand (ThrustAllocator._authority)
        c = 0.0
        for i in range(n):
            c += Z[i, j] * tau[i]
        for i in range(n):
            demand[i] += c * Z[i, j]
        if w[j] > cut:  # in the range: the minimum-norm solution follows it
            for i in range(n):
                y[i] += c / w[j] * Z[i, j]
    for k in range(m):  # u = T^T y, the minimum-norm solution
        acc = 0.0
        for i in range(n):
            acc += T[i, k] * y[i]
        u[k] = acc
    for i in range(n):
        acc = -demand[i]
        for k in range(m):
            acc += T[i, k] * u[k]
        if abs(acc) > EXACT_TOL:
            return False  # the demand is outside T's (resolvable) range
    inside = True
    for k in range(m):
        if u[k] < lb[k] or u[k] > ub[k]:
            inside = False
    return inside
