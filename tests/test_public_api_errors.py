"""The property test covers the whole public API, can fail both ways, and inconsistent
inputs that are each valid alone are refused in the project's words too.

* Coverage: every public name (``usm_qp.__all__`` with its lazily imported names, and the
  public names of the public modules, their classes' public methods that take arguments)
  is a case of the property test (tests/test_*_api_errors.py) or is listed below with
  the reason it is not: a record the library builds, an exception, an abstract base, or
  a per-tick call that trusts its arrays (the house rules: checks at construction and API
  boundaries, none on the hot path) together with the boundary that checks them.
* The checker itself: a call that accepts a bad value, raises a raw exception, raises
  another category, forgets the argument's name or refuses a valid value fails it.
* Inconsistent inputs: a state of another robot, tasks of different widths or robots,
  a T(q) with another thruster count than the allocator's limits, an unknown geometry,
  weights for another number of levels, NaN rows, a fault on a thruster the robot lacks.
"""

from __future__ import annotations

import importlib
import inspect

import numpy as np
import pytest
import test_api_errors
import test_collision_api_errors
import test_control_api_errors
import test_reports_api_errors
import test_scenario_api_errors
from api_fuzz import TALLY, Arg, Case, check_value, number

from usm_qp import DEFAULT_ROBOT, ROBOTS_DIR, Robot
from usm_qp.collision import ModulePairs, World
from usm_qp.control import AllocationParams, ThrustAllocator
from usm_qp.errors import (
    AllocationError,
    ModelError,
    ParameterError,
    ResolutionError,
    SimulationError,
    StateError,
    TaskError,
)
from usm_qp.paths import SCENES_DIR
from usm_qp.resolutions import HQP, SRMTP, WeightedQP
from usm_qp.simulation.faults import FaultParams
from usm_qp.solvers import QPProblem
from usm_qp.stack import Stack
from usm_qp.tasks import FramePosition, JointPosture, LinearTask, Task, TaskKind, TaskRows

MODULES = ("usm_qp", "usm_qp.kinematics", "usm_qp.tasks", "usm_qp.stack", "usm_qp.resolutions",
           "usm_qp.solvers", "usm_qp.collision", "usm_qp.guidance", "usm_qp.control",
           "usm_qp.simulation", "usm_qp.simulation.runner", "usm_qp.tasks.collision_avoidance",
           "usm_qp.scenarios", "usm_qp.bench", "usm_qp.reports.decorations",
           "usm_qp.reports.display", "usm_qp.reports.progress", "usm_qp.reports.replay",
           "usm_qp.reports.video", "usm_qp.reports.viewer")
CASE_MODULES = (test_api_errors, test_collision_api_errors, test_control_api_errors,
                test_scenario_api_errors, test_reports_api_errors)
