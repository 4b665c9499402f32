"""Task Jacobians against finite differences on the manifold, and task input checks."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from usm_qp import FrameNotFound, Stack, TaskError
from usm_qp.tasks import (
    BaseVelocityLimits,
    FrameOrientation,
    FramePose,
    FramePosition,
    JointLimits,
    JointPosture,
    JointsOnly,
    JointVelocityLimits,
    LinearInequality,
    LinearTask,
    PositionNorm,
    TaskKind,
    TaskRows,
)

FRAMES = ["end_effector", "rear", "base", "cap_b", "thruster_3"]


def _random_rotation(rng) -> np.ndarray:
    return pin.exp3(rng.normal(size=3))


def _tasks(robot, rng, frame):
    R_d = _random_rotation(rng)
    T_d = pin.SE3(_random_rotation(rng), rng.normal(size=3))
    return [
        FramePosition(robot, frame, rng.normal(size=3)),
        FrameOrientation(robot, frame, R_d),
        FramePose(robot, frame, T_d),
        PositionNorm(robot, frame, rng.normal(size=3) * 2, desired=0.5),
        JointsOnly(FramePosition(robot, frame, rng.normal(size=3))),
        JointPosture(robot, rng.uniform(-0.5, 0.5, robot.n_joints)),
        JointLimits(robot),
    ]


@pytest.mark.parametrize("frame", FRAMES)
def test_task_jacobians_match_finite_differences(robot, frame):
    """sigma(q (+) zeta h) - sigma(q (-) zeta h) = 2 h J zeta, to O(h^2)."""
    rng = np.random.default_rng(FRAMES.index(frame))  # str hash is salted per process
    for _ in range(3):
        q = robot.random_configuration(rng, margin=0.1)
        state = robot.state(q)
        for task in _tasks(robot, rng, frame):
            zeta = rng.normal(size=robot.nv)
            if isinstance(task, JointsOnly):
                zeta[:6] = 0.0  # the wrapped task's sigma moves with the base too
            h = 1e-6
            plus = robot.state(pin.integrate(robot.model, q, zeta * h))
            minus = robot.state(pin.integrate(robot.model, q, -zeta * h))
            fd = (task.value(plus) - task.value(minus)) / (2 * h)
            J = task.rows(state).J
            np.testing.assert_allclose(J @ zeta, fd, atol=1e-6, err_msg=task.name)


def test_joints_only_zeroes_base_columns(robot, rng):
    state = robot.state(robot.random_configuration(rng))
    inner = FramePosition(robot, "end_effector", [1.0, 2.0, 3.0])
    rows, wrapped = inner.rows(state), JointsOnly(inner).rows(state)
    assert np.all(wrapped.J[:, :6] == 0.0)
    np.testing.assert_array_equal(wrapped.J[:, 6:], rows.J[:, 6:])
    np.testing.assert_array_equal(wrapped.lower, rows.lower)
    assert wrapped.name == "frameposition[end_effector][joints]"


def test_equality_rows_are_clik(robot, rng):
    """Eq. 3.4: target = sigma_dot_d + K (sigma_d - sigma)."""
    state = robot.state(robot.random_configuration(rng))
    p_d, rate = np.array([1.0, -2.0, 0.5]), np.array([0.1, 0.0, -0.2])
    task = FramePosition(robot, "end_effector", p_d, gain=[0.5, 1.0, 2.0], rate=rate)
    rows = task.rows(state)
    expected = rate + np.array([0.5, 1.0, 2.0]) * (p_d - state.position("end_effector"))
    np.testing.assert_allclose(rows.lower, expected)
    np.testing.assert_array_equal(rows.lower, rows.upper)
    assert rows.kind is TaskKind.EQUALITY


def test_orientation_task_is_zero_at_target(robot, rng):
    state = robot.state(robot.random_configuration(rng))
    task = FrameOrientation(robot, "base", state.rotation("base"))
    np.testing.assert_allclose(task.rows(state).lower, 0.0, atol=1e-12)
    pose = FramePose(robot, "end_effector", state.se3("end_effector"))
    np.testing.assert_allclose(pose.rows(state).lower, 0.0, atol=1e-12)


def test_position_norm_directional_and_keep_distance(robot, rng):
    state = robot.state(robot.random_configuration(rng))
    p = state.position("cap_e")
    point = p + np.array([0.3, 0.0, 0.4])  # 0.5 m away
    directional = PositionNorm(robot, "cap_e", point, desired=0.0, gain=2.0)
    keep = PositionNorm(robot, "cap_e", point, desired=1.0, gain=2.0)
    np.testing.assert_allclose(directional.value(state), [0.5])
    np.testing.assert_allclose(directional.rows(state).lower, [-1.0])  # approach
    np.testing.assert_allclose(keep.rows(state).lower, [1.0])  # push away
    on_point = PositionNorm(robot, "cap_e", p)
    assert np.all(on_point.rows(state).J == 0.0)


def test_set_and_velocity_limits(robot, rng):
    q = robot.random_configuration(rng)
    state = robot.state(q)
    rows = JointLimits(robot, gain=2.0).rows(state)
    np.testing.assert_allclose(rows.lower, 2.0 * (robot.joint_lower - q[7:]))
    np.testing.assert_allclose(rows.upper, 2.0 * (robot.joint_upper - q[7:]))
    assert rows.kind is TaskKind.SET
    jv = JointVelocityLimits(robot, 0.5).rows(state)
    np.testing.assert_array_equal(jv.upper, 0.5)
    assert np.all(jv.J[:, :6] == 0)
    bv = BaseVelocityLimits(robot, linear=1.0, angular=[0.1, 0.2, 0.3]).rows(state)
    np.testing.assert_array_equal(bv.upper, [1, 1, 1, 0.1, 0.2, 0.3])
    assert np.all(bv.J[:, 6:] == 0)


def test_linear_tasks_need_no_state():
    J, v = np.arange(28.0).reshape(2, 14), np.array([1.0, 2.0])
    rows = LinearTask(J, v, name="raw").rows(None)
    np.testing.assert_array_equal(rows.J, J)
    np.testing.assert_array_equal(rows.upper, v)
    ineq = LinearInequality(J, [1.0, np.inf]).rows(None)
    assert np.all(ineq.lower == -np.inf)
    assert ineq.kind is TaskKind.INEQUALITY


def test_zero_row_task_rows_are_legal():
    rows = TaskRows.empty("inactive", 14, TaskKind.EQUALITY)
    assert rows.J.shape == (0, 14) and rows.dim == 0 and rows.nv == 14
    assert LinearTask(np.zeros((0, 14)), np.zeros(0)).rows(None).J.shape == (0, 14)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda r: LinearTask(np.ones((2, 14)), np.ones(3)), "shape"),
        (lambda r: LinearTask(np.ones(14), np.ones(1)), "2-D"),
        (lambda r: LinearTask(np.full((1, 14), np.nan), [0.0]), "NaN"),
        (lambda r: LinearTask(np.ones((1, 14)), [np.inf]), "NaN or inf"),
        (lambda r: LinearInequality(np.ones((2, 14)), [1.0]), "shape"),
        (lambda r: LinearInequality(np.ones((1, 14)), [np.nan]), "NaN"),
        (lambda r: LinearInequality(np.ones((1, 14)), [-np.inf]), "-inf"),
        (lambda r: LinearInequality([[np.inf] * 14], [1.0]), "NaN or inf"),
        (lambda r: FramePosition(r, "end_effector", [1.0, 2.0]), "shape"),
        (lambda r: FramePosition(r, "end_effector", [np.nan, 0, 0]), "NaN"),
        (lambda r: FramePosition(r, "end_effector", [0, 0, 0], gain=-1.0), "gain"),
        (lambda r: FramePosition(r, "end_effector", [0, 0, 0], gain=[1.0, 2.0]), "gain"),
        (lambda r: FramePosition(r, "end_effector", [0, 0, 0], gain=np.inf), "gain"),
        (lambda r: FrameOrientation(r, "base", np.ones((3, 3))), "rotation"),
        (lambda r: FramePose(r, "base", np.eye(3)), "4x4"),
        (lambda r: PositionNorm(r, "cap_e", [0, 0, 0], desired=-1.0), ">= 0"),
        (lambda r: JointPosture(r, np.zeros(3)), "shape"),
        (lambda r: JointLimits(r, gain=0.0), "positive gain"),
        (lambda r: JointVelocityLimits(r, -1.0), ">= 0"),
    ],
)
def test_bad_input_names_the_task(robot, make, match):
    with pytest.raises(TaskError, match=match):
        make(robot)


def test_unknown_frame_is_frame_not_found(robot):
    with pytest.raises(FrameNotFound, match="valid frames"):
        FramePosition(robot, "nose", [0, 0, 0])
    with pytest.raises(FrameNotFound):
        PositionNorm(robot, "tail", [0, 0, 0])


def test_state_tasks_without_state_raise(robot):
    with pytest.raises(TaskError, match="needs a KinematicState"):
        Stack([FramePosition(robot, "end_effector", [0, 0, 0])]).evaluate(None)
