"""The simulator's compiled step against its references: each kernel against its numpy
reference, the reordered step against the original sequence of MuJoCo calls, and the
closed loop under both kernels; the runner hands the controller the state it logs."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from usm_qp.control.controllers import ControlOutput
from usm_qp.kinematics.mujoco_convert import q_from_qpos, zeta_from_qvel
from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario
from usm_qp.scenarios.runner import build_controller, initial_configuration, load_robot
from usm_qp.simulation import Simulator, constant_current
from usm_qp.simulation.hydrodynamics import hydro_step
from usm_qp.simulation.kernels import (
    hydro_step_reference,
    observe_state,
    observe_state_reference,
    step_inputs,
    step_inputs_reference,
)
from usm_qp.simulation.runner import DivergenceError, run


def _random_mujoco_state(robot, rng, scale: float = 1.0):
    """qpos (w x y z quaternion of any norm) and qvel of a random state."""
    qpos = np.concatenate([rng.normal(size=3), rng.normal(size=4) * scale,
                           rng.uniform(-1.0, 1.0, robot.n_joints)])
    return qpos, rng.normal(size=robot.nv)


@pytest.mark.parametrize("scale", [1.0, 1e-3, 37.0])  # unnormalised quaternions too
def test_observe_state_equals_the_pinocchio_conversion(robot, rng, scale):
    for _ in range(50):
        qpos, qvel = _random_mujoco_state(robot, rng, scale)
        q, zeta = np.full(robot.nq, np.nan), np.full(robot.nv, np.nan)
        assert observe_state(qpos, qvel, q, zeta)
        np.testing.assert_array_equal(q, q_from_qpos(qpos))  # a permutation: exact
        expected = zeta_from_qvel(q_from_qpos(qpos), qvel)  # Pinocchio's rotation
        np.testing.assert_allclose(zeta, expected, rtol=1e-12, atol=1e-12 * np.abs(qvel).max())
        q_ref, zeta_ref = np.empty(robot.nq), np.empty(robot.nv)
        assert observe_state_reference(qpos, qvel, q_ref, zeta_ref)
        np.testing.assert_array_equal(q_ref, q)


@pytest.mark.parametrize("where", ["qpos", "qvel"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_observe_state_flags_every_non_finite_entry(robot, rng, where, bad):
    """Each entry in turn (the quaternion, a joint, a base velocity): both kernels say
    the state is not finite, and a finite one with huge values is still finite."""
    qpos, qvel = _random_mujoco_state(robot, rng)
    target = qpos if where == "qpos" else qvel
    for i in range(len(target)):
        saved = target[i]
        target[i] = bad
        for kernel in (observe_state, observe_state_reference):
            assert not kernel(qpos, qvel, np.empty(robot.nq), np.empty(robot.nv)), (kernel, i)
        target[i] = saved
    qvel[:] = 1e300
    assert observe_state(qpos, qvel, np.empty(robot.nq), np.empty(robot.nv))


def _copies(*arrays):
    return [np.array(a) for a in arrays]


@pytest.mark.filterwarnings("ignore:eely.xml. not neutrally buoyant")
@pytest.mark.parametrize("alpha", [1.0, 0.3, 0.0])
def test_step_inputs_equal_the_numpy_reference(robot, rng, alpha):
    """The compiled thrust lag + hydrodynamics against numpy on MuJoCo states after
    mj_step1, calls in a row (the accelerations carried), thrusters in a shuffled order."""
    sim = Simulator(robot, current=constant_current([0.1, -0.2, 0.05]))
    sim.reset(robot.random_configuration(rng), rng.normal(size=robot.nv))
    m, d, h = sim.model, sim.data, sim.hydro
    ids = rng.permutation(sim._thrust_ids)  # any actuator order
    n = sim._v_prev.shape[0]
    fast = _copies(rng.normal(size=robot.n_thrusters), d.ctrl, np.zeros((n, 3)),
                   np.zeros((n, 3)), np.zeros((n, 6)))  # thrust, ctrl, v_prev, acc, xfrc
    ref = _copies(*fast)
    cmd = rng.uniform(-30.0, 30.0, robot.n_thrusters)
    for elapsed in (0.0, 0.002, 0.01):
        mujoco.mj_step1(m, d)
        current = np.array([0.3, 0.0, -0.1])
        step_inputs(cmd, alpha, fast[0], fast[1], ids, *sim._views, h.coefficients, h.front,
                    h.tail, *fast[2:], current, elapsed)
        step_inputs_reference(cmd, alpha, ref[0], ref[1], ids, *sim._views, h, *ref[2:],
                              current, elapsed)
        for a, b, what in zip(fast, ref, ("thrust", "ctrl", "v_prev", "acc", "xfrc"),
                              strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(b).max()),
                                       err_msg=what)
        assert np.abs(ref[4]).max() > 1.0 and (elapsed == 0.0 or np.abs(ref[3]).max() > 0.0)
        np.testing.assert_array_equal(fast[1][ids], fast[0])  # each thrust on its actuator
        d.xfrc_applied[sim.body_ids] = ref[4]
        mujoco.mj_step2(m, d)
    # hydro_step_reference is hydro_step's reference on its own too
    fast, ref = _copies(*fast[2:]), _copies(*fast[2:])
    hydro_step(*sim._views, current, 0.004, h.coefficients, h.front, h.tail, *fast)
    hydro_step_reference(*sim._views, current, 0.004, h, *ref)
    for a, b in zip(fast, ref, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(b).max()))


def _original_step(sim: Simulator, duration: float, thrust_cmd, joint_ref) -> None:
    """The step as first written: the thrust set before mj_step1, hydrodynamics through
    the public apply_hydrodynamics, an explicit while loop over chunks."""
    m, d, dt = sim.model, sim.data, sim.model.opt.timestep
    n_total = max(1, round(duration / dt))
    cmd = np.clip(thrust_cmd, sim.thrust_lower, sim.thrust_upper)
    for i, name in enumerate(sim.robot.joint_names):
        d.ctrl[sim.robot.layout.servo_ids[name]] = joint_ref[i]
    done = 0
    while done < n_total:
        n = min(sim.hydro_substeps, n_total - done)
        sim.thrust += sim._alpha * (cmd - sim.thrust)
        d.ctrl[sim.robot.layout.thrusters.actuator_ids] = sim.thrust
        mujoco.mj_step1(m, d)
        sim.apply_hydrodynamics(sim._elapsed)
        mujoco.mj_step2(m, d)
        if n > 1:
            mujoco.mj_step(m, d, nstep=n - 1)
        sim._elapsed = n * dt
        done += n


@pytest.mark.parametrize("substeps, duration", [(1, 0.01), (3, 0.01), (5, 0.01), (5, 0.002)])
@pytest.mark.parametrize("kernel", ["numpy", "compiled"])
def test_step_equals_the_original_sequence_of_mujoco_calls(robot, substeps, duration, kernel):
    """The thrust written after mj_step1 (which reads no actuator input), chunks that do
    not divide the period, the memoised plan: the same physics, to the bit with the numpy
    reference and to round-off compiled."""
    sims = [Simulator(robot, hydro_substeps=substeps, thruster_tau=0.05, kernel=kernel,
                      current=constant_current([0.0, 0.2, -0.1])) for _ in range(2)]
    for sim in sims:
        sim.reset(robot.neutral())
    for k in range(60):
        cmd = np.array([5.0, -3.0, 30.0, 25.0, 0.0, 4.0, 60.0 * np.sin(0.1 * k)])
        ref = np.full(robot.n_joints, 0.3 * np.sin(0.07 * k))
        sims[0].step(duration, cmd, ref)
        _original_step(sims[1], duration, cmd, ref)
    a, b = (np.concatenate([s.data.qpos, s.data.qvel, s.thrust, [s.data.time]]) for s in sims)
    assert abs(sims[0].data.time - 60 * max(1, round(duration / 0.002)) * 0.002) < 1e-12
    assert np.abs(sims[1].data.qpos[:3]).max() > 1e-3  # it moved
    if kernel == "numpy":
        np.testing.assert_array_equal(a, b)
    else:
        np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-10)


def _scenario_simulator(robot, scenario, kernel: str) -> Simulator:
    s = scenario.simulation
    return Simulator(robot, scenario.hydrodynamics, physics_dt=1.0 / s.physics_hz,
                     hydro_substeps=max(1, round(s.physics_hz / s.hydro_hz)),
                     thruster_tau=s.thruster_tau_s, kernel=kernel,
                     current=constant_current(scenario.current.velocity))


@pytest.mark.parametrize("name", ["station_keeping", "pf_waypoints_cc_on", "surge"])
def test_closed_loop_is_one_trajectory_under_both_kernels(name):
    """A shipped scenario's closed loop with the compiled step and with the numpy
    references (the same controller, built twice): the same run to round-off."""
    scenario = load_scenario(TASKS_DIR / f"{name}.toml").replace(duration_s=1.5)
    robot = load_robot(scenario)
    q0 = initial_configuration(robot, scenario)
    logs = {}
    for kernel in ("compiled", "numpy"):
        sim = _scenario_simulator(robot, scenario, kernel)
        sim.reset(q0)
        logs[kernel] = run(sim, build_controller(robot, scenario, q0), 1.5,
                           1.0 / scenario.simulation.control_hz)
    fast, ref = logs["compiled"], logs["numpy"]
    assert np.abs(ref.zeta[-1]).max() > 1e-3  # it moved
    for series in ("q", "zeta", "thrust", "thrust_cmd"):
        np.testing.assert_allclose(getattr(fast, series), getattr(ref, series), rtol=0.0,
                                   atol=1e-8, err_msg=series)
    np.testing.assert_array_equal(fast.saturated, ref.saturated)


def test_the_controller_gets_the_state_the_log_holds(robot):
    """Each tick's (q, zeta) equals the Pinocchio conversion of MuJoCo's state at that
    moment, and the log's rows are exactly what the controller was given."""
    seen = []

    class Probe:
        def __call__(self, q, zeta, t, dt):
            expected_q = q_from_qpos(sim.data.qpos)
            np.testing.assert_array_equal(q, expected_q)
            np.testing.assert_allclose(zeta, zeta_from_qvel(expected_q, sim.data.qvel),
                                       rtol=1e-12, atol=1e-12)
            seen.append((t, q.copy(), zeta.copy()))
            return ControlOutput(np.array([0.0, 0.0, 20.0, 20.0, 5.0, 0.0, -5.0]),
                                 joint_rate=np.full(robot.n_joints, 0.1))

    sim = Simulator(robot)
    sim.reset(robot.neutral())
    log = run(sim, Probe(), 0.5, 0.01)
    assert len(seen) == len(log.t) == 50
    np.testing.assert_array_equal(log.t, [s[0] for s in seen])
    np.testing.assert_array_equal(log.q, [s[1] for s in seen])
    np.testing.assert_array_equal(log.zeta, [s[2] for s in seen])
    assert np.abs(log.zeta[-1, :6]).max() > 1e-3 and log.q[-1, 7] > 0.02  # thrust, joints
    assert not np.shares_memory(log.q, sim.data.qpos)


def test_a_state_that_is_not_finite_stops_the_run_at_once(robot):
    sim = Simulator(robot)
    sim.reset(robot.neutral())
    sim.data.qvel[8] = np.nan  # a joint rate
    with pytest.raises(DivergenceError, match=r"initial state is not finite: the velocity"):
        run(sim, lambda q, zeta, t, dt: ControlOutput(np.zeros(7)), 0.1, 0.01)