RECORD = "a record the library builds and returns (or a registry entry), not user input"
ERROR = "an exception or warning class"
TICK = "per-tick, trusts its arrays; checked at the boundary: "
EXEMPT = {
    **dict.fromkeys(("AllocationResult", "Backend", "ControlOutput", "Degradation", "Distance",
                     "Distances", "ExcludedPair", "GuidanceOutput", "LevelReport", "Module",
                     "MonteCarloPlan", "Obstacle", "ObstacleGeom", "PlannedScenario",
                     "RobotColliders", "RunRecord", "ScenarioBundle", "ScenarioResult",
                     "ScenarioUse", "SelfDistances", "Solution", "StackRows", "TaskKind",
                     "Tick", "RunLog", "Overlay", "Replayed"),
                    RECORD),
    **dict.fromkeys(("ConfigError", "FrameNotFound", "ModelError", "SolverNotFound",
                     "TaskError", "UsmQpError", "BuoyancyWarning", "GuidanceWarning",
                     "RenderingError", "VideoWarning"), ERROR),
    "callback_name": "names any object (its name, qualified name or class): nothing to refuse",
    "Playback": "built by replay from the results folder's model (replay is a case)",
    "RunProgress": "a terminal progress bar the command line builds from a checked scenario",
    "choose_gl_backend": "called by the command line before MuJoCo loads (a flag from its "
                         "parser); it sets this process's MUJOCO_GL",
    "grab_screen": "a screenshot of a live X display (docs); needs a display, checks its "
                   "path and display name",
    **dict.fromkeys(("base_body", "open_encoder", "check_readable"),
                    "called by FrameRenderer / LiveViewer / VideoRecorder on what they checked"),
    **dict.fromkeys(("Decorations.measure", "Decorations.draw", "add_line", "add_path",
                     "add_sphere", "annotate", "copy_state", "FrameRenderer.render",
                     "LiveViewer.show", "Playback.show"),
                    "per-frame, trusts its arrays; checked at the boundary: Decorations, "
                    "FrameRenderer, VideoRecorder, LiveViewer and replay (their cases)"),
    "Robot": "built by Robot.from_mjcf (a case), which checks the file",
    "HydroModel": "built by the Simulator from its Robot (Simulator is a case)",
    "Task": "abstract; its constructor runs in every task's case (name, kind)",
    "Resolution": "abstract; Resolution.solve and solve_levels are cases",
    "Controller": "a base class without a constructor of its own",
    "Scenario.model_post_init": "pydantic's hook, not called by users",
    **dict.fromkeys(("Task.rows", "FeedbackTask.rows", "FeedbackTask.value",
                     "FeedbackTask.jacobian", "FeedbackTask.error", "FramePosition.rows",
                     "FramePosition.value", "FramePosition.jacobian", "FrameOrientation.value",
                     "FrameOrientation.jacobian", "FramePose.value", "FramePose.jacobian",
                     "PositionNorm.value", "PositionNorm.jacobian", "PositionNorm.rows",
                     "FrameOrientation.rows", "JointPosture.rows",
                     "JointPosture.value", "JointPosture.jacobian", "JointLimits.value",
                     "JointLimits.jacobian", "JointVelocityLimits.rows",
                     "BaseVelocityLimits.rows", "JointsOnly.rows", "JointsOnly.value",
                     "JointsOnly.jacobian", "LinearTask.rows", "LinearInequality.rows",
                     "CollisionAvoidance.rows", "CollisionAvoidance.update_activation",
                     "VelocityDamper.rows", "SelfCollision.rows"),
                    TICK + "Stack.evaluate (the state, its robot, every row's values)"),
    **dict.fromkeys(("QPProblem.violation", "max_violation", "checked", "solve_once"),
                    TICK + "QPProblem and solve_qp"),
    "ModulePairs.query": TICK + "ModulePairs.distances",
    "ThrustAllocator.pinv": TICK + "ThrustAllocator.allocate",
    **dict.fromkeys(("LineOfSightGuidance.update", "los_vector", "desired_rotation",
                     "end_references"), TICK + "LineOfSightGuidance and PathFollowing"),
    **dict.fromkeys(("DynamicController.acceleration", "DynamicController.wrench",
                     "PoseLoop.reference", "BaseInertia.matrix", "BaseInertia.added",
                     "CollisionAvoidanceController.reference"),
                    TICK + "the controller's constructor"),
    **dict.fromkeys(("Simulator.step", "Simulator.apply_hydrodynamics", "Simulator.observe",
                     "HydroModel.wrench"),
                    TICK + "Simulator and Simulator.reset"),
    "BaseMatrices": "built by the controllers from their robot (their cases)",
    **dict.fromkeys(("BaseMatrices.at", "BaseMatrices.fresh", "Controller.warm_up",
                     "CollisionAvoidanceController.warm_up"),
                    TICK + "the controller's constructor (warm_up: the runner's first tick)"),
}


def _takes_arguments(function) -> bool:
    parameters = inspect.signature(function).parameters
    return any(name not in ("self", "cls") for name in parameters)


def public_api() -> dict[str, object]:
    """Qualified name -> object of every public callable: classes (their constructors),
    functions, and the public methods that take arguments, defined in usm_qp."""
    found: dict[str, object] = {}
    for module_name in MODULES:
        module = importlib.import_module(module_name)
        exported = getattr(module, "__all__", None)
        for name in exported or [n for n in dir(module) if not n.startswith("_")]:
            obj = getattr(module, name)
            owner = getattr(obj, "__module__", None) or ""
            if not callable(obj) or not owner.startswith("usm_qp") or (
                    exported is None and owner != module_name):  # an import, not its own
                continue
            if not inspect.isclass(obj):
                if _takes_arguments(obj):
                    found.setdefault(obj.__qualname__, obj)
                continue
            found.setdefault(obj.__qualname__, obj)
            for attr, value in vars(obj).items():
                function = getattr(value, "__func__", value)
                if not attr.startswith("_") and inspect.isfunction(function) \
                        and _takes_arguments(function):
                    found.setdefault(f"{obj.__qualname__}.{attr}", function)
    return found


