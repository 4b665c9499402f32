"""One weighted QP over the whole stack: the pink / mink baseline.

    minimise   1/2 sum_k w_k ||J_E,k zeta - v_k||^2 + 1/2 damping^2 ||zeta||^2
    subject to lower_I <= J_I zeta <= upper_I   (every level's inequality rows, hard)

Priorities become weights, so lower levels can degrade higher ones (unlike eq. 3.5 and
HQP). If the back-end fails (e.g. the hard inequalities are infeasible) the QP is
recovered like an HQP level (:mod:`usm_qp.resolutions.recovery`: cold retry, next
back-end, the activation rule of eq. 4.19) and ``Solution.degraded`` says so.
"""

from __future__ import annotations

import time

import numpy as np

from usm_qp.checks import as_float, as_vector
from usm_qp.errors import ResolutionError
from usm_qp.resolutions.base import Resolution
from usm_qp.resolutions.recovery import LevelSolver
from usm_qp.solvers import check_options, get_backend
from usm_qp.stack import StackRows


class WeightedQP(Resolution):
    """A single QP with one weight per level (default 1, 1e-2, 1e-4, ...)."""

    name = "weighted_qp"

    def __init__(self, solver: str = "proxqp", weights=None, damping: float = 1e-6,
                 **solver_options):
        super().__init__()
        self.damping = as_float(damping, "WeightedQP: damping", ge=0.0,
                                error=ResolutionError)
        self.weights = None if weights is None else as_vector(
            weights, "WeightedQP: weights", error=ResolutionError)
        if self.weights is not None and (not self.weights.size or np.any(self.weights <= 0)):
            raise ResolutionError(f"WeightedQP: weights must be numbers > 0, one per level, "
                                  f"got {weights!r}")
        get_backend(solver)  # SolverNotFound now, not in a solve
        self.solver = solver
        self.solver_options = check_options(solver, solver_options,
                                            "WeightedQP: solver options", ResolutionError)
        self._qp = LevelSolver(solver, **solver_options)

    @property
    def label(self) -> str:
        """The back-end's name."""
        return self.solver

    def diagnostics(self) -> dict:
        """:meth:`Resolution.diagnostics` plus ``qps``: QPs sent to a back-end."""
        return {**super().diagnostics(), "qps": self._qp.qps}

    def _level_weights(self, n: int) -> np.ndarray:
        if self.weights is None:
            return 1e-2 ** np.arange(n)
        if self.weights.shape != (n,):
            raise ResolutionError(f"WeightedQP: {self.weights.size} weights for {n} levels")
        return self.weights

    def _qp_of(self, rows: StackRows):
        """(H, c, C, lower, upper) of the weighted QP."""
        nv = rows.nv
        w = np.repeat(self._level_weights(len(rows)), np.diff(rows.offsets))
        E = rows.equality
        JE, vE, wE = rows.J[E], rows.lower[E], w[E]
        H = JE.T @ (wE[:, None] * JE) + max(self.damping**2, 1e-12) * np.eye(nv)
        c = -JE.T @ (wE * vE)
        return H, c, rows.J[~E], rows.lower[~E], rows.upper[~E]

    def _solve(self, rows: StackRows, recover: bool):
        t0 = time.perf_counter()
        zeta, fault = self._qp.solve(self._qp_of(rows), None, "weighted QP", recover)
        elapsed = time.perf_counter() - t0
        L = len(rows)

        def reports():
            ranks = [_rank(rows.level(k).J) for k in range(L)]
            return self._reports(rows, zeta, ranks, [elapsed / L] * L,
                                 recovered=range(L) if fault is not None else ())

        return zeta, reports, {"solver": self.solver}, () if fault is None else (fault,)


def _rank(J: np.ndarray) -> int:
    return int(np.linalg.matrix_rank(J)) if J.size else 0
