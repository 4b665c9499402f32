"""Thrust allocation: thruster forces u from a commanded base wrench tau_c = T(q) u.

Two methods (SPEC section 7):

* ``"pinv"``: the thesis' damped pseudoinverse u = T^T (T T^T + lambda^2 I)^-1 tau_c
  (eq. 3.13), then clipped to |u| <= u_max;
* ``"qp"``: the saturated QP min ||W (T u - tau_c)||^2 s.t. max(-u_max, u_prev - du) <= u
  <= min(u_max, u_prev + du), solved lexicographically (stage 1: least wrench error;
  stage 2: least effort ||u||^2 keeping stage 1's wrench), so a demand that the bounds
  allow is reproduced exactly and the error is never larger than pinv + clip's (clipped
  pinv is a feasible point of stage 1). The cascade is solved in three steps: (a) the
  exact minimum-norm T^+ tau_c, if it lies within the bounds, solves both stages with no
  QP; (b) else, when tau_c is in T's range, a small QP over the null space of T finds the
  least-effort exact solution within the bounds; (c) else (or if (b) is infeasible) the
  two stages are solved as QPs over u, stage 1 with a 1e-9 regulariser.

Near-singular T(q). Exactness has a price where T is almost rank-deficient: a straight
USM has no roll authority, and a few degrees of joint deflection give the roll direction a
singular value of ~1e-3, so an exact allocation meets a 0.1 N m roll demand with ~100 N
of opposing thrusts (and chatters in the loop). The thesis' damping lambda exists for
this (eq. 3.13). The QP's counterpart is ``min_singular_value`` (sigma_min, [N/N] for
force directions, [m] for moment ones): demand components along left singular
directions of T whose singular value is below it are dropped before the QP (and show in
the reported wrench error). The default 0 keeps the allocation exact.

Faults (docs/reliability.md). A QP stage that the back-end fails (QPSolveError) degrades
to pinv + clip, recorded in ``AllocationResult.fallback`` and ``fallbacks``. A failed
thruster (:meth:`ThrustAllocator.fail_thruster`) is removed from T(q): the healthy
columns T_h get the demand minus the known wrench of the stuck ones, tau_c - T_s u_s
(mode "zero": u_s = 0), so a demand that T_h can meet is met exactly, and the failed
thrusters are never commanded (their entry of u is the force they give: 0 or u_s).
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass

import numpy as np

from usm_qp import solvers
from usm_qp.errors import ConfigError
from usm_qp.solvers import QPSolveError, get_backend

METHODS = ("pinv", "qp")
FAILURE_MODES = ("zero", "stuck")  # no force / frozen at its last thrust
_STAGE1_REG = 1e-9  # keeps stage 1 strictly convex (only used for unreachable demands)


def check_solver(name: str) -> str:
    """Return ``name`` if the solver registry has it installed, else raise SolverNotFound."""
    get_backend(name)
    return name


def solve_qp(P, q, G=None, h=None, A=None, b=None, lb=None, ub=None, solver="daqp") -> np.ndarray:
    """One QP min 1/2 x^T P x + q^T x s.t. G x <= h, A x = b, lb <= x <= ub, by back-end name.

    The one place where allocation meets a QP back-end: the project's registry
    (:mod:`usm_qp.solvers`). Raises SolverNotFound for an unknown name and QPSolveError
    (a RuntimeError) when the back-end returns no solution.
    """
    return solvers.solve_qp(solvers.QPProblem(P, q, G, h, A, b, lb, ub), solver)


@dataclass(frozen=True)
class AllocationResult:
    """One allocation: thrust u [N], wrench error ||T u - tau_c||, saturation, time [s]."""

    u: np.ndarray
    error: float  # ||T u - tau_c|| (unweighted) [N, N m]
    saturated: bool  # some |u_j| at its bound (within 1e-6 N)
    time: float  # wall time of the allocation [s]
    used_qp: bool  # False when the fast path (exact pseudoinverse in bounds) sufficed
    fallback: str | None = None  # "SOLVER: REASON" when a QP failure fell back to pinv + clip


class ThrustAllocator:
    """Allocate a base wrench to the thrusters (thesis eq. 3.13, and a saturated QP).

    ``damping`` is lambda of eq. 3.13 (pinv only); ``weights`` the diagonal of W (6,);
    The effort term eps ||u||^2 of the single-QP form is replaced by stage 2 of the
    cascade (an exact lexicographic order instead of a small weight);
    ``rate_limit`` [N per call] bounds |u - u_prev| (None: no limit).
    """

    def __init__(self, method: str = "pinv", u_max: float = 40.0, solver: str = "daqp",
                 damping: float = 0.05, weights=None,
                 rate_limit: float | None = None, min_singular_value: float = 0.0):
        if method not in METHODS:
            raise ConfigError(f"allocation method must be one of {', '.join(METHODS)}, "
                              f"not {method!r}")
        if not (u_max > 0.0 and damping >= 0.0):
            raise ConfigError("allocation: need u_max > 0 and damping >= 0")
        if rate_limit is not None and not rate_limit > 0.0:
            raise ConfigError(f"allocation: rate_limit must be > 0 or None, not {rate_limit}")
        w = np.ones(6) if weights is None else np.asarray(weights, dtype=float)
        if w.shape != (6,) or not np.all(w > 0.0):
            raise ConfigError("allocation: weights must be 6 positive numbers")
        if not (np.isfinite(min_singular_value) and min_singular_value >= 0.0):
            raise ConfigError(f"allocation: min_singular_value must be >= 0, "
                              f"not {min_singular_value}")
        self.min_singular_value = float(min_singular_value)
        self.method = method
        self.u_max = float(u_max)
        self.solver = check_solver(solver) if method == "qp" else solver
        self.damping = float(damping)
        self.weights = w
        self.rate_limit = rate_limit
        self.u_prev: np.ndarray | None = None
        self._box: tuple[np.ndarray, np.ndarray] | None = None
        self._inverses: dict[tuple[int, float], tuple[np.ndarray, np.ndarray]] = {}
        self.failed: dict[int, float] = {}  # failed thruster (0-based) -> its force [N]
        self._svd_cache: tuple | None = None  # (T, U, s, Vt) of the allocation in progress
        self.fallbacks: Counter = Counter()  # "SOLVER: REASON" -> allocations degraded
        self._fallback: str | None = None

    def fail_thruster(self, index: int, mode: str = "zero", u_stuck: float = 0.0) -> None:
        """Remove thruster ``index`` (0-based) from the allocation from now on.

        ``mode`` "zero": it gives no force; "stuck": it keeps giving ``u_stuck`` [N],
        which is subtracted from every demand (the fault is assumed detected at once).
        """
        if mode not in FAILURE_MODES:
            raise ConfigError(f"thruster failure mode must be one of "
                              f"{', '.join(FAILURE_MODES)}, not {mode!r}")
        if not (isinstance(index, int | np.integer) and index >= 0 and np.isfinite(u_stuck)):
            raise ConfigError(f"fail_thruster: need an index >= 0 and a finite force, got "
                              f"{index!r}, {u_stuck!r}")
        self.failed[int(index)] = float(u_stuck) if mode == "stuck" else 0.0

    def repair(self) -> None:
        """Every thruster healthy again."""
        self.failed.clear()

    def reset(self) -> None:
        """Forget the previous thrust (the rate limit's reference)."""
        self.u_prev = None

    def _bounds(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        if self._box is None or len(self._box[0]) != m:
            self._box = (np.full(m, -self.u_max), np.full(m, self.u_max))
        lb, ub = self._box
        if self.rate_limit is not None and self.u_prev is not None:
            lb = np.maximum(lb, self.u_prev - self.rate_limit)
            ub = np.minimum(ub, self.u_prev + self.rate_limit)
        return lb, ub

    def _inverse(self, T: np.ndarray, damping: float) -> np.ndarray:
        """T^T (T T^T + damping^2 I)^-1 (m x 6), kept while the same read-only T comes back.

        A controller that reuses T(q) between ticks hands over the same read-only array;
        a writeable or new T is always factorised afresh.
        """
        key = (id(T), damping)
        if not T.flags.writeable and key in self._inverses and self._inverses[key][0] is T:
            return self._inverses[key][1]
        inverse = np.linalg.solve(T @ T.T + damping**2 * np.eye(T.shape[0]), T).T
        if not T.flags.writeable:
            self._inverses = {key: (T, inverse)} | {
                k: v for k, v in self._inverses.items() if v[0] is T}
        return inverse

    def pinv(self, T: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Damped pseudoinverse T^T (T T^T + lambda^2 I)^-1 tau, unclipped (eq. 3.13)."""
        return self._inverse(T, self.damping) @ tau

    def _exact(self, T: np.ndarray, tau: np.ndarray, lb, ub) -> tuple[np.ndarray | None, bool]:
        """Least-effort exact solution in bounds, or None: u = T^+ tau + N z, min ||z||.

        Since T^+ tau is orthogonal to the null space N of T, ||u||^2 = ||T^+ tau||^2 +
        ||z||^2, so the small QP in z (dimension m - rank) is stage 2 of the cascade for a
        demand that stage 1 meets exactly. Returns (u, used_qp).
        """
        # fast path: T^T (T T^T + 1e-12 I)^-1 tau is T^+ tau whenever it reproduces tau
        u0 = self._inverse(T, 1e-6) @ tau
        if np.max(np.abs(T @ u0 - tau)) <= 1e-9 and (u0 >= lb).all() and (u0 <= ub).all():
            return u0, False
        U, s, Vt = self._svd(T)
        rank = int(np.sum(s > 1e-9 * max(s[0], 1.0)))
        u0 = Vt[:rank].T @ ((U[:, :rank].T @ tau) / s[:rank])  # minimum-norm T^+ tau
        if np.max(np.abs(T @ u0 - tau)) > 1e-9:
            return None, False  # tau outside T's range: no exact solution at all
        if np.all(u0 >= lb) and np.all(u0 <= ub):
            return u0, False
        N = Vt[rank:].T
        if N.shape[1] == 0:
            return None, False
        G = np.vstack((N, -N))
        h = np.concatenate((ub - u0, u0 - lb))
        try:
            z = solve_qp(np.eye(N.shape[1]), np.zeros(N.shape[1]), G=G, h=h, solver=self.solver)
        except RuntimeError:  # infeasible: the bounds exclude every exact solution
            return None, True
        u = u0 + N @ z
        if np.all(u >= lb - 1e-9) and np.all(u <= ub + 1e-9):
            return np.clip(u, lb, ub), True
        return None, True

    def _qp(self, T: np.ndarray, tau: np.ndarray, lb, ub) -> tuple[np.ndarray, bool]:
        u, used_qp = self._exact(T, tau, lb, ub)
        if u is not None:
            return u, used_qp
        # stage 1: least weighted wrench error in bounds
        WT = self.weights[:, None] * T
        Wtau = self.weights * tau
        m = T.shape[1]
        P1 = WT.T @ WT + _STAGE1_REG * np.eye(m)
        try:
            u1 = solve_qp(P1, -WT.T @ Wtau, lb=lb, ub=ub, solver=self.solver)
        except QPSolveError as e:  # degrade to the thesis' pinv + clip (eq. 3.13)
            self._fallback = f"{self.solver}: {e.reason}"
            return np.clip(self.pinv(T, tau), lb, ub), True
        u1 = np.clip(u1, lb, ub)
        # stage 2: the same wrench (in T's range), least effort
        U, s, _ = self._svd(T)
        A = U[:, :len(s)][:, s > 1e-9 * max(s[0], 1.0)].T @ T
        try:
            u2 = solve_qp(np.eye(m), np.zeros(m), A=A, b=A @ u1, lb=lb, ub=ub, solver=self.solver)
        except RuntimeError:  # stage 1's optimum sits on the bounds to round-off: keep it
            return u1, True
        u2 = np.clip(u2, lb, ub)
        # keep stage 2 only if it lost no wrench accuracy (solver tolerances)
        if np.linalg.norm(WT @ u2 - Wtau) > np.linalg.norm(WT @ u1 - Wtau) + 1e-9:
            return u1, True
        return u2, True

    def _svd(self, T: np.ndarray):
        """Full SVD of T, computed once per allocation and shared by its stages."""
        cached = self._svd_cache
        if cached is None or cached[0] is not T:
            cached = self._svd_cache = (T, *np.linalg.svd(T, full_matrices=True))
        return cached[1:]

    def _authority(self, T: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """tau without its components along directions of T weaker than min_singular_value."""
        if self.min_singular_value == 0.0:
            return tau
        U, s, _ = self._svd(T)
        s = np.concatenate((s, np.zeros(U.shape[1] - len(s))))
        weak = U[:, s < self.min_singular_value]
        return tau - weak @ (weak.T @ tau)

    def _allocate(self, T: np.ndarray, tau: np.ndarray, lb, ub) -> tuple[np.ndarray, bool]:
        if self.method == "pinv":
            return np.clip(self.pinv(T, tau), lb, ub), False
        return self._qp(T, self._authority(T, tau), lb, ub)

    def _allocate_failed(self, T: np.ndarray, tau: np.ndarray, lb, ub):
        """Allocate on the healthy columns, the stuck thrusters' wrench subtracted."""
        m = T.shape[1]
        if max(self.failed) >= m:
            raise ValueError(f"failed thruster {max(self.failed) + 1} of a T with {m} columns")
        failed = np.zeros(m, dtype=bool)
        failed[list(self.failed)] = True
        u = np.zeros(m)
        u[failed] = [self.failed[j] for j in np.flatnonzero(failed)]
        healthy = ~failed
        if healthy.any():
            u[healthy], used_qp = self._allocate(T[:, healthy], tau - T[:, failed] @ u[failed],
                                                 lb[healthy], ub[healthy])
        return u, bool(healthy.any() and used_qp)

    def allocate(self, T: np.ndarray, tau: np.ndarray) -> AllocationResult:
        """Thruster forces for the commanded base wrench tau (6,) on T(q) (6 x m)."""
        start = time.perf_counter()
        T = np.asarray(T, dtype=float)
        tau = np.asarray(tau, dtype=float)
        if T.shape[0] != 6 or tau.shape != (6,):
            raise ValueError(f"allocation needs T of shape (6, m) and tau (6,), got "
                             f"{T.shape} and {tau.shape}")
        lb, ub = self._bounds(T.shape[1])
        self._fallback = None
        self._svd_cache = None  # an SVD is shared only within this call
        if self.failed:
            u, used_qp = self._allocate_failed(T, tau, lb, ub)
        else:
            u, used_qp = self._allocate(T, tau, lb, ub)
        if self._fallback is not None:
            self.fallbacks[self._fallback] += 1
        elapsed = time.perf_counter() - start
        self.u_prev = u
        saturated = bool(np.abs(u).max() >= self.u_max - 1e-6)
        error = float(np.sqrt(((T @ u - tau) ** 2).sum()))
        return AllocationResult(u, error, saturated, elapsed, used_qp, self._fallback)
