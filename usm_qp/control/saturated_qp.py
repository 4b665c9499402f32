"""The saturated thrust-allocation QP as a lexicographic cascade (beyond thesis eq. 3.13).

    stage 1:  min ||W (T u - tau)||^2         s.t.  lb <= u <= ub
    stage 2:  min ||u||^2  keeping stage 1's wrench T u,  lb <= u <= ub

A demand that the bounds allow is reproduced exactly and the error is never larger than
pinv + clip's (clipped pinv is a feasible point of stage 1). Solved in three steps: (a)
the exact minimum-norm T^+ tau, if it lies within the bounds, solves both stages with no
QP; (b) else, when tau is in T's range, a small QP over the null space of T finds the
least-effort exact solution within the bounds; (c) else (or if (b) is infeasible) the two
stages are solved as QPs over u, stage 1 with a 1e-9 regulariser.

:class:`Factors` holds the factorisations of one T (damped inverses, full SVD), so that
the allocator can keep them while T(q) does not change.
"""

from __future__ import annotations

import numpy as np

import usm_qp.solvers as solvers
from usm_qp.control.allocation_kernel import PIVOT_TOL
from usm_qp.solvers import QPSolveError

STAGE1_REG = 1e-9  # keeps stage 1 strictly convex (only used for unreachable demands)


def solve_qp(P, q, G=None, h=None, A=None, b=None, lb=None, ub=None, solver="daqp") -> np.ndarray:
    """One QP min 1/2 x^T P x + q^T x s.t. G x <= h, A x = b, lb <= x <= ub, by back-end name.

    The one place where allocation meets a QP back-end: the project's registry
    (:mod:`usm_qp.solvers`). Raises SolverNotFound for an unknown name and QPSolveError
    (a RuntimeError) when the back-end returns no solution.
    """
    return solvers.solve_qp(solvers.QPProblem(P, q, G, h, A, b, lb, ub), solver)


