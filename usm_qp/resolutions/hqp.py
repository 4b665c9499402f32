"""Hierarchical QP: a lexicographic cascade with null-space-basis elimination (SPEC 5.2).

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
``mu`` (MIN_REGULARISATION) makes the QP strictly convex for every back-end and selects
the minimum-norm optimum: residuals within ~1e-8 of the exact lexicographic optimum
(daqp, quadprog, piqp, osqp, clarabel) or ~1e-6 (proxqp, when it needs its fallback
tolerance); equality-only stacks are solved in closed form (exact).

QPs go through one :class:`~usm_qp.solvers.QPWorkspace` per level, which uses the
back-ends' own APIs where that measured faster (proxsuite dense ``update``/``solve``
warm-started from the previous tick, daqp and quadprog directly) and qpsolvers otherwise.
"""

from __future__ import annotations

import time

import numpy as np

from usm_qp.errors import TaskError
from usm_qp.jit import clock_buffer
from usm_qp.resolutions import kernels
from usm_qp.resolutions.base import Resolution
from usm_qp.resolutions.fallback import build_chain
from usm_qp.solvers import QPSolveError, QPWorkspace, get_backend
from usm_qp.stack import LevelRows, packed

_EMPTY = np.zeros(0)


class HQP(Resolution):
    """Lexicographic hierarchical QP over a stack, any qpsolvers back-end by ``solver``.

    ``damping`` is a Tikhonov term lambda^2 ||z||^2 on every level (0 = exact
    lexicographic optimum); ``solver_options`` go to the back-end. ``fallback``
    (back-end names, ``"srmtp"`` last, or resolutions) solves the tick when ``solver``
    fails or takes longer than ``time_budget_s`` [s] (docs/reliability.md).
    """

    name = "hqp"

    def __init__(self, solver: str = "daqp", damping: float = 0.0, fallback=(),
                 time_budget_s: float | None = None, **solver_options):
        damping = float(damping)
        if not np.isfinite(damping) or damping < 0:
            raise TaskError(f"HQP: damping must be finite and >= 0, got {damping}")
        self.backend = get_backend(solver)  # SolverNotFound now, not in a solve
        self.solver = solver
        self.damping = damping
        self.solver_options = solver_options
        self.qp_count = 0  # QPs actually sent to the back-end (the others were closed-form)
        self._workspaces: dict[int, QPWorkspace] = {}  # one per level: warm starts
        self._clock = clock_buffer()
        self._cascade: dict[tuple[int, int, int], tuple] = {}  # kernel state per shape
        chain = build_chain("HQP", fallback, lambda s: HQP(s, damping), damping)
        if chain or time_budget_s is not None:
            self.set_fallback(chain, time_budget_s)

    def _workspace(self, k: int) -> QPWorkspace:
        ws = self._workspaces.get(k)
        if ws is None:
            ws = self._workspaces[k] = QPWorkspace(self.solver, **self.solver_options)
        return ws

    def _solve(self, levels: list[LevelRows]):
        J, lower, upper, equality, offsets = packed(levels)
        L, nv = len(levels), J.shape[1]
        shape = (J.shape[0], nv, L)
        ws = self._cascade.get(shape)
        if ws is None:
            if len(self._cascade) >= 16:  # stacks whose rows switch on and off
                self._cascade.clear()
            ws = self._cascade[shape] = kernels.hqp_workspace(*shape)
        iv, zeta, Zt, basis, kept, fv = ws
        x, failed, start, perf = _EMPTY, False, True, time.perf_counter
        while True:  # the kernel runs the cascade and stops at each level needing a QP
            k, H, c, C, lo, hi = kernels.hqp_step(J, lower, upper, equality, offsets,
                                                  self.damping, start, x, failed, iv, zeta,
                                                  Zt, basis, kept, fv, self._clock)
            if k < 0:
                break
            start = False
            t0 = perf()
            try:
                x = np.ascontiguousarray(self._workspace(k).solve(H, c, C, lo, hi),
                                         dtype=np.float64)
                failed = False
                self.qp_count += 1
            except QPSolveError:
                if self.strict:  # a fallback chain answers instead
                    raise
                x, failed = _EMPTY, True
            fv[k] += perf() - t0
        ranks = iv[kernels.RANKS:kernels.RANKS + L].tolist()
        times, failures = fv[:L].tolist(), (fv[L:] > 0).tolist()

        def reports():
            return [self._report(lv, zeta, rank, t, failed=f)
                    for lv, rank, t, f in zip(levels, ranks, times, failures, strict=True)]

        free = nv if iv[kernels.NZ] < 0 else int(iv[kernels.NZ])
        zeta = zeta.copy()  # the workspace's zeta is the next tick's
        return zeta, reports, {"solver": self.solver, "free_dof": free}
