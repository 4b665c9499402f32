"""Hydrodynamics: a plain-loop reference, restoring forces, added mass, drift and surge."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from usm_qp.control.added_mass import BaseInertia
from usm_qp.kinematics.mujoco_convert import velocity_map
from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario, run_scenario
from usm_qp.scenarios.metrics import attitude_from_upright
from usm_qp.simulation import HydroParams, Simulator, constant_current


def reference_wrench(p: HydroParams, sim: Simulator, current, acc):
    """Per-module loop of the same model, with 200-point midpoint quadrature (world frame)."""
    d, sl = sim.data, sim.body_ids
    mods = sorted(sim.robot.modules, key=lambda m: sim.model.body(m.name).id)
    forces, torques = [], []
    for k, mod in enumerate(mods):
        R = d.ximat[sl][k].reshape(3, 3)
        w = d.cvel[sl][k, :3]
        v = d.cvel[sl][k, 3:] + np.cross(w, d.xipos[sl][k] - d.subtree_com[1]) - current
        vb, wb = R.T @ v, R.T @ w
        r, L, V = mod.radius, mod.length, mod.volume
        f, mom = np.zeros(3), np.zeros(3)
        f[0] = -0.5 * p.rho * p.skin_friction * 2 * np.pi * r * L * abs(vb[0]) * vb[0]
        is_front, is_tail = mod.index == len(mods) - 1, mod.index == 0
        if (is_front and vb[0] > 0) or (is_tail and vb[0] < 0):
            f[0] -= 0.5 * p.rho * p.nose_drag * np.pi * r**2 * abs(vb[0]) * vb[0]
        xs = (np.arange(200) + 0.5) / 200 * L - L / 2
        for x in xs:
            vp = vb + np.cross(wb, [x, 0, 0])
            vp[0] = 0.0
            df = -0.5 * p.rho * p.cross_flow * 2 * r * np.linalg.norm(vp) * vp * (L / 200)
            f += df
            mom += np.cross([x, 0, 0], df)
        skin = 0.5 * p.rho * p.skin_friction * 2 * np.pi * r * L * r**3
        mom[0] = -(p.roll_damping * L + skin * abs(wb[0])) * wb[0]
        m_cross = p.rho * np.pi * r**2 * L
        f[0] += (m_cross - p.axial_added_mass * p.rho * V) * (acc[k] @ R[:, 0])
        buoyancy = np.array([0.0, 0.0, p.rho * V * p.gravity])
        F = R @ f + buoyancy + np.array([0.0, 0.0, m_cross * p.gravity])
        Tq = R @ mom + np.cross(R @ [0.0, 0.0, -p.cb_offset], buoyancy)
        forces.append(F)
        torques.append(Tq)
    return np.array(forces), np.array(torques)


@pytest.mark.filterwarnings("ignore:eely.xml. not neutrally buoyant")  # at rho = 1000
@pytest.mark.parametrize("params", [HydroParams(), HydroParams(axial_added_mass=0.3, rho=1000.0)])
def test_vectorised_wrench_matches_loop_reference(robot, rng, params):
    sim = Simulator(robot, params)
    q = robot.random_configuration(rng)
    sim.reset(q, rng.normal(size=robot.nv) * 0.5)
    mujoco.mj_forward(sim.model, sim.data)
    current = np.array([0.1, -0.2, 0.05])
    acc = rng.normal(size=(9, 3))
    v, w = sim._cm_velocity()
    R = sim.data.ximat[sim.body_ids]
    force, torque = sim.hydro.wrench(R, v, w, current, acc)
    f_ref, t_ref = reference_wrench(params, sim, current, acc)
    # 2-point Gauss vs 200-point quadrature of |v|v along a module: a few percent at most
    np.testing.assert_allclose(force, f_ref, rtol=0.0, atol=0.03 * np.abs(f_ref).max())
    np.testing.assert_allclose(torque, t_ref, rtol=0.0, atol=0.05 * np.abs(t_ref).max())


def test_pure_translation_is_exact_and_relative_to_the_water(robot):
    """Moving at V through still water is the same as resting in a current -V."""
    sim = Simulator(robot)
    q = robot.neutral()
    zeta = np.zeros(robot.nv)
    zeta[:3] = [0.3, 0.2, -0.1]
    sim.reset(q, zeta)
    v, w = sim._cm_velocity()
    R = sim.data.ximat[sim.body_ids]
    f_moving, _ = sim.hydro.wrench(R, v, w, np.zeros(3))
    sim.reset(q)
    v0, w0 = sim._cm_velocity()
    f_current, _ = sim.hydro.wrench(R, v0, w0, -(R.reshape(-1, 3, 3)[0] @ zeta[:3]))
    np.testing.assert_allclose(f_moving, f_current, atol=1e-12)
    f_ref, _ = reference_wrench(HydroParams(), sim, -(R.reshape(-1, 3, 3)[0] @ zeta[:3]),
                                np.zeros((9, 3)))
    np.testing.assert_allclose(f_current, f_ref, atol=1e-9)


def test_buoyancy_is_neutral_and_restoring(robot):
    sim = Simulator(robot)
    q = robot.neutral()
    sim.reset(q)
    sim.step(0.002, np.zeros(7))
    lift = sim.data.xfrc_applied[sim.body_ids, 2].sum()
    added = sum(sim.model.body_mass[1:]) - robot.total_mass
    assert lift == pytest.approx((robot.total_mass + added) * 9.81, rel=1e-12)
    # rolled +20 deg: the buoyancy torque about the body x axis is negative (restoring)
    R = pin.Quaternion(q[3:7]).toRotationMatrix() @ pin.rpy.rpyToMatrix(0.35, 0, 0)
    q[3:7] = pin.Quaternion(R).coeffs()
    sim.reset(q)
    sim.step(0.002, np.zeros(7))
    torque = sim.data.xfrc_applied[sim.body_ids, 3:].sum(axis=0)
    assert (R.T @ torque)[0] < 0.0


@pytest.mark.parametrize("params", [HydroParams(), HydroParams(axial_added_mass=0.25)])
def test_simulator_inertia_equals_controller_m11(robot, rng, params):
    """MuJoCo's augmented bodies plus the surge correction = CRBA + added mass (M11), for
    any axial added mass: one parameter object configures both."""
    sim = Simulator(robot, params)
    inertia = BaseInertia(robot, params)
    for _ in range(3):
        q = robot.random_configuration(rng)
        sim.reset(q)
        M = np.zeros((sim.model.nv, sim.model.nv))
        mujoco.mj_fullM(sim.model, sim.data, M)  # MuJoCo 4 signature (m, d, dst)
        S = velocity_map(q)
        M_zeta = S.T @ M @ S
        rigid = inertia.matrix(q) - _axial_correction(inertia, q)
        np.testing.assert_allclose(M_zeta[:6, :6], rigid, atol=1e-6 * np.abs(rigid).max())


def _axial_correction(inertia: BaseInertia, q):
    saved = inertia.axial.copy()
    full = inertia.matrix(q)
    inertia.axial[:] = 0.0
    rigid = inertia.matrix(q)
    inertia.axial[:] = saved
    return full - rigid


@pytest.mark.parametrize("axial", [0.1, 0.3])
def test_surge_acceleration_sees_the_added_mass(robot, axial):
    """With drag off, 80 N of surge thrust accelerates m + k m (k = axial_added_mass of
    the displaced water; the Eely is neutral), not m + m_cross."""
    params = HydroParams(skin_friction=0.0, nose_drag=0.0, cross_flow=0.0,
                         axial_added_mass=axial)
    sim = Simulator(robot, params)
    sim.reset(robot.neutral())
    thrust = np.array([0, 0, 40.0, 40.0, 0, 0, 0])
    sim.step(0.5, thrust)
    v0 = sim.zeta[0]
    sim.step(0.5, thrust)
    accel = (sim.zeta[0] - v0) / 0.5
    expected = 80.0 / ((1.0 + axial) * robot.total_mass)
    assert accel == pytest.approx(expected, rel=0.01)


def _scenario(name, **changes):
    s = load_scenario(TASKS_DIR / f"{name}.toml")
    return s.replace(**changes)


def test_drift_holds_depth_and_restores_roll():
    result = run_scenario(_scenario("drift"))
    assert result.metrics["duration_s"] == pytest.approx(60.0)
    assert result.metrics["depth_drift_m"] < 0.02
    assert result.metrics["final_roll_deg"] < 3.0
    start = attitude_from_upright(result.log.q[0])[0]
    assert start == pytest.approx(30.0, abs=1e-6)


def test_roll_is_restored_by_the_buoyancy_couple_only():
    """With the CB at the CG (no couple) the released 30 deg roll stays."""
    s = _scenario("drift", duration_s=10.0)
    s = s.replace(hydrodynamics=s.hydrodynamics.replace(cb_offset=0.0))
    result = run_scenario(s)
    assert abs(attitude_from_upright(result.log.q[-1])[0]) == pytest.approx(30.0, abs=0.5)


def analytic_surge_speed(s) -> float:
    """80 N = 1/2 rho u^2 (C_f 2 pi r L + C_n pi r^2), from the scenario's coefficients."""
    h, r, total_length = s.hydrodynamics, 0.085, 3.30
    area = h.skin_friction * 2 * np.pi * r * total_length + h.nose_drag * np.pi * r**2
    return float(np.sqrt(2 * sum(s.control.thrust) / (1026.0 * area)))