class Factors:
    """The factorisations of one T (6 x m): damped inverses by damping, and its full SVD."""

    def __init__(self, T: np.ndarray):
        self.T = np.array(T, order="K")  # a copy in T's memory order (same rounding)
        self.key = (T.shape, T.tobytes())  # the values it was built from
        self._inverses: dict[float, np.ndarray] = {}
        self._svd: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def of(self, T: np.ndarray) -> bool:
        """Whether these are the factorisations of T (same shape, same values)."""
        return self.key[0] == T.shape and self.key[1] == T.tobytes()

    def inverse(self, damping: float) -> np.ndarray:
        """T^T (T T^T + damping^2 I)^-1 (m x 6), the damped pseudoinverse of eq. 3.13.

        Solved as written while damping^2 >= PIVOT_TOL x trace(T T^T + damping^2 I) (its
        condition number is then below 1 / PIVOT_TOL); else, as the compiled kernel does
        too, through the SVD: sum_i s_i / (s_i^2 + damping^2) v_i u_i^T, the same matrix
        without forming T T^T. At damping 0 that is the formula's limit, the Moore-Penrose
        pseudoinverse T^+ (singular values cut as :meth:`rank` cuts them): T^+ tau is the
        least-squares wrench with the least thrust, also where T T^T is singular (a
        straight USM has no roll authority).
        """
        inverse = self._inverses.get(damping)
        if inverse is None:
            T = self.T
            G = T @ T.T + damping**2 * np.eye(T.shape[0])
            if damping**2 >= PIVOT_TOL * np.trace(G):
                inverse = np.linalg.solve(G, T).T
            else:
                U, s, Vt = self.svd()
                k = self.rank() if damping == 0.0 else len(s)  # s / (s^2 + damping^2)
                s = s[:k]
                inverse = (Vt[:k].T * (s / (s**2 + damping**2))) @ U[:, :k].T
            self._inverses[damping] = inverse
        return inverse

    def svd(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Full SVD (U, s, Vt) of T."""
        if self._svd is None:
            self._svd = np.linalg.svd(self.T, full_matrices=True)
        return self._svd

    def rank(self) -> int:
        """Numerical rank of T (singular values above 1e-9 of the largest, or of 1)."""
        s = self.svd()[1]
        return int(np.sum(s > 1e-9 * max(s[0], 1.0)))


def _interval_minimum(n: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """argmin z^2 s.t. lower <= n z <= upper, z a scalar: the QP of
    :func:`exact_allocation` for a one-dimensional null space, in closed form.

    Each row with n_i != 0 bounds z to an interval; 0 clipped to their intersection is
    the minimiser. An empty intersection (or a row n_i = 0 whose bounds exclude 0) has
    no solution: then the midpoint of the (crossed) bounds comes back, which the caller's
    bound check rejects, as it rejects an infeasible QP's answer.
    """
    moving = np.abs(n) > 1e-12
    a, b = lower[moving] / n[moving], upper[moving] / n[moving]
    lo = float(np.minimum(a, b).max(initial=-np.inf))
    hi = float(np.maximum(a, b).min(initial=np.inf))
    if lo <= hi:
        return min(max(0.0, lo), hi)
    return 0.5 * (lo + hi)


def exact_allocation(f: Factors, tau: np.ndarray, lb, ub,
                     solver: str) -> tuple[np.ndarray | None, bool]:
    """Least-effort exact solution in bounds, or None: u = T^+ tau + N z, min ||z||.

    Since T^+ tau is orthogonal to the null space N of T, ||u||^2 = ||T^+ tau||^2 +
    ||z||^2, so the small QP in z (dimension m - rank) is stage 2 of the cascade for a
    demand that stage 1 meets exactly; of dimension 1 (one thruster more than T's rank,
    the common case) it is solved in closed form (:func:`_interval_minimum`). Returns
    (u, used_qp): used_qp is True whenever that QP was needed.
    """
    T = f.T
    # fast path: T^T (T T^T + 1e-12 I)^-1 tau is T^+ tau whenever it reproduces tau
    u0 = f.inverse(1e-6) @ tau
    if np.max(np.abs(T @ u0 - tau)) <= 1e-9 and (u0 >= lb).all() and (u0 <= ub).all():
        return u0, False
    U, s, Vt = f.svd()
    rank = f.rank()
    u0 = Vt[:rank].T @ ((U[:, :rank].T @ tau) / s[:rank])  # minimum-norm T^+ tau
    if np.max(np.abs(T @ u0 - tau)) > 1e-9:
        return None, False  # tau outside T's range: no exact solution at all
    if np.all(u0 >= lb) and np.all(u0 <= ub):
        return u0, False
    N = Vt[rank:].T
    if N.shape[1] == 0:
        return None, False
    if N.shape[1] == 1:  # one free direction: the QP's feasible set is an interval
        u = u0 + N[:, 0] * _interval_minimum(N[:, 0], lb - u0, ub - u0)
    else:
        G = np.vstack((N, -N))
        h = np.concatenate((ub - u0, u0 - lb))
        try:
            z = solve_qp(np.eye(N.shape[1]), np.zeros(N.shape[1]), G=G, h=h, solver=solver)
        except RuntimeError:  # infeasible: the bounds exclude every exact solution
            return None, True
        u = u0 + N @ z
    if np.all(u >= lb - 1e-9) and np.all(u <= ub + 1e-9):
        return np.clip(u, lb, ub), True
    return None, True


def saturated_allocation(f: Factors, tau: np.ndarray, lb, ub, weights: np.ndarray,
                         solver: str) -> tuple[np.ndarray, bool]:
    """The cascade's u (stages 1 and 2) and whether a QP was needed.

    Raises QPSolveError when stage 1's back-end fails (the caller degrades).
    """
    u, used_qp = exact_allocation(f, tau, lb, ub, solver)
    if u is not None:
        return u, used_qp
    # stage 1: least weighted wrench error in bounds
    T = f.T
    WT = weights[:, None] * T
    Wtau = weights * tau
    m = T.shape[1]
    P1 = WT.T @ WT + STAGE1_REG * np.eye(m)
    u1 = np.clip(solve_qp(P1, -WT.T @ Wtau, lb=lb, ub=ub, solver=solver), lb, ub)
    # stage 2: the same wrench (in T's range), least effort
    U, s, _ = f.svd()
    A = U[:, :len(s)][:, s > 1e-9 * max(s[0], 1.0)].T @ T
    try:
        u2 = solve_qp(np.eye(m), np.zeros(m), A=A, b=A @ u1, lb=lb, ub=ub, solver=solver)
    except RuntimeError:  # stage 1's optimum sits on the bounds to round-off: keep it
        return u1, True
    u2 = np.clip(u2, lb, ub)
    # keep stage 2 only if it lost no wrench accuracy (solver tolerances)
    if np.linalg.norm(WT @ u2 - Wtau) > np.linalg.norm(WT @ u1 - Wtau) + 1e-9:
        return u1, True
    return u2, True


__all__ = ["STAGE1_REG", "Factors", "QPSolveError", "exact_allocation",
           "saturated_allocation", "solve_qp"]
