"""The controllers' per-tick fast paths against independent computations: the written-out
rotations of the guidance (thesis eq. 4.4 and 4.7-4.9) against Pinocchio's rotation
builders, the one-step rows of the position-norm and orientation tasks against their
generic value/Jacobian form, a plain-numpy formula and finite differences, and the
bit-exact reuse rule of T(q) and M11(q)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from usm_qp import Robot
from usm_qp.control.added_mass import BaseInertia
from usm_qp.control.controllers import BaseMatrices
from usm_qp.guidance import GuidanceParams, LineOfSightGuidance, end_references
from usm_qp.guidance.los import desired_rotation
from usm_qp.guidance.path import WaypointPath
from usm_qp.paths import ROBOTS_DIR
from usm_qp.tasks import FrameOrientation, PositionNorm
from usm_qp.tasks.base import FeedbackTask

R_UPRIGHT = pin.utils.rotate("x", np.pi)


def _directions(rng, n=200):
    """Random LOS vectors, and the awkward ones: along each axis, vertical (no heading),
    tiny, and with components of very different sizes."""
    special = [np.eye(3)[i] * s for i in range(3) for s in (1.0, -1.0)]
    special += [np.array([0.0, 0.0, 1e-12]), np.array([1e-9, -1e-9, 2.0]),
                np.array([1e6, 1e-6, -3.0]), np.array([-1.0, 1e-17, 0.0])]
    return special + [rng.normal(size=3) * rng.uniform(0.01, 100.0) for _ in range(n)]


def test_desired_rotation_equals_the_product_of_pinocchio_rotations(rng):
    """R_x(pi) R_z(psi) R_y(theta) of eq. 4.4 with pin.utils.rotate, angles from v."""
    for v in _directions(rng):
        v1 = R_UPRIGHT.T @ v
        psi = np.arctan2(v1[1], v1[0])
        theta = np.arctan2(-v1[2], np.hypot(v1[0], v1[1]))
        ref = R_UPRIGHT @ pin.utils.rotate("z", psi) @ pin.utils.rotate("y", theta)
        np.testing.assert_allclose(desired_rotation(v), ref, rtol=0, atol=1e-12)


def _end_references_by_angle_axis(p_b, R_b, v_los, c_f, L_f, L_r):
    """eq. 4.7-4.9 with Pinocchio's AngleAxis, as the thesis writes them."""
    e1 = np.array([1.0, 0.0, 0.0])
    v = R_b.T @ v_los
    k = np.cross(e1, v)
    w_f, w_r = L_f * e1, -L_r * e1
    if np.linalg.norm(k) > 1e-9 * max(np.linalg.norm(v), 1.0):
        gamma = np.arctan2(np.linalg.norm(k), e1 @ v)
        k_bar = k / np.linalg.norm(k)
        w_f = pin.AngleAxis(c_f * gamma, k_bar).matrix() @ w_f
        w_r = pin.AngleAxis(-c_f * gamma, k_bar).matrix() @ w_r
    return p_b + R_b @ w_f, p_b + R_b @ w_r


@pytest.mark.parametrize("curve_factor", [0.0, 0.3, 0.5, 1.0])
def test_end_references_equal_the_angle_axis_rotations(rng, curve_factor):
    """Random base poses and LOS vectors, including the LOS along, against and
    perpendicular to the body axis (gamma = 0, pi, pi/2)."""
    for v in _directions(rng, 100):
        p_b, R_b = rng.normal(size=3) * 10, pin.Quaternion(*rng.normal(size=4)).normalized()
        R_b = R_b.matrix()
        L_f, L_r = rng.uniform(0.2, 3.0, 2)
        for v_los in (v, R_b @ v):  # world vectors; the second is v in the base frame
            got = end_references(p_b, R_b, v_los, curve_factor, L_f, L_r)
            ref = _end_references_by_angle_axis(p_b, R_b, v_los, curve_factor, L_f, L_r)
            for a, b in zip(got, ref, strict=True):
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
            # the ends keep their distances to the base (rotations of L e_1)
            assert np.linalg.norm(got[0] - p_b) == pytest.approx(L_f, abs=1e-12)
            assert np.linalg.norm(got[1] - p_b) == pytest.approx(L_r, abs=1e-12)