def test_every_public_call_is_fuzzed_or_exempt_with_a_reason():
    api = public_api()
    cases = {case.name for module in CASE_MODULES for case in module.CASES}
    missing = sorted(set(api) - cases - set(EXEMPT))
    assert not missing, f"public calls without a property-test case: {missing}"
    stale = sorted(set(EXEMPT) - set(api))
    assert not stale, f"exemptions for names that are not public (any more): {stale}"
    assert "World" in api and "ThrustAllocator" in api and "SelfCollision" in api  # lazy names
    assert len(cases & set(api)) >= 140, len(cases & set(api))


def _probe(call, error=ParameterError, word="gain"):
    return Case("probe", call, {"gain": 1.0},
                {"gain": Arg(number(0.0, 2.0, ge=0.0), error, word)})


@pytest.mark.parametrize(("call", "value", "bad", "why"), [
    (lambda gain: None, -1.0, True, "a bad value was accepted"),
    (lambda gain: float("x"), -1.0, True, "raised ValueError"),
    (lambda gain: (_ for _ in ()).throw(TaskError("gain must be >= 0")), -1.0, True,
     "expected ParameterError"),
    (lambda gain: (_ for _ in ()).throw(ParameterError("must be >= 0")), -1.0, True,
     "does not name"),
    (lambda gain: (_ for _ in ()).throw(ParameterError("gain: no")), 1.0, False,
     "a valid value was refused"),
])
def test_the_checker_fails_both_ways(call, value, bad, why):
    saved = TALLY.copy()  # these probes are not cases of the public API
    try:
        with pytest.raises(AssertionError, match=why):
            check_value(_probe(call), "gain", value, bad)
        check_value(_probe(lambda gain: None), "gain", 1.0, bad=False)  # passes when right
    finally:
        TALLY.clear()
        TALLY.update(saved)


ROBOT = Robot.from_mjcf(DEFAULT_ROBOT)
OTHER = Robot.from_mjcf(ROBOTS_DIR / "usm7.xml")
STATE, OTHER_STATE = ROBOT.state(ROBOT.neutral()), OTHER.state(OTHER.neutral())


def test_a_state_of_another_robot_is_refused():
    stack = Stack([FramePosition(ROBOT, "end_effector", [1.0, 0, 0]), JointPosture(ROBOT)])
    assert stack.evaluate(STATE).nv == ROBOT.nv  # its own robot's state: accepted
    twin = Robot.from_mjcf(DEFAULT_ROBOT)  # the same file loaded again: the same robot
    assert stack.evaluate(twin.state(twin.neutral())).nv == ROBOT.nv
    with pytest.raises(StateError, match=r"another robot \(usm7.xml\).*\(eely.xml\)"):
        stack.evaluate(OTHER_STATE)
    with pytest.raises(StateError, match="another robot"):
        HQP().solve(stack, OTHER_STATE)
    with pytest.raises(StateError, match="out belongs to another robot"):
        ROBOT.state(ROBOT.neutral(), out=OTHER_STATE)
    with pytest.raises(StateError, match="robot these pairs were built for"):
        ModulePairs(ROBOT).distances(OTHER_STATE)
    with pytest.raises(StateError, match=r"configuration has shape \(13,\), expected \(15,\)"):
        ROBOT.state(OTHER.neutral())


