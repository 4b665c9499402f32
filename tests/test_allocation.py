"""Thrust allocation (thesis eq. 3.13 and the saturated QP) on T(q) of the Eely and of
the second robot (usm7, asymmetric per-thruster limits)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from usm_qp import Robot, SolverNotFound
from usm_qp.cli import main
from usm_qp.control.allocation import AllocationParams, ThrustAllocator
from usm_qp.errors import AllocationError, StateError
from usm_qp.paths import ROBOTS_DIR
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
    with pytest.raises(AllocationError, match="method: .*'pinv' or 'qp'"):
        ThrustAllocator("lsq")
    with pytest.raises(AllocationError, match="weights"):
        ThrustAllocator("qp", weights=[1, 1, 1])


@pytest.fixture(scope="module")
def usm7():
    return Robot.from_mjcf(ROBOTS_DIR / "usm7.xml")


def _bent(robot, rng):
    q = robot.neutral()
    q[7:] = rng.uniform(0.3, 0.8, robot.n_joints) * rng.choice([-1, 1], robot.n_joints)
    return q


@pytest.mark.parametrize("solver", ["daqp", "quadprog"])
def test_asymmetric_limits_bind_and_feasible_demands_are_exact(usm7, rng, solver):
    """usm7: surge thrusters -25 / +50 N, others +-30 N (its MJCF). The QP never leaves
    [lower, upper]; demands made by thrust inside the box are reproduced to 1e-6 even
    where +-u_max symmetric bounds would have been the wrong box; pinv + clip clips to the
    same box; neither is ever better than the QP."""
    lower, upper = usm7.thrust_limits
    qp = ThrustAllocator.from_params(AllocationParams(method="qp", solver=solver), usm7)
    pinv = ThrustAllocator.from_params(AllocationParams(method="pinv"), usm7)
    np.testing.assert_array_equal(qp.limits(6)[0], lower)
    T = usm7.thruster_matrix(_bent(usm7, rng))
    hit_lower = hit_upper = 0
    for _ in range(300):
        feasible = T @ rng.uniform(lower, upper)
        a = qp.allocate(T, feasible)
        assert a.error <= 1e-6
        assert np.all(a.u >= lower - 1e-9) and np.all(a.u <= upper + 1e-9)
        far = T @ rng.uniform(2 * lower, 2 * upper)
        b, c = qp.allocate(T, far), pinv.allocate(T, far)
        for r in (b, c):
            assert np.all(r.u >= lower - 1e-9) and np.all(r.u <= upper + 1e-9)
            at = (r.u <= lower + 1e-6) | (r.u >= upper - 1e-6)
            np.testing.assert_array_equal(r.saturated_thrusters, at)
            assert r.saturated == bool(at.any())
        assert b.error <= c.error + 1e-9
        hit_lower += int(np.any(b.u[2:4] <= -25.0 + 1e-6))
        hit_upper += int(np.any(b.u[2:4] >= 50.0 - 1e-6))
    assert hit_lower > 10 and hit_upper > 10  # both asymmetric bounds were active


def test_pinv_clips_to_each_thrusters_own_limits(rng):
    T = rng.normal(size=(6, 5))
    lower, upper = np.array([-5.0, -10, -20, -1, 0]), np.array([50.0, 10, 5, 1, 30])
    alloc = ThrustAllocator("pinv", u_max=upper, u_min=lower, damping=0.1)
    tau = rng.normal(size=6) * 40
    reference = np.clip(T.T @ np.linalg.solve(T @ T.T + 0.01 * np.eye(6), tau), lower, upper)
    np.testing.assert_allclose(alloc.allocate(T, tau).u, reference, atol=1e-12)
    assert ThrustAllocator(u_max=25.0).limits(3)[0].tolist() == [-25.0] * 3  # u_min = -u_max


def test_limits_from_the_robot_and_overrides(usm7):
    lower, upper = usm7.thrust_limits
    a = ThrustAllocator.from_params(AllocationParams(), usm7)
    np.testing.assert_array_equal(np.vstack(a.limits(6)), np.vstack([lower, upper]))
    b = ThrustAllocator.from_params(AllocationParams(u_max=20.0), usm7)  # -u_max within -25
    np.testing.assert_array_equal(b.limits(6)[0], np.maximum(-20.0, lower))
    np.testing.assert_array_equal(b.limits(6)[1], np.full(6, 20.0))
    with pytest.raises(AllocationError, match="u_max of thruster 1 .*outside the robot's limit 30"):
        ThrustAllocator.from_params(AllocationParams(u_max=40.0), usm7)
    with pytest.raises(AllocationError, match="u_min of thruster 3 .*limit -25"):
        ThrustAllocator.from_params(AllocationParams(u_min=-28.0), usm7)
    with pytest.raises(AllocationError, match="u_max has 3 limits but the robot has 6"):
        ThrustAllocator.from_params(AllocationParams(u_max=(10.0, 10.0, 10.0)), usm7)
    with pytest.raises(AllocationError, match="u_max has 7 limits but T\\(q\\) has 6"):
        ThrustAllocator(u_max=np.full(7, 40.0)).allocate(np.ones((6, 6)), np.zeros(6))


@pytest.mark.parametrize("kwargs, match", [
    ({"u_max": -1.0}, "u_max: one limit for every thruster must be > 0"),
    ({"u_max": [10.0, -1.0]}, "every thruster's upper limit must be >= 0"),
    ({"u_max": 10.0, "u_min": 1.0}, "u_min: every lower limit must be <= 0"),
    ({"u_max": [10.0, 10.0], "u_min": [-1.0]}, "u_min has 1 limits but u_max has 2"),
    ({"u_max": [10.0, 0.0], "u_min": [-1.0, 0.0]}, "u_min must be below u_max"),
    ({"u_max": float("nan")}, "u_max"),
    ({"u_max": "40"}, "u_max"),
    ({"u_max": None}, "u_max is None"),
    ({"damping": -0.1}, "damping: input should be greater than or equal to 0"),
    ({"rate_limit": 0.0}, "rate_limit: input should be greater than 0"),
    ({"min_singular_value": -1.0}, "min_singular_value"),
    ({"weights": [1, 1, 1, 1, 1, 0]}, "weights.5"),
])
def test_bad_parameters_name_the_argument(kwargs, match):
    with pytest.raises(AllocationError, match=match):
        ThrustAllocator(**kwargs)


def test_u_max_as_an_array_works(robot, rng):
    T = robot.thruster_matrix(_bent(robot, rng))
    limits = np.array([10.0, 20, 30, 40, 30, 20, 10])
    alloc = ThrustAllocator("qp", u_max=limits)
    for _ in range(50):
        u = alloc.allocate(T, T @ rng.uniform(-3 * limits, 3 * limits)).u
        assert np.all(np.abs(u) <= limits + 1e-9)


def test_bad_demands_are_state_errors(robot):
    alloc, T = ThrustAllocator("qp"), robot.thruster_matrix(robot.neutral())
    for bad_T, bad_tau, match in ((T[:5], np.zeros(6), "shape"), (T, np.zeros(5), "shape"),
                                  (T, np.array([0, 0, np.nan, 0, 0, 0]), "NaN"),
                                  (np.full((6, 7), np.inf), np.zeros(6), "NaN"),
                                  (T, "tau", "numeric"), (T.astype(complex), np.zeros(6), "real")):
        with pytest.raises(StateError, match=match):
            alloc.allocate(bad_T, bad_tau)


def test_cached_factorisation_follows_the_values_of_T(robot, rng):
    """The allocator keeps T's factorisations while an equal T comes back; a T changed in
    place (same array, new values) is factorised again: every answer equals a fresh
    allocator's, bit for bit."""
    for method in ("pinv", "qp"):
        kept = ThrustAllocator(method)
        T = robot.thruster_matrix(_bent(robot, rng))
        for k in range(40):
            if k % 5 == 4:
                T[:] = robot.thruster_matrix(_bent(robot, rng))  # same object, new values
            tau = T @ rng.uniform(-60, 60, 7)
            np.testing.assert_array_equal(kept.allocate(T, tau).u,
                                          ThrustAllocator(method).allocate(T, tau).u)


