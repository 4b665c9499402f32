"""The QP registry: names, messages, and back-ends that agree with each other."""

from __future__ import annotations

import numpy as np
import pytest

from usm_qp import SolverNotFound
from usm_qp.resolutions import HQP, WeightedQP
from usm_qp.solvers import (
    BACKENDS,
    QPProblem,
    QPSolveError,
    available_solvers,
    get_backend,
    solve_qp,
)

REQUIRED = ["proxqp", "osqp", "daqp", "quadprog", "clarabel", "piqp"]


def test_required_backends_installed():
    assert set(REQUIRED) <= set(available_solvers())


def test_unknown_solver_lists_installed():
    with pytest.raises(SolverNotFound, match="installed: .*daqp") as e:
        get_backend("gurobi2")
    assert "known:" in str(e.value) and "pip install qpsolvers[" in str(e.value)
    with pytest.raises(SolverNotFound):
        HQP(solver="nope")
    with pytest.raises(SolverNotFound):
        WeightedQP(solver="nope")


def test_missing_solver_says_how_to_install():
    missing = [n for n in BACKENDS if n not in available_solvers()]
    assert missing, "every registered back-end is installed"
    with pytest.raises(SolverNotFound, match=rf"pip install qpsolvers\[{missing[0]}\]"):
        get_backend(missing[0])


def _random_qp(rng, n=8, m=6, p=2):
    M = rng.normal(size=(n, n))
    G, A = rng.normal(size=(m, n)), rng.normal(size=(p, n))
    x0 = rng.normal(size=n)  # a feasible point
    return QPProblem(M @ M.T + np.eye(n), rng.normal(size=n), G,
                     G @ x0 + rng.uniform(0, 1, m), A, A @ x0,
                     lb=x0 - 2.0, ub=x0 + 2.0)


@pytest.mark.parametrize("seed", range(4))
def test_backends_agree_on_random_qps(seed):
    problem = _random_qp(np.random.default_rng(seed))
    solutions = {s: solve_qp(problem, s) for s in REQUIRED}
    ref = solutions["quadprog"]
    for name, x in solutions.items():
        np.testing.assert_allclose(x, ref, atol=1e-6, err_msg=name)
        assert np.all(problem.G @ x <= problem.h + 1e-7)
        np.testing.assert_allclose(problem.A @ x, problem.b, atol=1e-7)


def test_infinite_rows_are_dropped():
    problem = QPProblem(np.eye(2), -np.ones(2), np.eye(2), np.array([0.5, np.inf]))
    for s in REQUIRED:
        np.testing.assert_allclose(solve_qp(problem, s), [0.5, 1.0], atol=1e-6)


@pytest.mark.parametrize("solver", ["quadprog", "daqp", "proxqp"])
def test_infeasible_qp_raises(solver):
    problem = QPProblem(np.eye(1), np.zeros(1), np.array([[1.0], [-1.0]]),
                        np.array([-1.0, -1.0]))
    with pytest.raises(QPSolveError, match=solver):
        solve_qp(problem, solver)


def test_bad_problem_shapes():
    with pytest.raises(ValueError, match="H has shape"):
        QPProblem(np.eye(2), np.zeros(3))
    with pytest.raises(ValueError, match="together"):
        QPProblem(np.eye(2), np.zeros(2), G=np.eye(2))
