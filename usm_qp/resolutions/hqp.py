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
from functools import lru_cache

import numpy as np

from usm_qp.errors import TaskError
from usm_qp.resolutions.base import Resolution
from usm_qp.resolutions.fallback import build_chain
from usm_qp.resolutions.linalg import lstsq_and_null
from usm_qp.solvers import QPSolveError, QPWorkspace, get_backend
from usm_qp.stack import LevelRows

MIN_REGULARISATION = 1e-10  # mu used when damping == 0 (relative to 1 + ||J_E Z||^2)
FEASIBILITY_TOL = 1e-9  # a least-squares candidate this close to feasible skips the QP


class _Kept:
    """Higher levels' inequality rows at their optimal slack: l <= C zeta <= u.

    The rows are few, so the bounds are also kept as Python floats (``lo``, ``hi``, with
    FEASIBILITY_TOL applied) and checked in a loop: cheaper than numpy's per-call cost.
    """

    def __init__(self, nv: int):
        self.C, self.l, self.u = np.zeros((0, nv)), np.zeros(0), np.zeros(0)
        self.n = 0
        self.lo: list[float] = []
        self.hi: list[float] = []

    def add(self, J_in, l_in, u_in, zeta) -> None:
        """Keep a level's rows within [min(lower, J zeta), max(upper, J zeta)]."""
        tol = FEASIBILITY_TOL
        lower, upper = [], []
        for z, lo, hi in zip((J_in @ zeta).tolist(), l_in.tolist(), u_in.tolist(),
                             strict=True):
            relax = tol * (1.0 + abs(z))
            lower.append((lo if lo <= z else z) - relax)  # np.minimum: NaN propagates
            upper.append((hi if hi >= z else z) + relax)
        if self.n:
            self.C = np.vstack([self.C, J_in])
            self.l = np.concatenate([self.l, lower])
            self.u = np.concatenate([self.u, upper])
        else:
            self.C, self.l, self.u = J_in, np.array(lower), np.array(upper)
        self.n = self.C.shape[0]
        self.lo += [x - tol for x in lower]
        self.hi += [x + tol for x in upper]

    def holds(self, zeta) -> bool:
        """Whether zeta meets every kept row (within FEASIBILITY_TOL)."""
        return not self.n or _inside((self.C @ zeta).tolist(), self.lo, self.hi)


def _inside(x: list[float], lo: list[float], hi: list[float]) -> bool:
    return all(a <= v <= b for v, a, b in zip(x, lo, hi, strict=True))


_EMPTY = np.zeros(0)
_EMPTY.setflags(write=False)


@lru_cache(maxsize=64)
def _empty_rows(nz: int) -> np.ndarray:
    """A read-only (0, nz) array (no allocation on the hot path)."""
    rows = np.zeros((0, nz))
    rows.setflags(write=False)
    return rows


