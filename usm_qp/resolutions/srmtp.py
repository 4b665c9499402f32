"""Singularity-robust multiple task priority (thesis eq. 3.5, Chiaverini 1997).

zeta_r = J_1^+ v_1 + N_1 J_2^+ v_2 + ... + N_12..(k-1) J_k^+ v_k, with the damped
pseudoinverse J^+ = J^T (J J^T + lambda^2 I)^-1 of each level's own Jacobian and the
exact projector N_12..(k-1) onto the null space of the stacked Jacobians of the levels
above (kept as an orthonormal basis Z, N = Z Z^T).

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

import time

import numpy as np

from usm_qp.errors import TaskError
from usm_qp.resolutions.base import Resolution
from usm_qp.resolutions.linalg import damped_pinv_apply, null_space, rank_of, svd_values
from usm_qp.stack import LevelRows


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

    def _rows(self, level: LevelRows, active: dict[int, float]):
        """The level's equality rows plus its active inequality rows (at their bound)."""
        if not active:
            return level.J_eq, level.v_eq
        idx = sorted(active)
        return (np.vstack([level.J_eq, level.J_in[idx]]),
                np.concatenate([level.v_eq, [active[i] for i in idx]]))

    def _level(self, J, term, zeta, Z, last: bool):
        """One eq. 3.5 term N J^+ v (N = Z Z^T, Z None = identity) and the next Z."""
        if Z is None:
            zeta, JZ = zeta + term, J
        else:
            zeta, JZ = zeta + Z @ (Z.T @ term), J @ Z
        if last or JZ.shape[1] == 0:
            return zeta, Z, rank_of(svd_values(JZ)) if JZ.size else 0
        basis, rank = null_space(JZ)
        return zeta, basis if Z is None else Z @ basis, rank

    def _violations(self, level: LevelRows, active: dict[int, float], zeta) -> dict[int, float]:
        if not level.in_index.size:
            return {}
        Jz = level.J_in @ zeta
        tol = self.activation_tol
        new = {}
        for i in np.flatnonzero((Jz > level.u_in + tol) | (Jz < level.l_in - tol)).tolist():
            if i not in active:
                new[i] = float(level.u_in[i] if Jz[i] > level.u_in[i] else level.l_in[i])
        return new

    def _activate(self, levels, active, upto: int, zeta) -> int | None:
        """Activate violated rows of the highest level <= upto; its index, or None."""
        for k in range(upto + 1):
            if levels[k].in_index.size:
                new = self._violations(levels[k], active[k], zeta)
                if new:
                    active[k].update(new)
                    return k
        return None

    def _solve(self, levels: list[LevelRows]):
        n_levels = len(levels)
        active: list[dict[int, float]] = [{} for _ in levels]
        terms: list = [None] * n_levels  # J_k^+ v_k: depends on level k's own rows only
        prefix = [(np.zeros(levels[0].nv), None)]  # (zeta, Z) before each level
        ranks, times = [0] * n_levels, [0.0] * n_levels
        k, passes = 0, 1
        while k < n_levels:
            t0 = time.perf_counter()
            zeta, Z = prefix[k]
            J, v = self._rows(levels[k], active[k])
            if J.shape[0]:
                if terms[k] is None:
                    terms[k] = damped_pinv_apply(J, v, self.damping)
                zeta, Z, ranks[k] = self._level(J, terms[k], zeta, Z, k == n_levels - 1)
            del prefix[k + 1:]
            prefix.append((zeta, Z))
            times[k] += time.perf_counter() - t0
            hit = self._activate(levels, active, k, zeta)  # eq. 4.19 at velocity level
            if hit is None:
                k += 1
            else:
                terms[hit], k, passes = None, hit, passes + 1
        zeta = prefix[n_levels][0]

        def reports():
            return [self._report(lv, zeta, ranks[k], times[k],
                                 active=lv.in_index[sorted(active[k])].tolist())
                    for k, lv in enumerate(levels)]

        return zeta, reports, {"passes": passes}
