"""Closed loop: dynamic controller (eq. 3.6-3.7), station keeping, divergence, actuators."""

from __future__ import annotations

import numpy as np
import pytest

from usm_qp.control.controllers import ControlOutput, OpenLoopThrust
from usm_qp.control.dynamic import DynamicController, PoseLoop
from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario, run_scenario
from usm_qp.simulation import Simulator, constant_current
from usm_qp.simulation.runner import DivergenceError, run


def test_dynamic_controller_is_eq_3_7_with_stabilising_sign():
    ctl = DynamicController(kp=2.0, ki=0.5)
    M11 = np.diag([90.0, 160.0, 160.0, 0.3, 150.0, 150.0])
    V, V_r, V_r_dot = np.zeros(6), np.full(6, 0.1), np.full(6, 0.01)
    tau = ctl.wrench(M11, V, V_r, V_r_dot, dt=0.01)
    a = V_r_dot + 2.0 * (V_r - V) + 0.5 * (V_r - V) * 0.01
    np.testing.assert_allclose(tau, M11 @ a)
    assert np.all(tau > 0)  # V below its reference: push forward


def test_pose_loop_points_at_the_target():
    import pinocchio as pin

    loop = PoseLoop(gain=1.0, v_max=0.5)
    base = pin.SE3.Identity()
    target = pin.SE3(np.eye(3), np.array([0.2, -0.1, 0.0]))
    np.testing.assert_allclose(loop.reference(base, target)[:3], [0.2, -0.1, 0.0], atol=1e-12)
    far = pin.SE3(np.eye(3), np.array([10.0, 0.0, 0.0]))
    assert np.linalg.norm(loop.reference(base, far)[:3]) == pytest.approx(0.5)


def test_station_keeping_holds_position_in_current():
    s = load_scenario(TASKS_DIR / "station_keeping.toml")
    assert np.linalg.norm(s.current.velocity) == pytest.approx(0.2)
    result = run_scenario(s.replace(duration_s=30.0))
    assert result.metrics["position_error_max_m"] < 0.05
    assert result.metrics["saturation_fraction"] == 0.0
    assert np.abs(result.log.thrust).max() <= 40.0
    # the current pushes: the thrusters must be working against it at the end
    assert np.abs(result.log.thrust[-1]).sum() > 1.0


def test_thruster_lag_is_first_order(robot):
    sim = Simulator(robot, thruster_tau=0.2)
    sim.reset(robot.neutral())
    cmd = np.array([0, 0, 10.0, 10.0, 0, 0, 0])
    sim.step(0.2, cmd)
    assert sim.thrust[2] == pytest.approx(10.0 * (1 - np.exp(-1.0)), rel=1e-9)
    sim.step(0.01, np.full(7, 100.0))  # commands beyond the range are clipped
    sim.step(5.0, np.full(7, 100.0))
    assert sim.thrust.max() == pytest.approx(40.0, rel=1e-6)


def test_joints_follow_their_references(robot):
    sim = Simulator(robot)
    q = robot.neutral()
    sim.reset(q)
    ref = np.radians([10, -10, 10, -10, 10, -10, 10, -10])
    sim.step(3.0, np.zeros(7), ref)
    np.testing.assert_allclose(sim.q[7:], ref, atol=np.radians(1.0))


def test_joint_rates_are_integrated_into_servo_references(robot):
    """A controller giving qdot_r (the joint part of zeta_r): the loop integrates it."""

    class Rate:
        def __call__(self, q, zeta, t, dt):
            rate = np.where(t < 1.0, 0.2, 0.0) * np.ones(robot.n_joints)
            return ControlOutput(np.zeros(robot.n_thrusters), joint_rate=rate)

    sim = Simulator(robot)
    sim.reset(robot.neutral())
    log = run(sim, Rate(), 3.0, 0.01)
    np.testing.assert_allclose(log.q[-1, 7:], 0.2, atol=np.radians(1.0))