def test_diagnostics_count_what_happened(robot, rng):
    alloc = ThrustAllocator("qp")
    T = robot.thruster_matrix(_bent(robot, rng))
    used_qp = saturated = 0
    for k in range(30):
        r = alloc.allocate(T, T @ rng.uniform(-1, 1, 7) * (30.0 if k % 2 else 100.0))
        used_qp += r.used_qp
        saturated += r.saturated
    d = alloc.diagnostics()
    assert d == {"method": "qp", "solver": "daqp", "allocations": 30, "qp_allocations": used_qp,
                 "saturated_allocations": saturated, "fallback_count": 0, "fallbacks": {}}
    assert 0 < saturated < 30 and used_qp >= saturated
    import json

    json.dumps(d)  # JSON-ready


def test_a_run_with_undamped_pinv_is_the_moore_penrose_allocation(tmp_path):
    """``usm-qp run station_keeping`` with pinv at damping 0 starts straight (T of rank 5,
    T T^T singular) and runs to its end; no thrust saturates, so the Moore-Penrose answer
    meets every demand (they have no roll) to round-off on every tick."""
    out = tmp_path / "run"
    assert main(["run", "station_keeping", "--set", "allocation.method=pinv", "--set",
                 "allocation.damping=0", "--set", "duration_s=1", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    series = np.load(out / "timeseries.npz")
    assert metrics["stopped_by"] == "duration" and metrics["saturation_fraction"] == 0.0
    assert np.isfinite(series["thrust_cmd"]).all()
    tau = np.linalg.norm(series["tau_c"], axis=1)
    assert (tau > 0.1).sum() > 50  # real demands, not idle ticks
    assert np.all(series["wrench_error"] <= 1e-9 * (1.0 + tau))
