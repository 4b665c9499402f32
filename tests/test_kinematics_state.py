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
