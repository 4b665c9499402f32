"""Thrust allocation (thesis eq. 3.13 and the saturated QP) on T(q) of the Eely."""

from __future__ import annotations

import numpy as np
import pytest

from usm_qp import ConfigError, SolverNotFound
from usm_qp.control.allocation import ThrustAllocator
from usm_qp.solvers import available_solvers

U_MAX = 40.0
N_DEMANDS = 1000


def _configurations(robot, rng):
    bent = robot.neutral()
    bent[7:] = np.radians([30.0, 20.0, -30.0, 20.0, 30.0, -20.0, 30.0, 20.0])
    return {"straight": robot.neutral(), "bent": bent,
            "random": robot.random_configuration(rng)}


@pytest.mark.parametrize("name", ["straight", "bent", "random"])
def test_qp_exact_for_feasible_and_never_worse_than_pinv(robot, rng, name):
    T = robot.thruster_matrix(_configurations(robot, rng)[name])
    qp = ThrustAllocator("qp", u_max=U_MAX, solver="daqp")
    pinv = ThrustAllocator("pinv", u_max=U_MAX)
    worst_feasible, worst_margin = 0.0, -np.inf
    for _ in range(N_DEMANDS):
        feasible = T @ rng.uniform(-U_MAX, U_MAX, T.shape[1])
        a = qp.allocate(T, feasible)
        assert np.abs(a.u).max() <= U_MAX + 1e-9
        worst_feasible = max(worst_feasible, a.error)
        # unreachable demands: too large, and (straight) with roll that T cannot make
        demand = T @ rng.uniform(-3 * U_MAX, 3 * U_MAX, T.shape[1]) + rng.normal(size=6)
        b, c = qp.allocate(T, demand), pinv.allocate(T, demand)
        assert np.abs(b.u).max() <= U_MAX + 1e-9
        worst_margin = max(worst_margin, b.error - c.error)
        assert qp.allocate(T, feasible).error <= pinv.allocate(T, feasible).error + 1e-9
    assert worst_feasible <= 1e-6
    assert worst_margin <= 1e-9


def test_back_ends_agree(robot, rng):
    """daqp and quadprog give the same thrust (the cascade has a unique optimum)."""
    T = robot.thruster_matrix(_configurations(robot, rng)["bent"])
    a, b = ThrustAllocator("qp", solver="daqp"), ThrustAllocator("qp", solver="quadprog")
    for _ in range(100):
        tau = T @ rng.uniform(-2 * U_MAX, 2 * U_MAX, T.shape[1])
        ra, rb = a.allocate(T, tau), b.allocate(T, tau)
        assert abs(ra.error - rb.error) < 1e-6
        np.testing.assert_allclose(ra.u, rb.u, atol=1e-4)


@pytest.mark.parametrize("solver", available_solvers())
def test_every_back_end_is_exact_when_feasible(robot, rng, solver):
    """Every installed back-end (registry tolerances) meets the cascade's guarantees."""
    T = robot.thruster_matrix(_configurations(robot, rng)["bent"])
    alloc, reference = ThrustAllocator("qp", solver=solver), ThrustAllocator("qp")
    for _ in range(30):
        assert alloc.allocate(T, T @ rng.uniform(-U_MAX, U_MAX, 7)).error <= 1e-6
        tau = T @ rng.uniform(-3 * U_MAX, 3 * U_MAX, 7)
        result = alloc.allocate(T, tau)
        assert np.abs(result.u).max() <= U_MAX + 1e-6
        assert result.error <= reference.allocate(T, tau).error + 1e-4


def test_pinv_is_thesis_eq_3_13_clipped(robot, rng):
    T = robot.thruster_matrix(_configurations(robot, rng)["random"])
    lam = 0.1
    alloc = ThrustAllocator("pinv", damping=lam)
    tau = rng.normal(size=6) * 50
    reference = np.clip(T.T @ np.linalg.inv(T @ T.T + lam**2 * np.eye(6)) @ tau, -40, 40)
    result = alloc.allocate(T, tau)
    np.testing.assert_allclose(result.u, reference, atol=1e-12)
    assert result.saturated == bool(np.any(np.abs(reference) >= 40 - 1e-6))


def test_rate_limit_bounds_the_change(robot, rng):
    T = robot.thruster_matrix(_configurations(robot, rng)["bent"])
    alloc = ThrustAllocator("qp", rate_limit=2.0)
    u_prev = alloc.allocate(T, np.zeros(6)).u
    for _ in range(20):
        u = alloc.allocate(T, T @ rng.uniform(-40, 40, 7)).u
        assert np.abs(u - u_prev).max() <= 2.0 + 1e-9
        u_prev = u


def test_bad_names_raise_at_construction():
    with pytest.raises(SolverNotFound, match="installed: .*daqp"):
        ThrustAllocator("qp", solver="nosuchsolver")
    with pytest.raises(ConfigError, match="pinv, qp"):
        ThrustAllocator("lsq")
    with pytest.raises(ConfigError):
        ThrustAllocator("qp", weights=[1, 1, 1])
