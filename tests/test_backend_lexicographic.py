"""Every back-end reaches the lexicographic optimum; the same input gives the same answer.

96 seeded stacks (tests/lexicographic.py: 10 binding inequalities on top with far
targets below; a rank-deficient level over an inequality level in the middle that must
be slacked; inequalities at the top and in the middle between conflicting and
rank-deficient equality levels; each at damping 0 and 0.05) against an independent
reference (each level solved over the full zeta with the higher optima as constraints,
quadprog through qpsolvers, certified optimal). No level may be skipped or answered by
anyone but the back-end itself (its own cold retry is allowed).
"""

from __future__ import annotations

import numpy as np
import pytest
from lexicographic import SOLVERS, TOLERANCES, cases, errors, level_scales
from lexicographic import lexicographic_reference as reference

from usm_qp.resolutions import HQP

CASES = cases()
REFERENCES = {case.name: reference(case.stack, case.damping) for case in CASES}


def test_the_families_are_what_they_claim():
    """>= 40 stacks per damping; inequalities bind or are slacked; rank deficiency."""
    assert len(CASES) >= 80 and {c.damping for c in CASES} == {0.0, 0.05}
    slacked = [c for c in CASES if c.family == "middle_slack"]
    assert all(REFERENCES[c.name][0][1] > 1.0 for c in slacked)  # the pair costs >= sqrt 2
    sol = HQP(solver="quadprog").solve(CASES[0].stack, None)
    assert sol.levels[0].active  # far targets: the top inequalities bind


@pytest.mark.parametrize("solver", SOLVERS)
def test_backend_reaches_the_lexicographic_optimum(solver):
    residual_tol, zeta_tol = TOLERANCES[solver]
    for case in CASES:
        residuals, zeta = REFERENCES[case.name]
        sol = HQP(solver=solver, damping=case.damping).solve(case.stack, None)
        assert {d.recovery for d in sol.degraded} <= {"cold retry"}, (case.name, sol.degraded)
        err = errors(sol.residuals, residuals, level_scales(case.stack))
        assert err.max() <= residual_tol, (case.name, err)
        if case.unique:
            gap = np.abs(sol.zeta - zeta).max() / (1.0 + np.abs(zeta).max())
            assert gap <= zeta_tol, (case.name, gap)


@pytest.mark.parametrize("solver", SOLVERS)
def test_same_input_same_answer(solver):
    """Two fresh resolutions agree; a resolution's answer on a stack does not depend on
    what it solved before (warm starts may be faster, never different)."""
    _, zeta_tol = TOLERANCES[solver]
    probe = [c for c in CASES if c.unique][::7]
    fresh = [HQP(solver=solver, damping=c.damping).solve(c.stack, None).zeta for c in probe]
    again = [HQP(solver=solver, damping=c.damping).solve(c.stack, None).zeta for c in probe]
    for a, b in zip(fresh, again, strict=True):
        assert np.abs(a - b).max() <= zeta_tol * (1.0 + np.abs(a).max())
    for damping in (0.0, 0.05):
        used = HQP(solver=solver, damping=damping)
        for case, z in zip(probe, fresh, strict=True):
            if case.damping != damping:
                continue
            for other in CASES[::11]:  # a history of other stacks first
                used.solve(other.stack, None)
            z_used = used.solve(case.stack, None).zeta
            assert np.abs(z_used - z).max() <= zeta_tol * (1.0 + np.abs(z).max()), case.name
