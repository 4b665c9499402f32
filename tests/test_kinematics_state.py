"""KinematicState.update / robot.state(q, out=...) equals a fresh state, bitwise."""

from __future__ import annotations

import numpy as np
import pytest

from usm_qp import DEFAULT_ROBOT, Robot


def _snapshot(state) -> dict[str, np.ndarray]:
    """Every frame's placement and both Jacobians, the joint Jacobians and T(q)."""
    out = {"q": state.q.copy(), "data.J": np.array(state.data.J), "T": state.thruster_matrix()}
    for name in state.robot.frame_names:
        out[f"{name}:M"] = state.placement(name)
        out[f"{name}:Jl"] = state.jacobian(name, "local")
        out[f"{name}:Jw"] = state.jacobian(name, "world")
    return out


def _assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_updated_state_equals_fresh_state(robot, rng):
    state = robot.state(robot.neutral())
    for _ in range(20):
        q = robot.random_configuration(rng)
        state.frame_jacobian(robot.frame_id("end_effector"), "world")  # fill the cache
        updated = robot.state(q, out=state)
        assert updated is state
        _assert_same(_snapshot(updated), _snapshot(robot.state(q)))


def test_update_returns_self_and_clears_the_cache(robot, rng):
    state = robot.state(robot.neutral())
    fid = robot.frame_id("end_effector")
    before = state.frame_jacobian(fid, "world")
    q = robot.random_configuration(rng)
    assert state.update(q) is state
    after = state.frame_jacobian(fid, "world")
    assert after is not before
    np.testing.assert_array_equal(after, robot.state(q).frame_jacobian(fid, "world"))


def test_arrays_returned_before_an_update_stay_valid(robot, rng):
    q0, q1 = robot.random_configuration(rng), robot.random_configuration(rng)
    state = robot.state(q0)
    old = _snapshot(state)
    old_q = state.q
    state.update(q1)
    _assert_same(old, _snapshot(robot.state(q0)))  # unchanged by the update
    np.testing.assert_array_equal(old_q, q0)
    np.testing.assert_array_equal(state.q, q1)


def test_update_keeps_q_read_only_and_copied(robot, rng):
    q = robot.random_configuration(rng)
    state = robot.state(robot.neutral()).update(q)
    assert not state.q.flags.writeable
    q[7] += 0.1  # the caller's array is not the state's
    assert state.q[7] != q[7]
    with pytest.raises(ValueError):
        state.q[7] = 0.0


def test_update_rejects_bad_configurations_and_keeps_the_state(robot, rng):
    q = robot.random_configuration(rng)
    state = robot.state(q)
    before = _snapshot(state)
    bad = q.copy()
    bad[8] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        state.update(bad)
    with pytest.raises(ValueError, match="shape"):
        state.update(q[:-1])
    _assert_same(before, _snapshot(state))


def test_out_of_another_robot_is_rejected(robot):
    other = Robot.from_mjcf(DEFAULT_ROBOT)
    with pytest.raises(ValueError, match="another robot"):
        robot.state(robot.neutral(), out=other.state(other.neutral()))


def test_joint_jacobians_stay_live_in_the_state_and_its_copies(robot, rng):
    """``joint_jacobians`` is a read-only view of the state's own ``data.J``: it follows
    updates, and a deep copy or a pickled state views its own data, not the original's."""
    import copy
    import pickle

    state = robot.state(robot.neutral())
    copies = [copy.deepcopy(state), pickle.loads(pickle.dumps(state))]
    for _ in range(3):
        q = robot.random_configuration(rng)
        for s in [state, *copies]:
            s.update(q)
            np.testing.assert_array_equal(s.joint_jacobians, robot.state(q).data.J)
        q_other = robot.random_configuration(rng)
        copies[0].update(q_other)  # the copy moves, the original does not follow
        np.testing.assert_array_equal(state.joint_jacobians, robot.state(q).data.J)
    with pytest.raises(ValueError):
        state.joint_jacobians[0, 0] = 1.0


def _twist_matrix(v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The 4x4 matrix of the body twist [v; w] (se(3))."""
    X = np.zeros((4, 4))
    X[:3, :3] = [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]]
    X[:3, 3] = v
    return X


def test_integrate_moves_the_base_along_its_body_twist(robot, rng):
    """robot.integrate(q, zeta, dt): base placement M exp(dt [v; w]^) (thesis eq. 2.4: zeta
    is the body-frame twist), joints q + dt qdot; checked with scipy's matrix exponential."""
    from scipy.linalg import expm

    for _ in range(10):
        q = robot.random_configuration(rng, margin=0.3)
        zeta = rng.normal(size=robot.nv)
        dt = float(rng.uniform(0.01, 0.5))
        q1 = robot.integrate(q, zeta, dt)
        base = robot.state(q).data.oMi[1].homogeneous
        expected = base @ expm(dt * _twist_matrix(zeta[:3], zeta[3:6]))
        np.testing.assert_allclose(robot.state(q1).data.oMi[1].homogeneous, expected,
                                   atol=1e-12)
        np.testing.assert_allclose(q1[7:], q[7:] + dt * zeta[6:], atol=1e-15)
        assert np.linalg.norm(q1[3:7]) == pytest.approx(1.0, abs=1e-12)


def test_integrate_matches_the_velocity_of_every_frame(robot, rng):
    """For a small dt, the frames move by J(q) zeta dt (first order)."""
    q = robot.random_configuration(rng, margin=0.3)
    zeta = rng.normal(size=robot.nv)
    dt = 1e-6
    p0, p1 = robot.state(q), robot.state(robot.integrate(q, zeta, dt))
    for name in robot.frame_names:
        moved = (p1.position(name) - p0.position(name)) / dt
        np.testing.assert_allclose(moved, p0.jacobian(name, "world")[:3] @ zeta, atol=1e-5)


@pytest.mark.parametrize("q_bad, zeta_bad, dt, match", [
    (True, False, 0.1, "configuration has shape"),
    (False, True, 0.1, "velocity zeta has shape"),
    (False, False, float("nan"), "dt must be a finite number"),
    (False, False, "0.1", "dt must be a finite number"),
])
def test_integrate_refuses_bad_input(robot, q_bad, zeta_bad, dt, match):
    from usm_qp.errors import StateError

    q = robot.neutral()[:-1] if q_bad else robot.neutral()
    zeta = np.zeros(robot.nv + 1) if zeta_bad else np.zeros(robot.nv)
    with pytest.raises(StateError, match=match):
        robot.integrate(q, zeta, dt)
