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

    def _rows(self, level: LevelRows, active: dict[int, float] | None):
        """The level's equality rows plus its active inequality rows (at their bound)."""
        if not active:
            return level.J_eq, level.v_eq
        idx = sorted(active)
        if not level.J_eq.shape[0]:
            return level.J_in[idx], np.array([active[i] for i in idx])
        return (np.vstack([level.J_eq, level.J_in[idx]]),
                np.concatenate([level.v_eq, [active[i] for i in idx]]))

    def _violations(self, level: LevelRows, active: dict[int, float] | None, zeta,
                    bounds: tuple[list[float], list[float]]) -> dict[int, float]:
        """Inactive inequality rows of ``level`` violated at zeta, with their bound.

        ``bounds`` are the level's (l_in - activation_tol, u_in + activation_tol) as lists
        (the rows are few: a Python loop beats numpy's per-call cost).
        """
        new = {}
        for i, (x, lo, hi) in enumerate(zip((level.J_in @ zeta).tolist(), *bounds,
                                            strict=True)):
            if (x > hi or x < lo) and (not active or i not in active):
                new[i] = float(level.u_in[i] if x > hi else level.l_in[i])
        return new

    def _activate(self, levels, checked, active, bounds, k: int, zeta) -> int | None:
        """Eq. 4.19 at velocity level: activate the violated rows of the highest level
        <= k that has any (``checked``: the levels with inequality rows); its index."""
        for j in checked:
            if j > k:
                return None
            new = self._violations(levels[j], active[j], zeta, bounds[j])
            if new:
                if active[j] is None:
                    active[j] = {}
                active[j].update(new)
                return j
        return None

    @staticmethod
    def _next_basis(J, Z, last: bool):
        """Z_k from Z_(k-1) (None = identity) and the level's rows: (Z, rank, JZ).

        The last level needs no basis; its rank (a diagnostic) is left to the reports
        (rank -1, with JZ returned for them).
        """
        JZ = J if Z is None else J @ Z
        if last or not JZ.shape[1]:
            return Z, -1, JZ
        basis, rank = null_space(JZ)
        return (basis if Z is None else Z @ basis), rank, None

    def _solve(self, levels: list[LevelRows]):
        n_levels, perf, tol = len(levels), time.perf_counter, self.activation_tol
        checked = [k for k, lv in enumerate(levels) if lv.in_index.size]  # levels with rows
        bounds = {k: ((levels[k].l_in - tol).tolist(), (levels[k].u_in + tol).tolist())
                  for k in checked}
        active: list[dict[int, float] | None] = [None] * n_levels
        terms: list = [None] * n_levels  # J_k^+ v_k: depends on level k's own rows only
        zetas, Zs = [np.zeros(levels[0].nv)], [None]  # zeta and Z before each level
        ranks, times, lazy = [0] * n_levels, [0.0] * n_levels, {}
        k, passes = 0, 1
        while k < n_levels:
            t0 = perf()
            zeta, Z = zetas[k], Zs[k]
            J, v = self._rows(levels[k], active[k])
            if J.shape[0]:
                if terms[k] is None:
                    terms[k] = damped_pinv_apply(J, v, self.damping)
                # eq. 3.5's term N J^+ v with N = Z Z^T (Z None = identity)
                zeta = zeta + terms[k] if Z is None else zeta + Z @ (Z.T @ terms[k])
            times[k] += perf() - t0
            hit = self._activate(levels, checked, active, bounds, k, zeta)
            if hit is not None:  # recompute from level `hit` down (this basis is not needed)
                terms[hit], k, passes = None, hit, passes + 1
                del zetas[k + 1:], Zs[k + 1:]  # keep the prefix above level `hit`
                continue
            t0 = perf()
            if J.shape[0]:
                Z, ranks[k], lazy[k] = self._next_basis(J, Z, k == n_levels - 1)
            zetas.append(zeta)
            Zs.append(Z)
            times[k] += perf() - t0
            k += 1
        zeta = zetas[n_levels]

        def reports():
            return [self._report(lv, zeta, ranks[j] if ranks[j] >= 0 else _rank(lazy[j]),
                                 times[j], active=lv.in_index[sorted(active[j] or ())].tolist())
                    for j, lv in enumerate(levels)]

        return zeta, reports, {"passes": passes}


def _rank(A: np.ndarray) -> int:
    return rank_of(svd_values(A)) if A.size else 0
