"""An independent lexicographic reference and the seeded stack families it is run on.

:func:`lexicographic_reference` solves each level over the full zeta (no null-space
elimination, no closed-form shortcut, not the HQP's QP data): minimise the level's own
residual (and, with damping, lambda^2 ||zeta - zeta_{k-1}||^2) subject to every higher
level's optimum as explicit constraints: an orthonormal basis B of the higher equality
rows' span held at B zeta_{k-1}, and every higher inequality row within the values it
reached. Each level is one QP solved by quadprog through qpsolvers directly, and its
answer must pass qpsolvers' optimality certificate (primal and dual residuals, duality
gap), so a reference that is not optimal raises instead of passing a test.

Used by tests/test_backend_lexicographic.py and benchmarks/backend_accuracy.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import qpsolvers

from usm_qp.stack import Stack
from usm_qp.tasks import LinearInequality, LinearTask

N = 14  # the Eely's nv
SOLVERS = ("proxqp", "osqp", "daqp", "quadprog", "clarabel", "piqp")

# Per back-end, what the HQP's answer may differ from the lexicographic reference by:
# each level's residual, relative to the level's scale (1 + its largest target or
# bound), and zeta where it is unique (damping > 0, or a full-rank last level), relative
# to 1 + |zeta|. docs/solvers.md gives the measured worst cases (benchmarks/
# backend_accuracy.py); the residual bound includes the HQP's own proximal term mu =
# 1e-10 (1 + ||J_E Z||^2) of damping 0 (up to ~5e-7 on these stacks, every back-end).
TOLERANCES = {
    "daqp": (1e-6, 1e-7), "quadprog": (1e-6, 1e-7), "piqp": (1e-6, 1e-7),
    "proxqp": (1e-6, 1e-7), "osqp": (2e-6, 1e-6), "clarabel": (2e-6, 5e-5),
}
REFERENCE_EPS = 1e-12  # the reference's own regulariser (quadprog needs H > 0)
CERTIFICATE_TOL = 1e-6  # qpsolvers' residuals and duality gap, relative to the data


@dataclass(frozen=True)
class Case:
    """A seeded stack of one family, and the damping it is solved with."""

    family: str
    seed: int
    damping: float
    stack: Stack

    @property
    def name(self) -> str:
        return f"{self.family}-{self.seed}-damping-{self.damping:g}"

    @property
    def unique(self) -> bool:
        """Whether zeta itself is unique: damping > 0, or a full-rank posture last."""
        return self.damping > 0 or self.family == "middle_slack"


def far_targets(rng: np.random.Generator) -> Stack:
    """10 random inequalities on top (zeta = 0 meets them), then two equality levels
    with far targets, so that the inequalities bind."""
    A = rng.normal(size=(10, N))
    return Stack([LinearInequality(A, rng.uniform(0.1, 1.0, 10), name="inequalities"),
                  LinearTask(rng.normal(size=(3, N)), 10.0 * rng.normal(size=3), name="eq1"),
                  LinearTask(rng.normal(size=(4, N)), 10.0 * rng.normal(size=4), name="eq2")])


def middle_slack(rng: np.random.Generator) -> Stack:
    """A rank-deficient equality level, then an inequality level in the middle with two
    rows that cannot both hold (a slack) and set-based rows, then an equality level and a
    posture."""
    J = rng.normal(size=(4, N))
    J[3] = J[0] + J[1]  # rank 3, consistent
    v = rng.normal(size=4)
    v[3] = v[0] + v[1]
    a, S = rng.normal(size=N), rng.normal(size=(3, N))
    ineq = LinearInequality(np.vstack([a, -a, S, -S]),
                            np.concatenate([[-1.0, -1.0], rng.uniform(0.0, 0.3, 6)]),
                            name="slacked")
    return Stack([LinearTask(J, 3.0 * v, name="deficient"), ineq,
                  LinearTask(rng.normal(size=(3, N)), 5.0 * rng.normal(size=3), name="eq"),
                  LinearTask(np.eye(N), rng.normal(size=N), name="posture")])


def conflicts(rng: np.random.Generator) -> Stack:
    """Inequalities at the top and in the middle, between equality levels that conflict
    with themselves (a repeated row with another target) and a rank-deficient one."""
    J1 = rng.normal(size=(3, N))
    J1[2] = J1[0]  # conflicting unless the targets agree
    J2 = rng.normal(size=(5, N))
    J2[4] = 2.0 * J2[1] - J2[2]
    return Stack([LinearInequality(rng.normal(size=(6, N)), rng.uniform(0.0, 0.5, 6),
                                   name="top"),
                  LinearTask(J1, 8.0 * rng.normal(size=3), name="conflict"),
                  LinearInequality(rng.normal(size=(4, N)), rng.uniform(-0.2, 0.2, 4),
                                   name="middle"),
                  LinearTask(J2, 8.0 * rng.normal(size=5), name="deficient")])


FAMILIES = {"far_targets": far_targets, "middle_slack": middle_slack, "conflicts": conflicts}


def cases(per_family: int = 16, dampings=(0.0, 0.05)) -> list[Case]:
    """per_family seeded stacks of each family, each at every damping."""
    out = []
    for family, make in FAMILIES.items():
        for seed in range(per_family):
            stack = make(np.random.default_rng(1000 * list(FAMILIES).index(family) + seed))
            out += [Case(family, seed, d, stack) for d in dampings]
    return out


def lexicographic_reference(stack: Stack, damping: float = 0.0):
    """(per-level residuals at the final zeta, zeta) of the lexicographic optimum, level
    by level over the full zeta with the higher levels' optima as constraints (see the
    module docstring; with damping a lower level may still reduce a higher level's
    violation, within what that level reached)."""
    rows = stack.evaluate(None)
    zeta, B = np.zeros(rows.nv), np.zeros((0, rows.nv))
    kept_G, kept_h = [], []
    for level in rows:
        zeta = _level(level, zeta, B, kept_G, kept_h, damping)[:rows.nv]
        B = _row_space(np.vstack([B, level.J[level.equality]]))
        kept_G, kept_h = _keep(level, zeta, kept_G, kept_h)
    return np.array([level.residual(zeta) for level in rows]), zeta


def _level(level, zeta_prev, B, kept_G, kept_h, damping):
    """One level's QP in x = [zeta; w] over the full zeta, solved and certified."""
    n, E = level.nv, level.equality
    JE, vE, JI = level.J[E], level.lower[E], level.J[~E]
    lo, up, p = level.lower[~E], level.upper[~E], JI.shape[0]
    reg = damping**2 + REFERENCE_EPS
    H = np.zeros((n + p, n + p))
    H[:n, :n] = JE.T @ JE + reg * np.eye(n)
    H[n:, n:] = np.eye(p)
    c = np.concatenate([-JE.T @ vE - reg * zeta_prev, np.zeros(p)])
    G = [np.hstack([g, np.zeros((len(g), p))]) for g in kept_G]
    h = list(kept_h)
    for sign, bound in ((1.0, up), (-1.0, -lo)):
        finite = np.isfinite(bound)
        G.append(np.hstack([sign * JI[finite], -sign * np.eye(p)[finite]]))
        h.append(bound[finite])
    G, h = np.vstack(G), np.concatenate(h)
    A = np.hstack([B, np.zeros((len(B), p))]) if len(B) else None
    b = B @ zeta_prev if len(B) else None
    problem = qpsolvers.Problem(H, c, G if len(h) else None, h if len(h) else None, A, b)
    solution = qpsolvers.solve_problem(problem, solver="quadprog")
    scale = 1.0 + max(np.abs(c).max(), np.abs(h).max() if len(h) else 0.0)
    if not solution.found or not solution.is_optimal(CERTIFICATE_TOL * scale):
        raise AssertionError(f"reference level {level.name!r} not certified optimal")
    return solution.x


