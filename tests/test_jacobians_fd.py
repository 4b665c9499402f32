"""Every site Jacobian matches finite differences taken on the manifold (pin.integrate)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

EPS = 1e-6


def test_jacobians_match_finite_differences(robot, rng):
    for _ in range(10):
        q = robot.random_configuration(rng, margin=0.01)
        zeta = rng.normal(size=robot.nv)
        q_plus = pin.integrate(robot.model, q, EPS * zeta)
        q_minus = pin.integrate(robot.model, q, -EPS * zeta)
        state, plus, minus = robot.state(q), robot.state(q_plus), robot.state(q_minus)
        for name in robot.frame_names:
            lin_fd = (plus.position(name) - minus.position(name)) / (2 * EPS)
            ang_fd = pin.log3(minus.rotation(name).T @ plus.rotation(name)) / (2 * EPS)
            J_world = state.jacobian(name, "world")
            J_local = state.jacobian(name, "local")
            np.testing.assert_allclose(J_world[:3] @ zeta, lin_fd, atol=1e-7, err_msg=name)
            np.testing.assert_allclose(J_local[3:] @ zeta, ang_fd, atol=1e-7, err_msg=name)
            R = state.rotation(name)
            np.testing.assert_allclose(J_local[:3] @ zeta, R.T @ lin_fd, atol=1e-7)


def test_point_jacobian_matches_finite_differences(robot, rng):
    q = robot.random_configuration(rng)
    zeta = rng.normal(size=robot.nv)
    state = robot.state(q)
    offset_local = np.array([0.05, -0.02, 0.08])
    point = state.placement("end_effector") @ np.r_[offset_local, 1.0]

    def moved(sign):
        s = robot.state(pin.integrate(robot.model, q, sign * EPS * zeta))
        return (s.placement("end_effector") @ np.r_[offset_local, 1.0])[:3]

    fd = (moved(1) - moved(-1)) / (2 * EPS)
    np.testing.assert_allclose(state.point_jacobian("end_effector", point[:3]) @ zeta, fd,
                               atol=1e-7)
