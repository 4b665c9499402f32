"""One weighted QP over the whole stack: the pink / mink baseline (SPEC 5.3).

    minimise   1/2 sum_k w_k ||J_E,k zeta - v_k||^2 + 1/2 damping^2 ||zeta||^2
    subject to lower_I <= J_I zeta <= upper_I   (every level's inequality rows, hard)

Priorities become weights, so lower levels can degrade higher ones (unlike eq. 3.5 and
HQP). If the hard inequalities are infeasible the back-end fails; zeta is then 0 and
every level is reported as ``solver_failed`` (unless a ``fallback`` chain answers,
docs/reliability.md).
"""

from __future__ import annotations

import time

import numpy as np

from usm_qp.errors import TaskError
from usm_qp.resolutions.base import Resolution
from usm_qp.resolutions.fallback import build_chain
from usm_qp.solvers import QPProblem, QPSolveError, get_backend, solve_qp
from usm_qp.stack import LevelRows


class WeightedQP(Resolution):
    """A single QP with one weight per level (default 1, 1e-2, 1e-4, ...).

    ``fallback`` / ``time_budget_s`` as for :class:`~usm_qp.resolutions.hqp.HQP`.
    """

    name = "weighted_qp"

    def __init__(self, solver: str = "proxqp", weights=None, damping: float = 1e-6,
                 fallback=(), time_budget_s: float | None = None, **solver_options):
        damping = float(damping)
        if not np.isfinite(damping) or damping < 0:
            raise TaskError(f"WeightedQP: damping must be finite and >= 0, got {damping}")
        if weights is not None:
            weights = np.asarray(weights, dtype=float).reshape(-1)
            if not np.all(np.isfinite(weights)) or np.any(weights <= 0):
                raise TaskError(f"WeightedQP: weights must be finite and > 0, got {weights}")
        get_backend(solver)
        self.solver, self.weights, self.damping = solver, weights, damping
        self.solver_options = solver_options
        chain = build_chain("WeightedQP", fallback,
                            lambda s: WeightedQP(s, weights, damping), damping)
        if chain or time_budget_s is not None:
            self.set_fallback(chain, time_budget_s)

    def _level_weights(self, n: int) -> np.ndarray:
        if self.weights is None:
            return 1e-2 ** np.arange(n)
        if self.weights.shape != (n,):
            raise TaskError(f"WeightedQP: {self.weights.size} weights for {n} levels")
        return self.weights

    def _solve(self, levels: list[LevelRows]):
        t0 = time.perf_counter()
        nv = levels[0].nv
        H = max(self.damping**2, 1e-12) * np.eye(nv)
        c = np.zeros(nv)
        G_rows, h_rows = [], []
        for w, lv in zip(self._level_weights(len(levels)), levels, strict=True):
            E = lv.equality
            JE, vE = lv.J[E], lv.lower[E]
            H += w * JE.T @ JE
            c -= w * JE.T @ vE
            JI = lv.J[~E]
            G_rows += [JI, -JI]
            h_rows += [lv.upper[~E], -lv.lower[~E]]
        G, h = np.vstack(G_rows), np.concatenate(h_rows)
        try:
            zeta, failed = solve_qp(QPProblem(H, c, G, h), self.solver,
                                    **self.solver_options), False
        except QPSolveError:
            if self.strict:  # a fallback chain answers instead
                raise
            zeta, failed = np.zeros(nv), True
        elapsed = time.perf_counter() - t0

        def reports():
            return [self._report(lv, zeta, int(np.linalg.matrix_rank(lv.J)) if lv.dim else 0,
                                 elapsed / len(levels), failed=failed) for lv in levels]

        return zeta, reports, {"solver": self.solver}