def test_tasks_of_different_widths_or_robots_are_refused():
    narrow = LinearTask(np.eye(ROBOT.nv - 1)[:2], [0.0, 0.0], name="narrow")
    wide = LinearTask(np.eye(ROBOT.nv)[:2], [0.0, 0.0], name="wide")
    with pytest.raises(TaskError, match=r"different widths \[13, 14\]"):
        Stack([wide, narrow]).evaluate(None)
    with pytest.raises(TaskError, match="task 'narrow': J has 13 columns, expected nv = 14"):
        Stack([JointPosture(ROBOT), narrow]).evaluate(STATE)
    with pytest.raises(TaskError, match="task 'narrow': J has 13 columns, expected nv = 14"):
        Stack([wide, narrow]).evaluate(None, nv=14)
    with pytest.raises(TaskError, match=r"nv = 13 but the state's robot has nv = 14"):
        Stack([wide]).evaluate(STATE, nv=13)
    with pytest.raises(TaskError, match=r"'posture' was built for eely.xml but task "
                                         r"'other' for usm7.xml"):
        Stack([JointPosture(ROBOT), JointPosture(OTHER, name="other")])
    assert Stack([wide]).evaluate(None, nv=14).nv == 14


def test_rows_that_are_valid_alone_but_not_as_numbers_are_named_per_task():
    rows = TaskRows("nan_rows", np.ones((1, ROBOT.nv)), [np.nan], [1.0], TaskKind.SET)

    class Fixed(Task):
        needs_state = False

        def rows(self, state):
            return rows

    with pytest.raises(TaskError, match="task 'nan_rows': row 0: bounds contain NaN"):
        Stack([Fixed("fixed", TaskKind.SET)]).evaluate(None)
    with pytest.raises(ResolutionError, match="WeightedQP: 3 weights for 2 levels"):
        WeightedQP("quadprog", weights=[1.0, 0.1, 0.01]).solve(
            Stack([JointPosture(ROBOT), FramePosition(ROBOT, "base", [0, 0, 0])]), STATE)


def test_an_allocator_and_a_t_of_another_thruster_count():
    T5 = OTHER.thruster_matrix(OTHER.neutral())  # 6 x m of the other robot
    allocator = ThrustAllocator("qp", u_max=[40.0] * ROBOT.n_thrusters)
    with pytest.raises(AllocationError, match=rf"u_max has 7 limits but T\(q\) has "
                                              rf"{T5.shape[1]} thrusters"):
        allocator.allocate(T5, np.zeros(6))
    assert np.allclose(ThrustAllocator("qp").allocate(T5, np.zeros(6)).u, 0.0)  # scalar: any m
    failed = ThrustAllocator("pinv")
    failed.fail_thruster(ROBOT.n_thrusters + 2)
    with pytest.raises(AllocationError, match="failed thruster 10 of a T with 7 columns"):
        failed.allocate(STATE.thruster_matrix(), np.zeros(6))
    with pytest.raises(AllocationError, match="u_max has 3 limits but the robot has 7"):
        ThrustAllocator.from_params(AllocationParams(u_max=(30.0, 30.0, 30.0)), ROBOT)
    with pytest.raises(SimulationError, match="the robot has thrusters 1..7, not 9"):
        FaultParams(thrusters=(9,)).faults(ROBOT.n_thrusters)


def test_a_world_queried_with_an_unknown_geometry_lists_the_valid_ones():
    world = World.from_mjcf(SCENES_DIR / "single_cylinder.xml")
    with pytest.raises(ModelError, match=r"unknown robot geometry 'fin'; valid: cap_e, cap_b, "
                                         r"cap_r, module_0, .*module_8"):
        world.distance(STATE, "fin")
    with pytest.raises(ModelError, match="unknown robot geometry 'module_8'; valid: .*module_6$"):
        world.distances(OTHER_STATE, ["cap_e", "module_8"])  # usm7: modules 0..6
    assert world.distances(OTHER_STATE, ["module_6"], influence=np.inf).geometries == (
        "module_6",)


def test_a_qp_whose_parts_disagree_names_them():
    with pytest.raises(ParameterError, match=r"QP: G/h shapes \(2, 3\) / \(2,\) disagree"):
        QPProblem(np.eye(2), np.zeros(2), np.ones((2, 3)), np.ones(2))
    with pytest.raises(ParameterError, match=r"QP: h contains NaN or -inf"):
        QPProblem(np.eye(2), np.zeros(2), np.ones((1, 2)), np.array([-np.inf]))
    assert QPProblem(np.eye(2), np.zeros(2), np.ones((1, 2)), np.array([np.inf])).h[0] == np.inf
    assert SRMTP().solve(Stack([LinearTask(np.eye(2), [1.0, 2.0])]), None).zeta.shape == (2,)
