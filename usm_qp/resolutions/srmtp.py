"""Singularity-robust multiple task priority (thesis eq. 3.5, Chiaverini 1997).

zeta_r = J_1^+ v_1 + N_1 J_2^+ v_2 + ... + N_12..(k-1) J_k^+ v_k, with the damped
pseudoinverse J^+ = J^T (J J^T + lambda^2 I)^-1 of each level's own Jacobian and the
exact projector N_12..(k-1) onto the null space of the stacked Jacobians of the levels
above (kept as a matrix, updated by an orthonormal basis of each level's projected row
space). The cascade runs compiled (:func:`usm_qp.resolutions.kernels.srmtp_solve`).

Inequality / set rows follow the activation rule of thesis eq. 4.19 at velocity level
(see :mod:`usm_qp.tasks.base`): all rows start inactive; eq. 3.5 is accumulated level
by level and, after each level k, the rows of levels 1..k are checked against the zeta
so far. The highest-priority level with a row violated by more than ``activation_tol``
gets those rows activated as equalities at the violated bound, and eq. 3.5 is
recomputed from that level down. Active rows stay active for the tick (each restart
adds at least one row, so the loop ends), and the final zeta violates no inactive row.
A row activated on level 1 then holds exactly (when level 1 is feasible); lower down it
holds only as well as eq. 3.5 solves its level.
"""

from __future__ import annotations

import numpy as np

from usm_qp.errors import TaskError
from usm_qp.jit import clock_buffer
from usm_qp.resolutions import kernels
from usm_qp.resolutions.base import Resolution
from usm_qp.stack import LevelRows, packed


class SRMTP(Resolution):
    """Thesis eq. 3.5 with damped pseudoinverses; ``damping`` is lambda (0 = exact pinv).

    ``activation_tol`` [task units] is the margin by which an inequality row must be
    violated before it is activated (eq. 4.19 at velocity level).
    """

    name = "srmtp"

    def __init__(self, damping: float = 1e-3, activation_tol: float = 1e-9):
        damping, activation_tol = float(damping), float(activation_tol)
        if not np.isfinite(damping) or damping < 0:
            raise TaskError(f"SRMTP: damping must be finite and >= 0, got {damping}")
        if not np.isfinite(activation_tol) or activation_tol < 0:
            raise TaskError(f"SRMTP: activation_tol must be finite and >= 0, got {activation_tol}")
        self.damping = damping
        self.activation_tol = activation_tol
        self._clock = clock_buffer()

    def _solve(self, levels: list[LevelRows]):
        J, lower, upper, equality, offsets = packed(levels)
        zeta, ranks, times, active, passes, N_last = kernels.srmtp_solve(
            J, lower, upper, equality, offsets, self.damping, self.activation_tol,
            self._clock)

        def reports():
            out = []
            for j, lv in enumerate(levels):
                mask = active[offsets[j]:offsets[j + 1]]
                rank = int(ranks[j])
                if rank < 0:  # the last level's rank, left by the kernel to this report
                    rows = lv.J[lv.equality | mask]
                    rank = _rank(rows @ N_last if N_last.size else rows)
                out.append(self._report(lv, zeta, rank, float(times[j]),
                                        active=np.flatnonzero(mask).tolist()))
            return out

        return zeta, reports, {"passes": int(passes)}


def _rank(A: np.ndarray) -> int:
    return kernels.rank_of(np.linalg.svd(A, compute_uv=False)) if A.size else 0
