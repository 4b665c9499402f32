"""Pinocchio and MuJoCo read the same MJCF and must agree to machine precision (the Eely
and the second shipped robot, usm7)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from usm_qp import Robot
from usm_qp.kinematics.mujoco_convert import (
    check_joint_order,
    jacobian_to_zeta,
    qpos_from_q,
    qvel_from_zeta,
    tau_from_qfrc,
)

N_CONFIGS = 20
TOL = 1e-9


@pytest.fixture(scope="module", params=["eely.xml", "usm7.xml"])
def pair(request):
    """(robot, MuJoCo model) of a shipped robot."""
    from usm_qp.paths import ROBOTS_DIR

    path = ROBOTS_DIR / request.param
    return Robot.from_mjcf(path), mujoco.MjModel.from_xml_path(str(path))


def _mj_at(mj_model, q):
    data = mujoco.MjData(mj_model)
    data.qpos[:] = qpos_from_q(q)
    mujoco.mj_forward(mj_model, data)
    return data


def _configs(robot, rng):
    return [robot.random_configuration(rng) for _ in range(N_CONFIGS)]


def test_joint_order_matches(robot, mj_model):
    check_joint_order(mj_model, robot.joint_names)
    assert robot.nq == mj_model.nq and robot.nv == mj_model.nv == 14


def test_site_placements_agree(pair, rng):
    robot, mj_model = pair
    for q in _configs(robot, rng):
        data = _mj_at(mj_model, q)
        state = robot.state(q)
        for name in robot.frame_names:
            sid = mj_model.site(name).id
            T = state.placement(name)
            np.testing.assert_allclose(T[:3, 3], data.site_xpos[sid], atol=TOL, err_msg=name)
            R_mj = data.site_xmat[sid].reshape(3, 3)
            np.testing.assert_allclose(T[:3, :3], R_mj, atol=TOL, err_msg=name)


def test_site_jacobians_agree(pair, rng):
    robot, mj_model = pair
    jacp = np.zeros((3, mj_model.nv))
    jacr = np.zeros((3, mj_model.nv))
    for q in _configs(robot, rng):
        data = _mj_at(mj_model, q)
        state = robot.state(q)
        for name in robot.frame_names:
            mujoco.mj_jacSite(mj_model, data, jacp, jacr, mj_model.site(name).id)
            J_mj = jacobian_to_zeta(q, np.vstack([jacp, jacr]))
            J_world = state.jacobian(name, "world")
            np.testing.assert_allclose(J_world, J_mj, atol=TOL, err_msg=name)
            R = state.rotation(name)
            J_local = state.jacobian(name, "local")
            np.testing.assert_allclose(J_local[:3], R.T @ J_mj[:3], atol=TOL, err_msg=name)
            np.testing.assert_allclose(J_local[3:], R.T @ J_mj[3:], atol=TOL, err_msg=name)


def test_site_velocities_agree_through_conversion(robot, mj_model, rng):
    """MuJoCo's own site velocity, from qvel = S zeta, equals J(q) zeta."""
    vel = np.zeros(6)
    for q in _configs(robot, rng)[:5]:
        zeta = rng.normal(size=robot.nv)
        data = mujoco.MjData(mj_model)
        data.qpos[:] = qpos_from_q(q)
        data.qvel[:] = qvel_from_zeta(q, zeta)
        mujoco.mj_forward(mj_model, data)
        state = robot.state(q)
        for name in ("end_effector", "rear", "thruster_3"):
            # flg_local=1: velocity in the site frame, [angular; linear]
            mujoco.mj_objectVelocity(mj_model, data, mujoco.mjtObj.mjOBJ_SITE,
                                     mj_model.site(name).id, vel, 1)
            V = state.jacobian(name, "local") @ zeta
            np.testing.assert_allclose(V[:3], vel[3:], atol=TOL)
            np.testing.assert_allclose(V[3:], vel[:3], atol=TOL)


def test_thruster_matrix_equals_mujoco_actuator_wrench(pair, rng):
    """Column j of T(q) is the base wrench MuJoCo applies for a unit command on thruster j."""
    robot, mj_model = pair
    for q in _configs(robot, rng):
        T = robot.thruster_matrix(q)
        assert T.shape == (6, robot.n_thrusters) == (6, {14: 7, 12: 6}[robot.nv])
        J = {name: robot.jacobian(q, name, "local") for name in robot.thruster_names}
        for j, name in enumerate(robot.thruster_names):
            data = mujoco.MjData(mj_model)
            data.qpos[:] = qpos_from_q(q)
            for i, joint in enumerate(robot.joint_names):  # servos at their setpoint: no force
                data.ctrl[robot.layout.servo_ids[joint]] = q[7 + i]
            data.ctrl[robot.layout.thrusters.actuator_ids[j]] = 1.0
            mujoco.mj_forward(mj_model, data)
            tau = tau_from_qfrc(q, data.qfrc_actuator)
            np.testing.assert_allclose(T[:, j], tau[:6], atol=TOL, err_msg=name)
            # the joint rows follow eq. 3.9 too: tau = J_g,tj^T [1, 0_5]
            np.testing.assert_allclose(J[name][0], tau, atol=TOL, err_msg=name)


def test_thrust_limits_are_the_actuators_ctrlranges(pair):
    robot, mj_model = pair
    lower, upper = robot.thrust_limits
    ranges = mj_model.actuator_ctrlrange[robot.layout.thrusters.actuator_ids]
    np.testing.assert_array_equal(lower, ranges[:, 0])
    np.testing.assert_array_equal(upper, ranges[:, 1])
    assert [mj_model.actuator(i).name for i in robot.layout.thrusters.actuator_ids] == \
        [f"thruster_{j}" for j in range(1, robot.n_thrusters + 1)]


def test_mass_length_and_thruster_rank(robot, rng):
    assert robot.total_mass == pytest.approx(83.4, abs=0.2)
    assert robot.total_length == pytest.approx(3.30, abs=1e-9)
    assert len(robot.modules) == 9 and robot.n_joints == 8
    q = robot.neutral()
    assert np.linalg.matrix_rank(robot.thruster_matrix(q), tol=1e-9) == 5
    q[7:] = rng.uniform(0.2, 0.6, robot.n_joints) * rng.choice([-1, 1], robot.n_joints)
    sigma = np.linalg.svd(robot.thruster_matrix(q), compute_uv=False)
    assert np.linalg.matrix_rank(robot.thruster_matrix(q), tol=1e-9) == 6
    assert sigma[-1] > 1e-3


def test_straight_thruster_matrix_lacks_roll(robot):
    """Straight, no thruster has roll authority: row 4 (roll moment) of T is zero."""
    T = robot.thruster_matrix(robot.neutral())
    np.testing.assert_allclose(T[3], 0.0, atol=1e-12)


def test_collision_geometry_agrees(pair, rng):
    """Pinocchio's geometry model (from the same MJCF) places every module as MuJoCo does."""
    import pinocchio as pin

    robot, mj_model = pair
    geom_data = robot.geometry.createData()
    for q in _configs(robot, rng)[:5]:
        data = _mj_at(mj_model, q)
        state = robot.state(q)
        pin.updateGeometryPlacements(robot.model, state.data, robot.geometry, geom_data)
        for k, obj in enumerate(robot.geometry.geometryObjects):
            gid = mj_model.geom(obj.name).id
            M = geom_data.oMg[k]
            np.testing.assert_allclose(M.translation, data.geom_xpos[gid], atol=TOL)
            np.testing.assert_allclose(M.rotation, data.geom_xmat[gid].reshape(3, 3), atol=TOL)