def test_guidance_update_equals_eq_4_1_to_4_6_in_numpy(rng):
    """V_r, R_d, v_LOS and |d| of a tick against the equations written out here."""
    path = WaypointPath(np.array([[0.0, 0, 0], [10, 0, 0], [10, 10, 3], [0, 12, -2]]))
    params = GuidanceParams(lookahead=2.5, surge_speed=0.7, attitude_gain=0.8,
                            switch_distance=1.0)
    guidance = LineOfSightGuidance(path, params)
    for _ in range(100):
        p = rng.uniform(-2, 12, 3)
        R = pin.Quaternion(*rng.normal(size=4)).normalized().matrix()
        g = guidance.update(p, R)
        a, n, _ = path.segment(g.segment)
        d = (a - p) - ((a - p) @ n) * n
        v = d + params.lookahead * n
        v1 = R_UPRIGHT.T @ v
        R_d = (R_UPRIGHT @ pin.utils.rotate("z", np.arctan2(v1[1], v1[0]))
               @ pin.utils.rotate("y", np.arctan2(-v1[2], np.hypot(v1[0], v1[1]))))
        np.testing.assert_allclose(g.v_los, v, rtol=0, atol=1e-12)
        np.testing.assert_allclose(g.R_desired, R_d, rtol=0, atol=1e-12)
        np.testing.assert_allclose(g.V_ref, np.r_[params.surge_speed, 0, 0,
                                                  params.attitude_gain * pin.log3(R.T @ R_d)],
                                   rtol=0, atol=1e-12)
        assert g.cross_track == pytest.approx(np.linalg.norm(d), abs=1e-12)


@pytest.fixture(params=["eely.xml", "usm7.xml"], scope="module")
def any_robot(request) -> Robot:
    return Robot.from_mjcf(ROBOTS_DIR / request.param)


def _assert_rows_equal(fast, generic):
    assert fast.kind is generic.kind and fast.name == generic.name
    np.testing.assert_allclose(fast.J, generic.J, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.lower, generic.lower, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.upper, generic.upper, rtol=0, atol=1e-12)


def _fd_rate(robot, task, q, zeta, h=1e-7):
    """d sigma / dt along zeta by central differences on the configuration manifold."""
    plus, minus = (task.value(robot.state(robot.integrate(q, zeta, s))) for s in (h, -h))
    return (plus - minus) / (2 * h)


def test_position_norm_rows_in_one_step_equal_the_generic_rows(any_robot, rng):
    """Against FeedbackTask.rows (value, jacobian, error), the plain formula of eq.
    4.16-4.18 and finite differences; desired 0 and > 0, per-row gain and rate, and the
    frame sitting on the point (J = 0)."""
    robot = any_robot
    for k in range(30):
        q = robot.random_configuration(rng)
        state = robot.state(q)
        p_e = state.position("end_effector")
        point = p_e.copy() if k == 0 else rng.normal(size=3) * 3
        task = PositionNorm(robot, "end_effector", point, desired=float(k % 3) * 0.4,
                            gain=rng.uniform(0.1, 2.0), rate=rng.normal())
        fast = task.rows(state)
        _assert_rows_equal(fast, FeedbackTask.rows(task, state))
        offset = p_e - point
        sigma = np.linalg.norm(offset)
        J_pos = robot.jacobian(q, "end_effector", "world")[:3]
        J_ref = np.zeros((1, robot.nv)) if sigma < 1e-9 else (offset / sigma) @ J_pos
        np.testing.assert_allclose(fast.J, J_ref.reshape(1, -1), rtol=0, atol=1e-12)
        v = task.rate + task.gain * (task.desired - sigma)
        np.testing.assert_allclose(fast.lower, v, rtol=0, atol=1e-12)
        if k:
            zeta = rng.normal(size=robot.nv)
            np.testing.assert_allclose(fast.J @ zeta, _fd_rate(robot, task, q, zeta),
                                       rtol=1e-5, atol=1e-6)


def test_frame_orientation_rows_in_one_step_equal_the_generic_rows(any_robot, rng):
    """Against FeedbackTask.rows and finite differences of log3(R_d^T R); targets near
    the frame (small error) and far from it (close to pi)."""
    robot = any_robot
    for k in range(30):
        q = robot.random_configuration(rng)
        state = robot.state(q)
        R = state.rotation("base")
        target = (R @ pin.exp3(rng.normal(size=3) * 1e-3) if k % 2 else
                  pin.Quaternion(*rng.normal(size=4)).normalized().matrix())
        task = FrameOrientation(robot, "base", target, gain=rng.uniform(0.1, 2.0),
                                rate=rng.normal(size=3))
        fast = task.rows(state)
        _assert_rows_equal(fast, FeedbackTask.rows(task, state))
        np.testing.assert_allclose(fast.lower, task.rate - task.gain * pin.log3(target.T @ R),
                                   rtol=0, atol=1e-12)
        zeta = rng.normal(size=robot.nv)
        np.testing.assert_allclose(fast.J @ zeta, _fd_rate(robot, task, q, zeta),
                                   rtol=1e-5, atol=1e-6)


