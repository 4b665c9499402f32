"""Bad input to the kinematics, tasks, stack, resolutions and solvers API (hypothesis).

Each case is a public constructor or call with valid arguments; hypothesis replaces one
argument at a time with a bad value (wrong type, wrong shape, NaN/inf, unknown name,
out of range) or a valid one (tests/api_fuzz.py). A bad value must raise the
UsmQpError subclass of the table below with a message naming the argument; a valid one
must be accepted, so the test fails both ways.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from api_fuzz import (
    Arg,
    Case,
    Fresh,
    choice,
    fixed,
    instance,
    integer,
    matrix,
    name,
    number,
    property_test,
    vector,
)
from hypothesis import strategies as st

from usm_qp import DEFAULT_ROBOT, ROBOTS_DIR, Robot
from usm_qp.errors import (
    FrameNotFound,
    ModelError,
    ParameterError,
    ResolutionError,
    SolverNotFound,
    StateError,
    TaskError,
)
from usm_qp.resolutions import HQP, SRMTP, Fallback, WeightedQP
from usm_qp.solvers import (
    BACKENDS,
    QPProblem,
    available_solvers,
    check_options,
    get_backend,
    register_backend,
    solve_qp,
)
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
    check_gain,
)

ROBOT = Robot.from_mjcf(DEFAULT_ROBOT)
OTHER = Robot.from_mjcf(ROBOTS_DIR / "usm7.xml")  # another USM: 7 modules, other sizes
Q0 = ROBOT.neutral()
STATE = ROBOT.state(Q0)
NQ, NV, NJ = ROBOT.nq, ROBOT.nv, ROBOT.n_joints
FRAMES = ROBOT.frame_names + list(ROBOT.roles)
SOLVERS = available_solvers()
OTHER_STATE = OTHER.state(OTHER.neutral())


class Sigma(FeedbackTask):
    """A one-row feedback task: the base x of the world frame."""

    def value(self, state):
        return state.position("base")[:1]

    def jacobian(self, state):
        return state.jacobian("base", "world")[:1]


def _stack() -> Stack:
    return Stack([LinearTask(np.eye(NV)[:2], [0.1, 0.2], name="a"),
                  LinearInequality(np.eye(NV)[2:4], [1.0, 1.0], name="b")])


def _rotations():
    return st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3).map(
        lambda w: pin.exp3(np.array(w)))


CONFIG = Arg(vector(NQ), StateError, "configuration")
VELOCITY = Arg(vector(NV), StateError, "velocity")
FRAME = Arg(choice(FRAMES), FrameNotFound, "frame")
REFERENCE = Arg(choice(["local", "world"]), ParameterError, "reference")
ROBOT_ARG = Arg(instance(ROBOT, extra_bad=[STATE, DEFAULT_ROBOT]), TaskError, "robot")
TASK_NAME = Arg(name(), TaskError, "name")
ROWS_J = np.ones((1, NV))
ROWS_BAD = [None, "nope", {"a": 1}, [[1.0, 2.0], [3.0]], np.zeros((1, 1, 1)), 1 + 2j]
NOT_ROTATION = np.diag([1.0, 1.0, -1.0])  # a reflection
SCREW = np.eye(3) + 0.1  # neither orthogonal nor a rotation

KINEMATICS = [
    Case("Robot.from_mjcf", Robot.from_mjcf, {"path": DEFAULT_ROBOT, "frames": None}, {
        "path": Arg(fixed([None, 1, b"x", ROBOTS_DIR, ROBOTS_DIR / "nope.xml",
                           ROBOTS_DIR / "make_eely.py", ROBOTS_DIR / "scenes/course.xml"],
                          [DEFAULT_ROBOT, str(DEFAULT_ROBOT), ROBOTS_DIR / "usm7.xml"]),
                    ModelError, ("path", "{value}")),
        "frames": Arg(fixed([["base"], "base", 1, {"nope": "base"}, {"base": "no_site"},
                             {"base": 1}, {1: "base"}],
                            [None, {}, {"base": "base"}, {"end_effector": "end_effector"}]),
                      ModelError, "frame")}, examples=12),
    Case("Robot.check_configuration", ROBOT.check_configuration, {"q": Q0}, {"q": CONFIG}),
    Case("Robot.check_velocity", ROBOT.check_velocity, {"zeta": np.zeros(NV)},
         {"zeta": VELOCITY}),
    Case("Robot.integrate", ROBOT.integrate, {"q": Q0, "zeta": np.zeros(NV), "dt": 0.1}, {
        "q": CONFIG, "zeta": VELOCITY,
        "dt": Arg(number(-1.0, 1.0), StateError, "dt")}),
    Case("Robot.state", ROBOT.state, {"q": Q0, "out": None}, {
        "q": CONFIG,
        "out": Arg(instance(ROBOT.state(Q0), optional=True, extra_bad=[OTHER_STATE, ROBOT]),
                   StateError, "out")}),
    Case("Robot.placement", ROBOT.placement, {"q": Q0, "frame": "base"},
         {"q": CONFIG, "frame": FRAME}),
    Case("Robot.jacobian", ROBOT.jacobian, {"q": Q0, "frame": "base", "reference": "local"},
         {"q": CONFIG, "frame": FRAME, "reference": REFERENCE}),
    Case("Robot.thruster_matrix", ROBOT.thruster_matrix, {"q": Q0}, {"q": CONFIG}),
    Case("Robot.frame_id", ROBOT.frame_id, {"frame": "base"}, {"frame": FRAME}),
    Case("Robot.random_configuration", ROBOT.random_configuration,
         {"rng": Fresh(lambda: np.random.default_rng(0)), "margin": 0.0}, {
             "rng": Arg(instance(np.random.default_rng(1), extra_bad=[np.random, 0]),
                        ParameterError, "rng"),
             "margin": Arg(number(0.0, 1.0, ge=0.0, lt=1.13), ParameterError, "margin")}),
    Case("KinematicState", type(STATE), {"robot": ROBOT, "q": Q0}, {
        "robot": Arg(instance(ROBOT, extra_bad=[STATE, DEFAULT_ROBOT]), StateError, "robot"),
        "q": CONFIG}),
    Case("KinematicState.update", lambda q: ROBOT.state(Q0).update(q), {"q": Q0},
         {"q": CONFIG}),
    *(Case(f"KinematicState.{method}", getattr(STATE, method), {"frame": "base"},
           {"frame": FRAME}) for method in ("placement", "position", "rotation", "se3")),
    Case("KinematicState.jacobian", lambda frame, reference: ROBOT.state(Q0).jacobian(
        frame, reference), {"frame": "base", "reference": "world"},
        {"frame": FRAME, "reference": REFERENCE}),
    Case("KinematicState.frame_jacobian", lambda frame_id, reference: ROBOT.state(
        Q0).frame_jacobian(frame_id, reference), {"frame_id": 1, "reference": "world"}, {
        "frame_id": Arg(integer(0, ROBOT.model.nframes - 1, ge=0, lt=ROBOT.model.nframes),
                        FrameNotFound, "frame"),
        "reference": REFERENCE}),
    Case("KinematicState.point_jacobian", STATE.point_jacobian,
         {"frame": "base", "point_world": [1.0, 0.0, 0.0]},
         {"frame": FRAME, "point_world": Arg(vector(3), StateError, "point_world")}),
]

TASKS = [
    Case("LinearTask", LinearTask, {"J": np.eye(NV)[:2], "v": [0.0, 1.0], "name": "t"}, {
        "J": Arg(matrix(2, NV, any_cols=True, extra_bad=[np.zeros((2, 0))]), TaskError, "J"),
        "v": Arg(vector(2), TaskError, "v"), "name": TASK_NAME}),
    Case("LinearInequality", LinearInequality, {"A": np.eye(NV)[:2], "b": [1.0, 1.0],
                                                "name": "t"}, {
        "A": Arg(matrix(2, NV, any_cols=True), TaskError, "A"),
        "b": Arg(vector(2, inf_ok=True), TaskError, "b"), "name": TASK_NAME}),
    Case("FramePosition", FramePosition, {"robot": ROBOT, "frame": "end_effector",
                                          "target": [1.0, 0.0, 0.0], "gain": 1.0,
                                          "rate": None, "name": None}, {
        "robot": ROBOT_ARG, "frame": FRAME, "target": Arg(vector(3), TaskError, "target"),
        "gain": Arg(vector(3, ge=0.0, broadcast=True), TaskError, "gain"),
        "rate": Arg(vector(3, optional=True), TaskError, "rate"),
        "name": Arg(name(optional=True), TaskError, "name")}),
    Case("FramePosition.set_target", lambda target, rate: FramePosition(
        ROBOT, "base", [0.0, 0.0, 0.0]).set_target(target, rate),
        {"target": [1.0, 2.0, 3.0], "rate": None}, {
        "target": Arg(vector(3), TaskError, "target"),
        "rate": Arg(vector(3, optional=True), TaskError, "rate")}),
    Case("FrameOrientation", FrameOrientation, {"robot": ROBOT, "frame": "base",
                                                "target": np.eye(3), "gain": 0.5}, {
        "robot": ROBOT_ARG, "frame": FRAME,
        "target": Arg(matrix(3, 3, good=_rotations(), extra_bad=[NOT_ROTATION, SCREW]),
                      TaskError, "target"),
        "gain": Arg(vector(3, ge=0.0, broadcast=True), TaskError, "gain")}),
    Case("FrameOrientation.set_target", FrameOrientation(ROBOT, "base", np.eye(3)).set_target,
         {"target": np.eye(3)}, {"target": Arg(matrix(3, 3, good=_rotations(), extra_bad=[
             NOT_ROTATION, SCREW]), TaskError, "target")}),
    Case("FramePose", FramePose, {"robot": ROBOT, "frame": "rear", "target": np.eye(4),
                                  "gain": [1.0] * 6}, {
        "robot": ROBOT_ARG, "frame": FRAME,
        "target": Arg(matrix(4, 4, good=st.just(pin.SE3.Identity()), extra_bad=[
            np.diag([1.0, 1.0, -1.0, 1.0]), np.eye(3)]), TaskError, "target"),
        "gain": Arg(vector(6, ge=0.0, broadcast=True), TaskError, "gain")}),
    Case("FramePose.set_target", FramePose(ROBOT, "base", np.eye(4)).set_target,
         {"target": np.eye(4)}, {"target": Arg(matrix(4, 4, good=st.just(np.eye(4))),
                                               TaskError, "target")}),
    Case("PositionNorm", PositionNorm, {"robot": ROBOT, "frame": "cap_e",
                                        "point": [1.0, 2.0, 0.0], "desired": 0.5,
                                        "gain": 1.0, "rate": 0.0}, {
        "robot": ROBOT_ARG, "frame": FRAME, "point": Arg(vector(3), TaskError, "point"),
        "desired": Arg(vector(1, ge=0.0, broadcast=True), TaskError, "desired"),
        "gain": Arg(vector(1, ge=0.0, broadcast=True), TaskError, "gain"),
        "rate": Arg(vector(1, broadcast=True, optional=True), TaskError, "rate")}),
    Case("PositionNorm.set_target", PositionNorm(ROBOT, "cap_e", [1.0, 0, 0]).set_target,
         {"point": [0.0, 1.0, 0.0], "desired": None}, {
             "point": Arg(vector(3), TaskError, "point"),
             "desired": Arg(vector(1, ge=0.0, broadcast=True, optional=True), TaskError,
                            "desired")}),
    Case("JointPosture", JointPosture, {"robot": ROBOT, "target": np.zeros(NJ), "gain": 0.1,
                                        "name": "posture"}, {
        "robot": ROBOT_ARG, "target": Arg(vector(NJ, optional=True), TaskError, "target"),
        "gain": Arg(vector(NJ, ge=0.0, broadcast=True), TaskError, "gain"),
        "name": TASK_NAME}),
    Case("JointPosture.set_target", JointPosture(ROBOT).set_target, {"target": np.zeros(NJ)},
         {"target": Arg(vector(NJ), TaskError, "target")}),
    Case("JointLimits", JointLimits, {"robot": ROBOT, "gain": 1.0, "margin": 0.05,
                                      "lower": None, "upper": None}, {
        "robot": ROBOT_ARG, "gain": Arg(vector(NJ, gt=0.0, lo=0.1, broadcast=True),
                                        TaskError, "gain"),
        "margin": Arg(number(0.0, 1.0, ge=0.0, lt=1.14), TaskError, "margin"),
        "lower": Arg(vector(NJ, lo=-3.0, hi=-0.2, optional=True, extra_bad=[np.full(NJ, 2.0)]),
                     TaskError, "lower"),
        "upper": Arg(vector(NJ, lo=0.2, hi=3.0, optional=True, extra_bad=[np.full(NJ, -2.0)]),
                     TaskError, "upper")}),
    Case("JointVelocityLimits", JointVelocityLimits, {"robot": ROBOT, "limit": 0.5}, {
        "robot": ROBOT_ARG,
        "limit": Arg(vector(NJ, ge=0.0, broadcast=True, inf_ok=True), TaskError, "limit")}),
    Case("BaseVelocityLimits", BaseVelocityLimits, {"robot": ROBOT, "linear": 1.0,
                                                    "angular": [0.1, 0.2, 0.3]}, {
        "robot": ROBOT_ARG,
        "linear": Arg(vector(3, ge=0.0, broadcast=True, inf_ok=True), TaskError, "limit"),
        "angular": Arg(vector(3, ge=0.0, broadcast=True, inf_ok=True), TaskError, "limit")}),
    Case("JointsOnly", JointsOnly, {"task": JointPosture(ROBOT), "name": None}, {
        "task": Arg(instance(JointPosture(ROBOT), extra_bad=[ROBOT, _stack()]), TaskError,
                    "task"),
        "name": Arg(name(optional=True), TaskError, "name")}),
    Case("FeedbackTask", Sigma, {"name": "sigma", "dim": 1, "gain": 1.0,
                                 "kind": TaskKind.SET, "lower": -1.0, "upper": 1.0}, {
        "name": TASK_NAME, "dim": Arg(integer(1, 1, ge=1), TaskError, "dim"),
        "gain": Arg(vector(1, gt=0.0, lo=0.1, broadcast=True), TaskError, "gain"),
        "kind": Arg(fixed(["set", "equality", TaskKind.INEQUALITY, None, 1],
                          [TaskKind.SET]), TaskError, "kind"),
        "lower": Arg(vector(1, lo=-5.0, le=1.0, broadcast=True, inf_ok=True, optional=True),
                     TaskError, "lower"),
        "upper": Arg(vector(1, ge=-1.0, hi=5.0, broadcast=True, inf_ok=True, optional=True),
                     TaskError, "upper")}),
    Case("FeedbackTask.set_bounds", lambda lower, upper: Sigma(
        "s", 1, kind=TaskKind.SET).set_bounds(lower, upper), {"lower": -1.0, "upper": 1.0}, {
        "lower": Arg(vector(1, lo=-5.0, le=1.0, broadcast=True, inf_ok=True), TaskError,
                     "lower"),
        "upper": Arg(vector(1, ge=-1.0, hi=5.0, broadcast=True, inf_ok=True), TaskError,
                     "upper")}),
    Case("TaskRows", TaskRows, {"name": "rows", "J": ROWS_J, "lower": [0.0], "upper": [1.0],
                                "kind": TaskKind.SET, "info": None}, {
        "name": Arg(name(), TaskError, "name"),
        "J": Arg(fixed(ROWS_BAD + [np.zeros(NV), np.ones((2, NV))], [ROWS_J, [[0.5] * NV],
                                                                     np.ones((1, 3))]),
                 TaskError, "J"),
        "lower": Arg(fixed(ROWS_BAD + [np.zeros(2), np.zeros((1, 1))], [[0.0], np.zeros(1)]),
                     TaskError, "lower"),
        "upper": Arg(fixed(ROWS_BAD + [np.zeros(2), 1.0], [[1.0], np.ones(1)]), TaskError,
                     "upper"),
        "kind": Arg(fixed(["set", None, 1], [TaskKind.SET, TaskKind.INEQUALITY]), TaskError,
                    "kind"),
        "info": Arg(fixed([[], "x", 1], [None, {}, {"a": 1}]), TaskError, "info")}),
    Case("TaskRows.empty", TaskRows.empty, {"name": "rows", "nv": NV,
                                            "kind": TaskKind.EQUALITY}, {
        "name": Arg(name(), TaskError, "name"), "nv": Arg(integer(1, 30, ge=1), TaskError, "nv"),
        "kind": Arg(fixed(["equality", None], [TaskKind.EQUALITY]), TaskError, "kind")}),
    Case("check_gain", check_gain, {"name": "g", "gain": 1.0, "dim": 3, "positive": False}, {
        "gain": Arg(vector(3, ge=0.0, broadcast=True), TaskError, "gain"),
        "dim": Arg(integer(3, 3, ge=1), TaskError, "dim"),
        "positive": Arg(fixed([1, "yes", None], [True, False]), TaskError, "positive")}),
]

STACKS = [
    Case("Stack", Stack, {"levels": [JointPosture(ROBOT)]}, {
        "levels": Arg(fixed([[], [[]], JointPosture, "posture", [ROBOT], [[JointPosture(ROBOT),
                                                                          1]], 1, None],
                            [[JointPosture(ROBOT)], JointPosture(ROBOT), ([_stack().levels[0]
                                                                          [0]],)]),
                      TaskError, "level")}),
    Case("Stack.evaluate", lambda state, nv: Stack([JointPosture(ROBOT)]).evaluate(state, nv),
         {"state": STATE, "nv": None}, {
             "state": Arg(instance(STATE, extra_bad=[Q0, ROBOT, OTHER_STATE]),
                          (StateError, TaskError), "state"),
             "nv": Arg(fixed([0, -1, 1.5, "14", True, 13], [None, NV]), TaskError, "nv")}),
    Case("StackRows.level", _stack().evaluate(None).level, {"k": 0}, {
        "k": Arg(integer(-2, 1, ge=-2, lt=2), TaskError, "level")}),
    Case("StackRows.violation", _stack().evaluate(None).violation, {"zeta": np.zeros(NV)},
         {"zeta": Arg(vector(NV), StateError, "zeta")}),
    Case("StackRows.residual", _stack().evaluate(None).residual, {"zeta": np.zeros(NV)},
         {"zeta": Arg(vector(NV), StateError, "zeta")}),
]

RESOLUTIONS = [
    Case("HQP", HQP, {"solver": "daqp", "damping": 0.0, "kernel": "compiled"}, {
        "solver": Arg(choice(SOLVERS), SolverNotFound, "solver"),
        "damping": Arg(number(0.0, 1.0, ge=0.0), ResolutionError, "damping"),
        "kernel": Arg(choice(["compiled", "numpy"]), ResolutionError, "kernel")}),
    Case("HQP(**solver_options)", lambda options: HQP("daqp", **options),
         {"options": {}}, {"options": Arg(fixed(
             [{"no_such_option": 1.0}, {"primal_tol": "tight"}, {"primal_tol": [1e-9]}],
             [{}, {"primal_tol": 1e-8}]), ResolutionError, "solver options")}, examples=10),
    Case("SRMTP", SRMTP, {"damping": 1e-3, "activation_tol": 1e-9, "kernel": "numpy"}, {
        "damping": Arg(number(0.0, 1.0, ge=0.0), ResolutionError, "damping"),
        "activation_tol": Arg(number(0.0, 1.0, ge=0.0), ResolutionError, "activation_tol"),
        "kernel": Arg(choice(["compiled", "numpy"]), ResolutionError, "kernel")}),
    Case("WeightedQP", WeightedQP, {"solver": "quadprog", "weights": None,
                                    "damping": 1e-6}, {
        "solver": Arg(choice(SOLVERS), SolverNotFound, "solver"),
        "weights": Arg(vector(2, gt=0.0, lo=1e-3, optional=True, any_length=True),
                       ResolutionError, "weights"),
        "damping": Arg(number(0.0, 1.0, ge=0.0), ResolutionError, "damping")}),
    Case("Fallback", Fallback, {"resolutions": Fresh(lambda: [HQP(), SRMTP()]),
                                "budget_s": 0.01}, {
        "resolutions": Arg(fixed([[], [SRMTP(), HQP()], [HQP, SRMTP()], HQP(), "hqp", None,
                                  ["hqp"], [STATE]],
                                 [[SRMTP()], [HQP(), WeightedQP("quadprog"), SRMTP()]]),
                           ResolutionError, "resolutions"),
        "budget_s": Arg(number(1e-6, 1.0, gt=0.0, optional=True), ResolutionError,
                        "budget_s")}),
    Case("Resolution.solve", lambda stack, state: HQP().solve(stack, state),
         {"stack": _stack(), "state": None}, {
             "stack": Arg(instance(_stack(), extra_bad=[_stack().evaluate(None), ROBOT,
                                                        JointPosture(ROBOT)]), TaskError,
                          "Stack"),
             "state": Arg(instance(STATE, optional=True, extra_bad=[Q0, ROBOT]), StateError,
                          "state")}),
    Case("Resolution.solve_levels",
         lambda rows, recover: SRMTP().solve_levels(rows, recover=recover),
         {"rows": _stack().evaluate(None), "recover": True}, {
             "rows": Arg(instance(_stack().evaluate(None), extra_bad=[_stack(), ROBOT]),
                         TaskError, "StackRows"),
             "recover": Arg(fixed([1, 0, "yes", None], [True, False]), ResolutionError,
                            "recover")}),
    Case("Fallback.solve_levels",
         lambda rows, recover: Fallback([HQP(), SRMTP()]).solve_levels(rows, recover=recover),
         {"rows": _stack().evaluate(None), "recover": True}, {
             "rows": Arg(instance(_stack().evaluate(None), extra_bad=[_stack()]), TaskError,
                         "StackRows"),
             "recover": Arg(fixed([1, "yes", None], [True, False]), ResolutionError,
                            "recover")}),
]

PROBLEM = QPProblem(np.eye(2), np.zeros(2))
SOLVER_CASES = [
    Case("get_backend", get_backend, {"name": "osqp"}, {
        "name": Arg(choice(SOLVERS), SolverNotFound, "solver")}),
    Case("register_backend", register_backend, {"name": "probe", "function": print,
                                                "options": None}, {
        "name": Arg(name(), ParameterError, "name"),
        "function": Arg(instance(print, extra_bad=[{}]), ParameterError, "function"),
        "options": Arg(fixed([[], "x", 1, [("a", 1)]], [None, {}, {"a": 1}]), ParameterError,
                       "options")}),
    Case("QPProblem", QPProblem, {"H": np.eye(2), "c": np.zeros(2), "G": np.eye(2),
                                  "h": np.ones(2)}, {
        "H": Arg(matrix(2, 2), ParameterError, "QP: H"),
        "c": Arg(vector(2), ParameterError, ("QP: c", "c has")),
        "G": Arg(matrix(2, 2), ParameterError, "QP: G"),
        "h": Arg(vector(2, inf_ok=True, extra_bad=[[-np.inf, 1.0]]), ParameterError,
                 ("QP: h", "G/h"))}),
    Case("solve_qp", solve_qp, {"problem": PROBLEM, "solver": "daqp", "initvals": None}, {
        "problem": Arg(instance(PROBLEM, extra_bad=[np.eye(2)]), ParameterError, "problem"),
        "solver": Arg(choice(SOLVERS), SolverNotFound, "solver"),
        "initvals": Arg(vector(2, optional=True), ParameterError, "initvals")}),
    Case("check_options", check_options, {"solver": "daqp", "options": {}, "what": "probe"}, {
        "solver": Arg(choice(SOLVERS), SolverNotFound, "solver"),
        "options": Arg(fixed([[], "x", 1, {"no_such_option": 2.0}],
                             [{}, {"primal_tol": 1e-8}]), ParameterError, "options")},
         examples=12),
]

CASES = KINEMATICS + TASKS + STACKS + RESOLUTIONS + SOLVER_CASES


@pytest.fixture(autouse=True)
def _registry():
    """register_backend must not leave its probes behind."""
    saved = dict(BACKENDS)
    yield
    BACKENDS.clear()
    BACKENDS.update(saved)


test_one_bad_argument_is_refused_and_named = property_test(CASES)
