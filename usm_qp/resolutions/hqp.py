"""Hierarchical QP: a lexicographic cascade with null-space-basis elimination.

Level k (thesis eq. 3.5's priority order) solves, in the reduced variable z with
zeta = zeta*_{k-1} + Z_{k-1} z (Z an orthonormal basis of the null space of every
higher level's equality rows, by SVD):

    minimise   1/2 ||J_E Z z - (v_E - J_E zeta*)||^2 + 1/2 ||w||^2 + 1/2 mu ||z||^2
    subject to lower_I <= J_I (zeta* + Z z) - w <= upper_I      (own inequalities, slack w)
               l_acc <= C_acc (zeta* + Z z) <= u_acc            (every higher level's
                                                                 inequalities at their slack)

Then Z_k = Z_{k-1} null(J_E Z_{k-1}) keeps the level's equality rows at their optimum and
each inequality row is kept within [min(lower, J zeta), max(upper, J zeta)], so no lower
level can worsen it. Rank-deficient or conflicting equalities never reach a solver (the
SVD removes them); a level whose least-squares solution is already feasible needs no QP
at all (it is then the exact optimum). ``mu = damping^2``; with ``damping = 0`` a tiny
``mu`` (MIN_REGULARISATION, relative to 1 + ||J_E Z||^2) makes the QP strictly convex for
every back-end and selects the minimum-norm optimum. How close each back-end comes to the
exact lexicographic optimum is measured in docs/solvers.md.

The maths is :mod:`usm_qp.resolutions.hqp_reference` (numpy); by default the compiled
:mod:`usm_qp.resolutions.hqp_kernel` runs it. A level's QP goes to a
:class:`~usm_qp.resolutions.recovery.LevelSolver` (one per level: warm starts), which
recovers from a failed back-end instead of skipping the level.
"""

from __future__ import annotations

import time

import numpy as np

from usm_qp.checks import as_choice, as_float
from usm_qp.errors import ResolutionError
from usm_qp.resolutions import hqp_kernel, hqp_reference
from usm_qp.resolutions.base import Resolution
from usm_qp.resolutions.recovery import LevelSolver
from usm_qp.solvers import check_options, get_backend
from usm_qp.stack import StackRows

CASCADES = {"compiled": hqp_kernel, "numpy": hqp_reference}


class HQP(Resolution):
    """Lexicographic hierarchical QP over a stack, any registered back-end by ``solver``.

    ``damping`` is a Tikhonov term lambda^2 ||z||^2 on every level (0 = the exact
    lexicographic optimum); ``kernel`` "compiled" (numba) or "numpy" (the reference, the
    same answers); ``solver_options`` go to the back-end.
    """

    name = "hqp"

    def __init__(self, solver: str = "daqp", damping: float = 0.0, kernel: str = "compiled",
                 **solver_options):
        super().__init__()
        self.damping = as_float(damping, "HQP: damping", ge=0.0, error=ResolutionError)
        self.backend = get_backend(solver)  # SolverNotFound now, not in a solve
        self.solver = solver
        self.kernel = as_choice(kernel, "HQP: kernel", CASCADES, error=ResolutionError)
        self.solver_options = check_options(solver, solver_options, "HQP: solver options",
                                            ResolutionError)
        self._level_solvers: list[LevelSolver] = []  # one per level (warm starts)
        self._workspace = None  # the cascade's workspace, reused while stacks fit in it
        self._capacity = (-1, -1)  # (rows, nv) it was made for

    @property
    def label(self) -> str:
        """The back-end's name."""
        return self.solver

    @property
    def _cascade(self):
        """The cascade module: the compiled kernel or its numpy reference."""
        return CASCADES[self.kernel]

    def __getstate__(self) -> dict:
        """Pickles and copies leave the cascade's workspace behind (the next solve makes
        a new one)."""
        return {**self.__dict__, "_workspace": None, "_capacity": (-1, -1)}

    def diagnostics(self) -> dict:
        """:meth:`Resolution.diagnostics` plus ``qps``: QPs sent to a back-end (the other
        levels were solved in closed form)."""
        return {**super().diagnostics(), "qps": sum(s.qps for s in self._level_solvers)}

    def _level_solver(self, k: int) -> LevelSolver:
        while len(self._level_solvers) <= k:
            self._level_solvers.append(LevelSolver(self.solver, **self.solver_options))
        return self._level_solvers[k]

    def _start(self, rows: StackRows, zeta: np.ndarray, ranks: np.ndarray):
        """The cascade's workspace, started on ``rows``; a new one when they do not fit."""
        m, nv = rows.J.shape
        if m > self._capacity[0] or nv != self._capacity[1]:
            self._workspace, self._capacity = self._cascade.workspace(m, nv), (m, nv)
        self._cascade.start(self._workspace, rows.J, rows.lower, rows.upper, rows.equality,
                            rows.offsets, self.damping, zeta, ranks)
        return self._workspace

    def _solve(self, rows: StackRows, recover: bool):
        cascade, perf, L = self._cascade, time.perf_counter, len(rows)
        zeta, ranks = np.empty(rows.nv), np.empty(L, dtype=np.int64)
        ws = self._start(rows, zeta, ranks)
        times, degraded = [0.0] * L, []
        for k in range(L):
            t0 = perf()
            if cascade.needs_qp(ws, k):  # False: closed form, level k is done
                x, fault = self._level_solver(k).solve(cascade.level_qp(ws), k,
                                                       rows.names[k], recover)
                cascade.accept(ws, x)
                if fault is not None:
                    degraded.append(fault)
            times[k] = perf() - t0
        recovered = {d.level for d in degraded}

        def reports():
            return self._reports(rows, zeta, ranks, times, recovered=recovered)

        return zeta, reports, {"solver": self.solver}, tuple(degraded)