def _within(Jz, lower, upper) -> bool:
    """lower - FEASIBILITY_TOL <= Jz <= upper + FEASIBILITY_TOL (arrays)."""
    tol = FEASIBILITY_TOL
    return all(lo - tol <= v <= hi + tol for v, lo, hi in zip(
        Jz.tolist(), lower.tolist(), upper.tolist(), strict=True))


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
        chain = build_chain("HQP", fallback, lambda s: HQP(s, damping), damping)
        if chain or time_budget_s is not None:
            self.set_fallback(chain, time_budget_s)

    def _workspace(self, k: int) -> QPWorkspace:
        ws = self._workspaces.get(k)
        if ws is None:
            ws = self._workspaces[k] = QPWorkspace(self.solver, **self.solver_options)
        return ws

    def _qp(self, k, A, r, J_in, l_in, u_in, kept: _Kept, zeta, Z, mu, zero: bool = False):
        """The level's QP in x = [z; w]; returns z (or raises QPSolveError).

        ``Z`` None stands for the identity (nothing fixed yet: z is zeta's increment);
        ``zero``: zeta is known to be zero (no level has moved it yet).
        """
        nz, p = A.shape[1], J_in.shape[0]
        kept_C = kept.C if Z is None else kept.C @ Z
        if zero:
            kept_l, kept_u = np.minimum(kept.l, 0.0), np.maximum(kept.u, 0.0)
        else:
            CZ = kept.C @ zeta
            kept_l, kept_u = np.minimum(kept.l - CZ, 0.0), np.maximum(kept.u - CZ, 0.0)
        if p == 0:  # only the kept rows: no slack variables
            H = A.T @ A
            H.flat[:: nz + 1] += mu
            x = self._workspace(k).solve(H, -(r @ A), kept_C, kept_l, kept_u)
            self.qp_count += 1
            return x
        H = np.zeros((nz + p, nz + p))
        H[:nz, :nz] = A.T @ A
        H.flat[:: nz + p + 1] += np.concatenate([np.full(nz, mu), np.ones(p)])
        c = np.concatenate([-A.T @ r, np.zeros(p)])
        Jz = J_in @ zeta
        C = np.zeros((p + kept.C.shape[0], nz + p))
        C[:p, :nz] = J_in if Z is None else J_in @ Z
        C[:p, nz:] = -np.eye(p)
        C[p:, :nz] = kept_C
        lower = np.concatenate([l_in - Jz, kept_l])  # z = 0 feasible
        upper = np.concatenate([u_in - Jz, kept_u])
        x = self._workspace(k).solve(H, c, C, lower, upper)
        self.qp_count += 1
        return x[:nz]

    def _level(self, k: int, level: LevelRows, zeta, Z, kept: _Kept, last: bool,
               zero: bool = False):
        """One level of the cascade; Z None stands for the identity (nothing fixed yet).

        ``zero``: zeta is known to be zero (skips products with it).
        """
        J_eq, J_in, l_in, u_in = level.J_eq, level.J_in, level.l_in, level.u_in
        nz = zeta.shape[0] if Z is None else Z.shape[1]
        failed, rank, basis = False, 0, None
        if J_eq.shape[0] and nz:
            A = J_eq if Z is None else J_eq @ Z
            r = level.v_eq if zero else level.v_eq - J_eq @ zeta
            z, basis, rank = lstsq_and_null(A, r, self.damping, null=not last)
            if Z is not None:
                z = Z @ z
            cand = z if zero else zeta + z  # z is a new array: no aliasing
        else:
            A, r, cand = _empty_rows(nz), _EMPTY, zeta
        has_in = J_in.shape[0] > 0
        if nz and (has_in or kept.n) and not (
            (not has_in or _within(J_in @ cand, l_in, u_in)) and kept.holds(cand)
        ):
            mu = self.damping**2 or MIN_REGULARISATION * (1.0 + float(np.vdot(A, A)))
            try:
                z = self._qp(k, A, r, J_in, l_in, u_in, kept, zeta, Z, mu, zero)
                cand = zeta + (z if Z is None else Z @ z)  # a copy: z may be solver memory
            except QPSolveError:
                if self.strict:  # a fallback chain answers instead
                    raise
                cand, failed = zeta, True
        if basis is not None and not last:
            Z = basis if Z is None else Z @ basis
        if has_in and not last:
            kept.add(J_in, l_in, u_in, cand)
        return cand, Z, rank, failed

    def _solve(self, levels: list[LevelRows]):
        nv = levels[0].nv
        zero = np.zeros(nv)
        zeta, Z, kept, last, perf = zero, None, _Kept(nv), len(levels) - 1, time.perf_counter
        out = []
        for k, level in enumerate(levels):
            t0 = perf()
            zeta, Z, rank, failed = self._level(k, level, zeta, Z, kept, k == last,
                                                zeta is zero)
            out.append((rank, perf() - t0, failed))

        def reports():
            return [self._report(lv, zeta, rank, t, failed=f)
                    for lv, (rank, t, f) in zip(levels, out, strict=True)]

        free = nv if Z is None else Z.shape[1]
        return zeta, reports, {"solver": self.solver, "free_dof": free}


