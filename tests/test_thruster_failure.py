"""Thruster failure: allocation on the healthy thrusters, the simulated fault, a run that
keeps going (docs/reliability.md)."""

from __future__ import annotations

import numpy as np
import pytest

from usm_qp.control.allocation import ThrustAllocator
from usm_qp.errors import AllocationError, ConfigError, SimulationError
from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario
from usm_qp.scenarios.runner import run_scenario
from usm_qp.simulation import Simulator

TASK = TASKS_DIR / "thruster_failure.toml"


def bent_configurations(robot, rng, n=8):
    """Random joint angles within +-40 deg (T(q) then has full rank 6)."""
    for _ in range(n):
        q = robot.neutral()
        q[7:] = rng.uniform(-0.7, 0.7, robot.n_joints)
        yield q


@pytest.mark.parametrize("failed", [[2], [3], [0, 5]])  # 0-based: thrusters 3, 4; 1 and 6
def test_failed_thrusters_never_commanded_and_demand_met(robot, rng, failed):
    allocator = ThrustAllocator("qp")
    for j in failed:
        allocator.fail_thruster(j, "zero")
    healthy = np.setdiff1d(np.arange(robot.n_thrusters), failed)
    for q in bent_configurations(robot, rng):
        T = robot.thruster_matrix(q)
        u_h = rng.uniform(-35.0, 35.0, len(healthy))  # a demand the reduced T can meet
        tau = T[:, healthy] @ u_h
        result = allocator.allocate(T, tau)
        assert np.all(result.u[failed] == 0.0)
        np.testing.assert_allclose(T[:, healthy] @ result.u[healthy], tau, atol=1e-6)
        assert result.error < 1e-6 and np.abs(result.u).max() <= 40.0 + 1e-9


def test_stuck_thruster_wrench_is_compensated(robot, rng):
    allocator = ThrustAllocator("qp")
    allocator.fail_thruster(3, "stuck", 25.0)
    healthy = np.setdiff1d(np.arange(robot.n_thrusters), [3])
    for q in bent_configurations(robot, rng):
        T = robot.thruster_matrix(q)
        tau = T[:, healthy] @ rng.uniform(-10.0, 10.0, len(healthy)) + T[:, 3] * 25.0
        result = allocator.allocate(T, tau)
        assert result.u[3] == 25.0
        np.testing.assert_allclose(T[:, healthy] @ result.u[healthy] + T[:, 3] * 25.0, tau,
                                   atol=1e-6)
    allocator.repair()
    assert not allocator.failed


def test_pinv_allocation_skips_failed_thrusters(robot, rng):
    allocator = ThrustAllocator("pinv")
    allocator.fail_thruster(2, "zero")
    q = next(bent_configurations(robot, rng))
    T = robot.thruster_matrix(q)
    result = allocator.allocate(T, np.array([20.0, 5.0, -3.0, 0.5, 1.0, -2.0]))
    assert result.u[2] == 0.0 and np.abs(result.u).max() > 0.0
    with pytest.raises(AllocationError, match="mode"):
        allocator.fail_thruster(1, "wobbly")
    with pytest.raises(AllocationError, match="index >= 0"):
        allocator.fail_thruster(-1)


def test_simulator_refuses_a_thruster_it_does_not_have(robot):
    sim = Simulator(robot)
    with pytest.raises(SimulationError, match="index .* must be < 7, got 7"):
        sim.fail_thruster(7)
    with pytest.raises(SimulationError, match="zero or stuck"):
        sim.fail_thruster(1, "melted")


def test_simulator_applies_zero_and_stuck_faults(robot):
    sim = Simulator(robot, thruster_tau=0.0)
    sim.reset(robot.neutral())
    sim.step(0.01, np.full(robot.n_thrusters, 20.0))
    assert sim.fail_thruster(2, "zero") == 0.0
    assert sim.fail_thruster(3, "stuck") == 20.0
    sim.step(0.01, np.full(robot.n_thrusters, -40.0))
    assert sim.thrust[2] == 0.0 and sim.data.ctrl[2] == 0.0
    assert sim.thrust[3] == 20.0 and sim.data.ctrl[3] == 20.0
    assert sim.thrust[0] == -40.0
    sim.reset(robot.neutral())  # a fresh run: every thruster healthy
    sim.step(0.01, np.full(robot.n_thrusters, -40.0))
    assert sim.thrust[2] == -40.0 and not sim.failed


@pytest.mark.parametrize("mode", ["zero", "stuck"])
def test_short_closed_loop_with_a_failure_keeps_going(mode):
    scenario = load_scenario(TASK, sets=["duration_s=12.0", "faults.time_s=4.0",
                                         f"faults.mode=\"{mode}\""])
    result = run_scenario(scenario)
    log, metrics = result.log, result.metrics
    assert len(log.t) == 1200 and np.isfinite(log.q).all()
    after = log.t >= 4.0
    held = log.thrust[after][0, 2]
    if mode == "zero":
        assert held == 0.0
    np.testing.assert_array_equal(log.thrust[after][:, 2], held)  # frozen from the fault on
    np.testing.assert_array_equal(log.thrust_cmd[after][:, 2], held)  # never commanded
    assert metrics["thruster_failure"]["failed_thrusters"] == [3]
    assert metrics["deviation_after_failure_mean_m"] < 0.2
    assert metrics["deviation_before_failure_mean_m"] < 0.2


def test_fault_config_is_checked(robot):
    with pytest.raises(ConfigError, match=r"thrusters 1\.\.7, not 8"):
        run_scenario(load_scenario(TASK, sets=["faults.thrusters=[8]"]), robot)
    with pytest.raises(ConfigError, match="numbered from 1"):
        load_scenario(TASK, sets=["faults.thrusters=[0]"])
    with pytest.raises(ConfigError, match="repeated"):
        load_scenario(TASK, sets=["faults.thrusters=[3, 3]"])
    with pytest.raises(ConfigError, match="faults.mode.*zero.*stuck"):
        load_scenario(TASK, sets=["faults.mode=\"off\""])
    with pytest.raises(ConfigError, match="faults.time_s"):
        load_scenario(TASK, sets=["faults.time_s=-1.0"])
