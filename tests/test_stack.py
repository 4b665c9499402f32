"""Stack: levels, stacked rows, nv inference, bad stacks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from usm_qp import TaskError
from usm_qp.stack import Stack
from usm_qp.tasks import FramePosition, JointPosture, LinearInequality, LinearTask


@settings(max_examples=25, deadline=None, derandomize=True)
@given(dims=st.lists(st.lists(st.integers(0, 5), min_size=1, max_size=3), min_size=1,
                     max_size=4), nv=st.integers(1, 16))
def test_evaluate_stacks_rows_per_level(dims, nv):
    rng = np.random.default_rng(sum(map(sum, dims)) + nv)
    levels, count = [], 0
    for level in dims:
        tasks = []
        for m in level:
            count += 1
            if count % 2:
                tasks.append(LinearTask(rng.normal(size=(m, nv)), rng.normal(size=m), f"t{count}"))
            else:
                tasks.append(LinearInequality(rng.normal(size=(m, nv)), np.ones(m), f"t{count}"))
        levels.append(tasks)
    rows = Stack(levels).evaluate(None)
    assert len(rows) == len(dims)
    for level, lv in zip(levels, rows, strict=True):
        assert lv.J.shape == (sum(t.rows(None).dim for t in level), nv)
        for t in level:
            part = lv.slices[t.name]
            np.testing.assert_array_equal(lv.J[part], t.rows(None).J)
            assert np.all(lv.equality[part] == isinstance(t, LinearTask))


def test_state_stack_uses_robot_nv(robot, rng):
    state = robot.state(robot.random_configuration(rng))
    stack = Stack([FramePosition(robot, "end_effector", [1, 0, 0]), JointPosture(robot)])
    levels = stack.evaluate(state)
    assert [lv.J.shape for lv in levels] == [(3, 14), (8, 14)]
    assert stack.level_names() == ["frameposition[end_effector]", "posture"]


def test_violation_and_residual():
    stack = Stack([[LinearTask(np.eye(2), [1.0, 2.0], "eq"),
                    LinearInequality(np.eye(2), [0.5, 5.0], "ineq")]])
    (lv,) = stack.evaluate(None)
    np.testing.assert_allclose(lv.violation(np.array([1.0, 1.0])), [0.0, 1.0, 0.5, 0.0])
    assert lv.residual(np.array([1.0, 2.0])) == pytest.approx(0.5)


def test_bad_stacks():
    with pytest.raises(TaskError, match="at least one level"):
        Stack([])
    with pytest.raises(TaskError, match="empty"):
        Stack([[]])
    with pytest.raises(TaskError, match="not a Task"):
        Stack([np.eye(3)])
    t = LinearTask(np.eye(3), np.zeros(3), "same")
    with pytest.raises(TaskError, match="two tasks are named"):
        Stack([t, LinearTask(np.eye(3), np.zeros(3), "same")])
    mixed = Stack([t, LinearTask(np.eye(4), np.zeros(4), "wide")])
    with pytest.raises(TaskError, match="different widths"):
        mixed.evaluate(None)
    with pytest.raises(TaskError, match="columns"):
        mixed.evaluate(None, nv=3)