@pytest.mark.parametrize("hydro_hz", [500.0, 100.0])
def test_surge_terminal_speed_is_analytic(hydro_hz):
    s = _scenario("surge", duration_s=25.0)
    s = s.replace(simulation=s.simulation.replace(hydro_hz=hydro_hz))
    result = run_scenario(s)
    speed = result.metrics["final_surge_speed_mps"]
    assert speed == pytest.approx(analytic_surge_speed(s), rel=0.05)
    assert speed == pytest.approx(2.995, rel=0.005)  # the value in docs/hydrodynamics.md


def test_time_varying_current_drags_the_robot(robot):
    from usm_qp.simulation import table_current

    sim = Simulator(robot, current=table_current([0.0, 1.0], [[0, 0, 0], [0, 0.5, 0]]))
    sim.reset(robot.neutral())
    sim.step(3.0, np.zeros(7))
    assert sim.data.qvel[1] > 0.05  # pushed along +y by the current
    assert constant_current([1, 2, 3])(5.0).tolist() == [1, 2, 3]


def test_a_robot_that_is_not_neutral_sinks_as_archimedes_says(tmp_path, robot):
    """Volumes 3 % short of neutral (the MJCF's volume numerics): a warning, and with drag
    off the vertical momentum of the whole robot (bodies with their added mass) grows at
    the net force (rho V - m) g: momentum balance, whatever the internal joint forces."""
    from usm_qp import Robot
    from usm_qp.paths import DEFAULT_ROBOT
    from usm_qp.simulation.simulator import BuoyancyWarning

    text = DEFAULT_ROBOT.read_text()
    for m in robot.modules:
        text = text.replace(f'name="volume_{m.body}" data="{m.volume!r}"',
                            f'name="volume_{m.body}" data="{0.97 * m.volume!r}"')
    path = tmp_path / "heavy.xml"
    path.write_text(text)
    heavy = Robot.from_mjcf(path)
    assert heavy.total_volume == pytest.approx(0.97 * robot.total_volume, rel=1e-12)
    params = HydroParams(skin_friction=0.0, nose_drag=0.0, cross_flow=0.0, roll_damping=0.0)
    with pytest.warns(BuoyancyWarning, match="heavy.xml: not neutrally buoyant: it displaces "
                                             "80.911 kg of water and weighs 83.414 kg"):
        sim = Simulator(heavy, params)
    sim.reset(heavy.neutral())
    sim.step(1.0, np.zeros(7))
    mujoco.mj_forward(sim.model, sim.data)
    mujoco.mj_subtreeVel(sim.model, sim.data)
    root = sim.body_ids.start
    momentum = sim.model.body_subtreemass[root] * sim.data.subtree_linvel[root, 2]
    net = (params.rho * heavy.total_volume - heavy.total_mass) * params.gravity  # < 0
    assert momentum == pytest.approx(net * 1.0, rel=1e-6)