def test_divergence_stops_and_says_when(robot, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to ./MUJOCO_LOG.TXT
    sim = Simulator(robot, current=constant_current([1e9, 0.0, 0.0]))
    sim.reset(robot.neutral())
    with pytest.raises(DivergenceError, match=r"diverged at t = \d+\.\d+ s"):
        run(sim, OpenLoopThrust(np.zeros(7)), 1.0, 0.01)


def test_thrust_is_clipped_to_each_thrusters_own_limits():
    """usm7's MJCF: surge thrusters -25 / +50 N, the others +-30 N; the simulator clips
    each command to its own thruster's range, and MuJoCo gets exactly that."""
    from usm_qp import Robot
    from usm_qp.paths import ROBOTS_DIR

    robot = Robot.from_mjcf(ROBOTS_DIR / "usm7.xml")
    sim = Simulator(robot)
    lower, upper = robot.thrust_limits
    np.testing.assert_array_equal(sim.thrust_lower, lower)
    sim.reset(robot.neutral())
    for cmd, expected in ((np.full(6, 100.0), upper), (np.full(6, -100.0), lower),
                          (np.array([10.0, -10, 45, -20, 0, 29]), [10.0, -10, 45, -20, 0, 29])):
        sim.step(0.01, cmd)
        np.testing.assert_array_equal(sim.thrust, expected)
        np.testing.assert_array_equal(sim.data.ctrl[robot.layout.thrusters.actuator_ids],
                                      expected)
    assert list(upper) == [30.0, 30.0, 50.0, 50.0, 30.0, 30.0]
    assert list(lower) == [-30.0, -30.0, -25.0, -25.0, -30.0, -30.0]


def test_run_log_holds_the_limits_and_flags_saturation_per_thruster():
    """Open-loop thrust on usm7 at its asymmetric limits: the log records each thruster's
    range, and a tick is saturated exactly when some thrust sits at its own limit."""
    from usm_qp import Robot
    from usm_qp.paths import ROBOTS_DIR

    robot = Robot.from_mjcf(ROBOTS_DIR / "usm7.xml")
    sim = Simulator(robot)
    sim.reset(robot.neutral())

    class Steps:
        def __call__(self, q, zeta, t, dt):
            u = np.array([0.0, 0.0, 40.0, 40.0, 0.0, 0.0])  # inside (-25, 50): not saturated
            if t >= 0.5:
                u[2] = -25.0  # at the lower limit: saturated (40 N would not be, 50 would)
            return ControlOutput(u)

    log = run(sim, Steps(), 1.0, 0.01)
    np.testing.assert_array_equal(log.thrust_lower, robot.thrust_limits[0])
    np.testing.assert_array_equal(log.thrust_upper, robot.thrust_limits[1])
    np.testing.assert_array_equal(log.saturated, log.t >= 0.5 - 1e-9)


def test_thrust_plot_draws_each_thrusters_own_limits():
    """The thrust figure has a dotted pair at every distinct (lower, upper) range of the
    log, labelled with its thrusters (usm7: +-30 N for 1, 2, 5, 6; -25 / 50 N for 3, 4)."""
    from usm_qp import Robot
    from usm_qp.paths import ROBOTS_DIR
    from usm_qp.scenarios.plots import _thrust_figure

    robot = Robot.from_mjcf(ROBOTS_DIR / "usm7.xml")
    sim = Simulator(robot)
    sim.reset(robot.neutral())
    log = run(sim, OpenLoopThrust(np.zeros(6)), 0.05, 0.01)
    ax = _thrust_figure(log).axes[0]
    horizontal = {line.get_label(): sorted({float(y) for y in line.get_ydata()})
                  for line in ax.lines if len(set(line.get_ydata())) == 1 and
                  line.get_xdata()[0] == 0 and line.get_xdata()[-1] == 1}
    levels = sorted({y for ys in horizontal.values() for y in ys})
    assert levels == [-30.0, -25.0, 30.0, 50.0]
    assert "limits [-30, 30] N: 1, 2, 5, 6" in horizontal
    assert "limits [-25, 50] N: 3, 4" in horizontal


def test_a_run_shorter_than_one_control_period_is_refused(robot):
    from usm_qp.errors import SimulationError

    sim = Simulator(robot)
    sim.reset(robot.neutral())
    with pytest.raises(SimulationError, match="less than one control period"):
        run(sim, OpenLoopThrust(np.zeros(7)), 0.004, 0.01)