def _row_space(M: np.ndarray) -> np.ndarray:
    """An orthonormal basis (rows) of the span of M's rows (rank cut 1e-9 sigma_max)."""
    if not M.size:
        return M
    _, s, Vt = np.linalg.svd(M, full_matrices=False)
    return Vt[s > 1e-9 * max(1.0, s[0])]


def _keep(level, zeta, kept_G, kept_h):
    """The level's inequality rows kept within [min(lower, J zeta), max(upper, J zeta)]."""
    JI = level.J[~level.equality]
    if not JI.size:
        return kept_G, kept_h
    Jz = JI @ zeta
    relax = 1e-9 * (1.0 + np.abs(Jz))
    up = np.maximum(level.upper[~level.equality], Jz) + relax
    lo = np.minimum(level.lower[~level.equality], Jz) - relax
    fu, fl = np.isfinite(up), np.isfinite(lo)
    return kept_G + [JI[fu], -JI[fl]], kept_h + [up[fu], -lo[fl]]


def level_scales(stack: Stack) -> np.ndarray:
    """Per level, 1 + the largest finite target or bound: the scale of its residual."""
    out = []
    for level in stack.evaluate(None):
        finite = np.concatenate([level.lower, level.upper])
        finite = finite[np.isfinite(finite)]
        out.append(1.0 + (np.abs(finite).max() if finite.size else 0.0))
    return np.array(out)


def errors(residuals: np.ndarray, reference: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """Per level, |residual - reference residual| / scale."""
    return np.abs(residuals - reference) / scales