def test_hydro_params_are_checked_and_shared_with_the_controller():
    from usm_qp.control.added_mass import AddedMassParams
    from usm_qp.errors import SimulationError

    assert isinstance(HydroParams(), AddedMassParams)
    for bad, match in (({"cross_flow": -1.0}, "cross_flow: input should be greater"),
                       ({"rho": 0.0}, "rho"), ({"axial_added_mass": 2.0}, "axial_added_mass"),
                       ({"nose_drag": float("nan")}, "nose_drag"), ({"drag": 1.0}, "unknown")):
        with pytest.raises(SimulationError, match=match):
            HydroParams(**bad)


@pytest.mark.filterwarnings("ignore:eely.xml. not neutrally buoyant")  # at rho = 1000
@pytest.mark.parametrize("params", [HydroParams(), HydroParams(axial_added_mass=0.3, rho=1000.0,
                                                               cb_offset=0.05)])
def test_compiled_hydro_step_equals_the_numpy_wrench(robot, rng, params):
    """hydro_step (compiled, what the simulator runs) against HydroModel.wrench (numpy) on
    random states, moving water, both surging directions (the nose term on the front and
    on the tail) and several calls in a row (the CM accelerations carried between them)."""
    sims = {k: Simulator(robot, params, current=constant_current([0.1, -0.2, 0.05]), kernel=k)
            for k in ("compiled", "numpy")}
    for surge in (1.0, -1.0):
        q = robot.random_configuration(rng)
        zeta = rng.normal(size=robot.nv) * 0.5
        zeta[0] = surge
        for sim in sims.values():
            sim.reset(q, zeta)
        for elapsed in (0.0, 0.002, 0.01, 0.002):
            for sim in sims.values():
                mujoco.mj_forward(sim.model, sim.data)
                sim.apply_hydrodynamics(elapsed)
            a, b = (sims[k].data.xfrc_applied[sims[k].body_ids] for k in ("compiled", "numpy"))
            assert np.abs(b).max() > 1.0  # real forces, not zeros on both sides
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
            np.testing.assert_allclose(sims["compiled"]._acc, sims["numpy"]._acc, rtol=1e-12,
                                       atol=1e-12)
            for sim in sims.values():  # move on: a new state, so the accelerations change
                mujoco.mj_step(sim.model, sim.data)


def test_compiled_and_numpy_hydrodynamics_give_one_trajectory(robot):
    """Two seconds of surging and turning under both kernels: the same states to
    round-off (the compiled step changes speed, not physics)."""
    logs = {}
    for kernel in ("compiled", "numpy"):
        sim = Simulator(robot, hydro_substeps=5, thruster_tau=0.1, kernel=kernel,
                        current=constant_current([0.0, 0.2, 0.0]))
        sim.reset(robot.neutral())
        states = []
        for k in range(200):
            sim.step(0.01, np.array([5.0, -3.0, 30.0, 25.0, 0.0, 4.0, -2.0]),
                     np.full(robot.n_joints, 0.2 * np.sin(0.05 * k)))
            states.append(np.concatenate(sim.state()))
        logs[kernel] = np.array(states)
    assert np.abs(logs["numpy"][-1, :3] - logs["numpy"][0, :3]).max() > 0.3  # it moved
    np.testing.assert_allclose(logs["compiled"], logs["numpy"], rtol=0.0, atol=1e-9)


def test_simulator_kernel_is_checked(robot):
    from usm_qp.errors import SimulationError

    with pytest.raises(SimulationError, match="kernel"):
        Simulator(robot, kernel="fortran")
