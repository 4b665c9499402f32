"""A level's QP solved, or recovered: never a skipped level (docs/solvers.md).

:class:`LevelSolver` solves one level's QP ``min 1/2 x^T H x + c^T x s.t. lower <= C x
<= upper`` with the resolution's back-end. When that fails (it raises, finds no
solution, or answers NaN or a point violating its own constraints) it tries, in order:

1. a cold retry with the back-end's retry settings (:data:`usm_qp.solvers.BACKENDS`);
2. the next back-end: the first installed of :data:`RECOVERY_SOLVERS` that is not the
   failed one (exact active-set methods);
3. :func:`activation_solve`: the thesis' activation rule (eq. 4.19, SRMTP's way with
   inequalities) on the level's own QP, which always answers.

Each step that answers is recorded as a :class:`~usm_qp.resolutions.base.Degradation`.
With ``recover=False`` (the entries of a Fallback chain but the last) steps 2 and 3 are
left to the chain: the first failure that the cold retry does not mend raises
:class:`~usm_qp.resolutions.base.LevelQPError`.
"""

from __future__ import annotations

import numpy as np

from usm_qp.errors import QPSolveError
from usm_qp.resolutions.base import Degradation, LevelQPError
from usm_qp.resolutions.workspace import QPWorkspace
from usm_qp.solvers import available_solvers

RECOVERY_SOLVERS = ("daqp", "quadprog")


def activation_solve(H, c, C, lower, upper, tol: float = 1e-9) -> np.ndarray:
    """min 1/2 x^T H x + c^T x with its rows handled by the activation rule of thesis
    eq. 4.19: start with none, activate every row that the minimiser violates by more
    than ``tol`` (as an equality at the violated bound), minimise again; until none is
    violated. Each pass activates a row, so at most ``len(C)`` passes. The equality-
    constrained minimiser is the least-squares solution of its KKT system, so rows
    activated together that cannot all hold are met as well as they can be."""
    n = H.shape[0]
    active, bound = np.zeros(C.shape[0], dtype=bool), np.zeros(C.shape[0])
    for _ in range(C.shape[0] + 1):
        A, b = C[active], bound[active]
        K = np.block([[H, A.T], [A, np.zeros((A.shape[0], A.shape[0]))]])
        x = np.linalg.lstsq(K, np.concatenate([-c, b]), rcond=None)[0][:n]
        Cx = C @ x
        over, under = ~active & (Cx > upper + tol), ~active & (Cx < lower - tol)
        if not (over.any() or under.any()):
            return x
        bound[over], bound[under] = upper[over], lower[under]
        active |= over | under
    return x  # pragma: no cover - every row is active by then


class LevelSolver:
    """One level's QPs, solved by ``solver`` (warm-started across ticks) or recovered."""

    def __init__(self, solver: str, **options):
        self.solver = solver
        self.primary = QPWorkspace(solver, **options)
        self._next: QPWorkspace | None = None  # the recovery back-end, built when needed
        self.qps = 0  # QPs sent to a back-end

    def solve(self, qp: tuple, level: int, name: str, recover: bool
              ) -> tuple[np.ndarray, Degradation | None]:
        """x of the level QP ``qp`` = (H, c, C, lower, upper), and its Degradation (None:
        the back-end answered)."""
        self.qps += 1
        try:
            return self.primary.solve(*qp), None
        except QPSolveError as e:
            fault = e
        try:
            self.qps += 1
            return self.primary.solve_cold(*qp), self._record(level, name, fault, "cold retry")
        except QPSolveError:
            pass
        if not recover:
            raise LevelQPError(f"level {level} ({name}): {fault}", fault.reason, level,
                               name) from fault
        return self._recover(qp, level, name, fault)

    def _recover(self, qp: tuple, level: int, name: str, fault: QPSolveError):
        """Steps 2 and 3: the next back-end, then the activation rule."""
        other = next((s for s in RECOVERY_SOLVERS if s != self.solver
                      and s in available_solvers()), None)
        if other is not None:
            if self._next is None:
                self._next = QPWorkspace(other)
            try:
                self.qps += 1
                return self._next.solve(*qp), self._record(level, name, fault, other)
            except QPSolveError:
                pass
        return activation_solve(*qp), self._record(level, name, fault, "activation")

    def _record(self, level: int, name: str, fault: QPSolveError, recovery: str):
        return Degradation(level, name, self.solver, fault.reason, recovery)