def test_base_matrices_with_zero_tolerance_recompute_on_any_joint_change(robot, rng):
    """reuse_tol 0 compares the joints' bytes: a one-ulp joint change recomputes, an
    equal copy (or a moved base) reuses, and every answer equals a fresh computation."""
    matrices, inertia = BaseMatrices(robot), BaseInertia(robot)
    q = robot.random_configuration(rng)
    sequence = [q, q.copy()]
    nudged = q.copy()
    nudged[7 + robot.n_joints // 2] = np.nextafter(nudged[7 + robot.n_joints // 2], np.inf)
    moved_base = nudged.copy()
    moved_base[:3] += 1.0
    sequence += [nudged, moved_base, q, robot.random_configuration(rng)]
    previous = None
    for k, x in enumerate(sequence):
        reused = matrices.fresh(x)
        assert reused == (k in (1, 3)), k
        T, M11 = matrices.at(x, robot.state(x))
        if reused:
            assert T is previous[0] and M11 is previous[1]
        np.testing.assert_allclose(T, robot.thruster_matrix(x), rtol=0, atol=1e-12)
        np.testing.assert_allclose(M11, inertia.matrix(x), rtol=0, atol=1e-12)
        previous = (T, M11)
    assert not BaseMatrices(robot).fresh(q)  # nothing computed yet


def test_one_dimensional_null_space_qp_in_closed_form_equals_the_back_end(robot, rng):
    """The least-effort exact allocation with one free direction (7 thrusters, rank 6)
    against the same QP given to daqp and to another back-end (proxqp): the same answer
    where the bounds allow an exact solution, and None exactly where the back-ends find
    the QP infeasible; demands near the bounds make both outcomes frequent."""
    from usm_qp.control.saturated_qp import Factors, exact_allocation, solve_qp

    outcomes = {"solved": 0, "infeasible": 0}
    for _ in range(60):
        q = robot.random_configuration(rng)
        T = robot.thruster_matrix(q)
        f = Factors(T)
        U, s, Vt = np.linalg.svd(T, full_matrices=True)
        assert T.shape[1] - int(np.sum(s > 1e-9 * s[0])) == 1
        for scale in (None, None, 20.0, 60.0):
            lb, ub = -rng.uniform(5, 40, T.shape[1]), rng.uniform(5, 40, T.shape[1])
            # in T's range: from a thrust within the bounds (an exact solution exists) or
            # from a large random thrust (often none within the bounds)
            u_from = rng.uniform(lb, ub) if scale is None else rng.uniform(-scale, scale, 7)
            tau = T @ u_from
            u, used_qp = exact_allocation(f, tau, lb, ub, "daqp")
            u0 = np.linalg.pinv(T) @ tau
            if np.all(u0 >= lb) and np.all(u0 <= ub):
                continue  # no QP needed: not the path under test
            N = Vt[-1:].T
            G, h = np.vstack((N, -N)), np.concatenate((ub - u0, u0 - lb))
            refs = []
            for solver in ("daqp", "proxqp"):
                try:
                    refs.append(u0 + N @ solve_qp(np.eye(1), np.zeros(1), G=G, h=h,
                                                  solver=solver))
                except RuntimeError:
                    refs.append(None)
            feasible = [r is not None and np.all(r >= lb - 1e-7) and np.all(r <= ub + 1e-7)
                        for r in refs]
            assert used_qp
            if u is None:
                outcomes["infeasible"] += 1
                assert not any(feasible)
            else:
                outcomes["solved"] += 1
                assert all(feasible)
                for r in refs:
                    np.testing.assert_allclose(u, np.clip(r, lb, ub), rtol=0, atol=1e-6)
                np.testing.assert_allclose(T @ u, tau, rtol=0, atol=1e-8)
    assert outcomes["solved"] > 10 and outcomes["infeasible"] > 10, outcomes
