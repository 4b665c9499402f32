"""Singularity-robust multiple task priority (thesis eq. 3.5, Chiaverini 1997).

zeta_r = J_1^# v_1 + N_1 J_2^# v_2 + ... + N_12..(k-1) J_k^# v_k, with the damped
pseudoinverse J^# = J^T (J J^T + lambda^2 I)^-1 of each level's own Jacobian and the
exact projector N_12..(k-1) onto the null space of the stacked Jacobians of the levels
above.

Inequality / set rows follow the activation rule of thesis eq. 4.19 at velocity level
(see :mod:`usm_qp.tasks.base`): all rows start inactive; eq. 3.5 is accumulated level
by level and, after each level k, the rows of levels 1..k are checked against the zeta
so far. The highest-priority level with a row violated by more than ``activation_tol``
gets those rows activated as equalities at the violated bound, and eq. 3.5 is
recomputed from that level down. Active rows stay active for the tick (each restart
adds at least one row, so the loop ends), and the final zeta violates no inactive row.
A row activated on level 1 then holds exactly (when level 1 is feasible); lower down it
holds only as well as eq. 3.5 solves its level.

The maths is :func:`usm_qp.resolutions.srmtp_reference.srmtp_cascade` (numpy); by
default the compiled :func:`usm_qp.resolutions.srmtp_kernel.srmtp_cascade` runs it.
"""

from __future__ import annotations

import numpy as np

from usm_qp.checks import as_choice, as_float
from usm_qp.errors import ResolutionError
from usm_qp.resolutions import srmtp_kernel, srmtp_reference
from usm_qp.resolutions.base import Resolution
from usm_qp.resolutions.srmtp_reference import rank
from usm_qp.stack import StackRows

CASCADES = {"compiled": srmtp_kernel.srmtp_cascade, "numpy": srmtp_reference.srmtp_cascade}


class SRMTP(Resolution):
    """Thesis eq. 3.5 with damped pseudoinverses; ``damping`` is lambda (0 = exact pinv).

    ``activation_tol`` [task units] is the margin by which an inequality row must be
    violated before it is activated (eq. 4.19 at velocity level); ``kernel`` "compiled"
    (numba) or "numpy" (the reference, the same answers). It never fails.
    """

    name = "srmtp"

    def __init__(self, damping: float = 1e-3, activation_tol: float = 1e-9,
                 kernel: str = "compiled"):
        super().__init__()
        self.damping = as_float(damping, "SRMTP: damping", ge=0.0, error=ResolutionError)
        self.activation_tol = as_float(activation_tol, "SRMTP: activation_tol", ge=0.0,
                                       error=ResolutionError)
        self.kernel = as_choice(kernel, "SRMTP: kernel", CASCADES, error=ResolutionError)
        self._cascade = CASCADES[kernel]

    def _solve(self, rows: StackRows, recover: bool):
        zeta, ranks, times, active, passes, N_last = self._cascade(
            rows.J, rows.lower, rows.upper, rows.equality, rows.offsets, self.damping,
            self.activation_tol)

        def reports():
            if ranks[-1] < 0:  # the last level's rank, left by the cascade to the reports
                last = rows.level(len(rows) - 1)
                mask = active[rows.offsets[-2]:]
                effective = last.J[last.equality | mask]
                ranks[-1] = _rank(effective @ N_last if N_last.size else effective)
            return self._reports(rows, zeta, ranks, times, active=active)

        return zeta, reports, {"passes": int(passes)}, ()


def _rank(A: np.ndarray) -> int:
    return rank(np.linalg.svd(A, compute_uv=False)) if A.size else 0
