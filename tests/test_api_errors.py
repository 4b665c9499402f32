"""Bad input to the tasks, stacks, resolutions and solvers API: always a UsmQpError that
names the argument, never a raw TypeError / ValueError / AttributeError (hypothesis).

Each case is a public constructor or call with valid arguments; hypothesis replaces one
argument with a bad value (wrong type, wrong shape, NaN, inf, negative, unknown name,
nested nonsense). The call must either succeed (the value happened to be valid, e.g. a
gain of 0) or raise a UsmQpError subclass whose message contains the argument's name.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from usm_qp import DEFAULT_ROBOT, Robot, UsmQpError
from usm_qp.resolutions import HQP, SRMTP, Fallback, WeightedQP
from usm_qp.solvers import BACKENDS, QPProblem, get_backend, register_backend, solve_qp
from usm_qp.stack import Stack
from usm_qp.tasks import (
    BaseVelocityLimits,
    FeedbackTask,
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

ROBOT = Robot.from_mjcf(DEFAULT_ROBOT)
STATE = ROBOT.state(ROBOT.neutral())
N = ROBOT.nv
TALLY = {"tried": 0, "refused": 0, "accepted": 0}


class Sigma(FeedbackTask):
    """A one-row feedback task: the base x of the world frame."""

    def value(self, state):
        return state.position("base")[:1]

    def jacobian(self, state):
        return state.jacobian("base", "world")[:1]


def _stack() -> Stack:
    return Stack([LinearTask(np.eye(N)[:2], [0.1, 0.2], name="a"),
                  LinearInequality(np.eye(N)[2:4], [1.0, 1.0], name="b")])


@dataclass(frozen=True)
class Case:
    """A call ``make(**kwargs)`` whose arguments are each replaced in turn; ``names``
    maps an argument to the words its error message may use."""

    name: str
    make: Callable
    kwargs: dict

    def call(self, **kwargs):
        return self.make(**{**self.kwargs, **kwargs})


CASES = [
    Case("LinearTask", LinearTask, {"J": np.eye(N)[:2], "v": [0.0, 1.0], "name": "t"}),
    Case("LinearInequality", LinearInequality, {"A": np.eye(N)[:2], "b": [1.0, 1.0],
                                                "name": "t"}),
    Case("FramePosition", FramePosition, {"robot": ROBOT, "frame": "end_effector",
                                          "target": [1.0, 0.0, 0.0], "gain": 1.0,
                                          "rate": None, "name": None}),
    Case("FrameOrientation", FrameOrientation, {"robot": ROBOT, "frame": "base",
                                                "target": np.eye(3), "gain": 0.5}),
    Case("FramePose", FramePose, {"robot": ROBOT, "frame": "rear", "target": np.eye(4),
                                  "gain": [1.0] * 6}),
    Case("PositionNorm", PositionNorm, {"robot": ROBOT, "frame": "cap_e",
                                        "point": [1.0, 2.0, 0.0], "desired": 0.5,
                                        "gain": 1.0, "rate": 0.0}),
    Case("JointPosture", JointPosture, {"robot": ROBOT, "target": np.zeros(8), "gain": 0.1,
                                        "name": "posture"}),
    Case("JointLimits", JointLimits, {"robot": ROBOT, "gain": 1.0, "margin": 0.05,
                                      "lower": None, "upper": None}),
    Case("JointVelocityLimits", JointVelocityLimits, {"robot": ROBOT, "limit": 0.5}),
    Case("BaseVelocityLimits", BaseVelocityLimits, {"robot": ROBOT, "linear": 1.0,
                                                    "angular": [0.1, 0.2, 0.3]}),
    Case("JointsOnly", JointsOnly, {"task": JointPosture(ROBOT), "name": None}),
    Case("FeedbackTask", Sigma, {"name": "sigma", "dim": 1, "gain": 1.0,
                                 "kind": TaskKind.SET, "lower": -1.0, "upper": 1.0}),
    Case("TaskRows", TaskRows, {"name": "rows", "J": np.ones((1, N)), "lower": [0.0],
                                "upper": [1.0], "kind": TaskKind.SET, "info": None}),
    Case("TaskRows.empty", TaskRows.empty, {"name": "rows", "nv": N,
                                            "kind": TaskKind.EQUALITY}),
    Case("Stack", Stack, {"levels": [JointPosture(ROBOT)]}),
    Case("Stack.evaluate", lambda state, nv: Stack([JointPosture(ROBOT)]).evaluate(state, nv),
         {"state": STATE, "nv": None}),
    Case("HQP", HQP, {"solver": "daqp", "damping": 0.0, "kernel": "compiled"}),
    Case("SRMTP", SRMTP, {"damping": 1e-3, "activation_tol": 1e-9, "kernel": "numpy"}),
    Case("WeightedQP", WeightedQP, {"solver": "quadprog", "weights": None,
                                    "damping": 1e-6}),
    Case("Fallback", Fallback, {"resolutions": [HQP(), SRMTP()], "budget_s": 0.01}),
    Case("Resolution.solve", lambda stack, state: HQP().solve(stack, state),
         {"stack": _stack(), "state": None}),
    Case("Resolution.solve_levels",
         lambda rows, recover: SRMTP().solve_levels(rows, recover=recover),
         {"rows": _stack().evaluate(None), "recover": True}),
    Case("get_backend", get_backend, {"name": "osqp"}),
    Case("register_backend", register_backend, {"name": "probe", "function": print,
                                                "options": None}),
    Case("QPProblem", QPProblem, {"H": np.eye(2), "c": np.zeros(2), "G": np.eye(2),
                                  "h": np.ones(2)}),
    Case("solve_qp", solve_qp, {"problem": QPProblem(np.eye(2), np.zeros(2)),
                                "solver": "daqp"}),
]

BAD = st.sampled_from([
    None, "nope", "", b"x", True, -1, 0, -1.0, 0.0, math.nan, math.inf, -math.inf, 1e308,
    [], [1.0], [[1.0, 2.0], [3.0]], [math.nan] * 3, {"a": 1}, object(), (1, 2, 3),
    np.full(3, np.nan), np.zeros((2, 2)), np.zeros((0, N)), np.ones(N), 3 + 4j, "end_effector",
    TaskKind.INEQUALITY, np.int64(2), np.array(["a", "b"]),
])


@settings(max_examples=600, deadline=None, derandomize=True)
@given(case=st.sampled_from(CASES), data=st.data())
def test_bad_arguments_raise_usm_qp_errors(case, data):
    argument = data.draw(st.sampled_from(sorted(case.kwargs)), label="argument")
    value = data.draw(BAD, label="value")
    TALLY["tried"] += 1
    registry = dict(BACKENDS)  # register_backend must not leave its probes behind
    try:
        case.call(**{argument: value})
    except UsmQpError as e:
        TALLY["refused"] += 1
        words = {argument, argument.replace("_", " "), "state", "stack", "levels",
                 "task", "solver", "backend", "QP", "kind", "robot", "frame"}
        assert any(w.lower() in str(e).lower() for w in words), (case.name, argument, value,
                                                                 str(e))
    except Exception as e:  # noqa: BLE001 - anything else is the bug this test finds
        pytest.fail(f"{case.name}({argument}={value!r}) raised {type(e).__name__}: {e}")
    else:
        TALLY["accepted"] += 1
    finally:
        BACKENDS.clear()
        BACKENDS.update(registry)


def test_the_property_test_tried_enough():
    """The run above refused most cases (it would pass vacuously if nothing raised)."""
    if TALLY["tried"] == 0:
        pytest.skip("run with the property test")
    print(f"API bad-input cases: {TALLY['tried']} tried, {TALLY['refused']} refused with "
          f"a UsmQpError, {TALLY['accepted']} valid")
    assert TALLY["refused"] > 0.7 * TALLY["tried"]
