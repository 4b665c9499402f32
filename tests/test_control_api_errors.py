"""Bad input to the guidance, controllers, faults and scenario API: always a UsmQpError
that names the argument, never a raw TypeError / ValueError / AttributeError (hypothesis).

Each case is a public constructor or call with valid arguments; hypothesis replaces one
argument with a bad value (wrong type, wrong shape, NaN, inf, negative, unknown name,
nested nonsense). The call must either succeed (the value happened to be valid) or raise
a UsmQpError subclass whose message contains the argument's name. (Per-tick calls such as
``LineOfSightGuidance.update`` or ``end_references`` trust their arrays, as the house rules
ask of the hot path, and are not fuzzed here.)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from hypothesis import given, settings
from hypothesis import strategies as st

from usm_qp import DEFAULT_ROBOT, Robot, UsmQpError
from usm_qp.collision import World
from usm_qp.control import (
    AvoidanceParams,
    CollisionAvoidanceController,
    ConfigurationParams,
    DynamicController,
    OpenLoopThrust,
    PathFollowing,
    PoseLoop,
    StationKeeping,
    ThrustAllocator,
)
from usm_qp.control.deadlock import DeadlockMonitor, EscapePlanner
from usm_qp.guidance import LineOfSightGuidance, WaypointPath, docking_spiral, waypoint_course
from usm_qp.paths import SCENES_DIR, TASKS_DIR
from usm_qp.resolutions import SRMTP
from usm_qp.scenarios import load_scenario, register_control_mode, run_scenario
from usm_qp.simulation.faults import FaultSchedule, ThrusterFault

ROBOT = Robot.from_mjcf(DEFAULT_ROBOT)
WORLD = World.from_mjcf(SCENES_DIR / "single_cylinder.xml")
PATH = WaypointPath([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [5.0, 5.0, 0.0]])
TALLY = {"tried": 0, "refused": 0, "accepted": 0}


@dataclass(frozen=True)
class Case:
    name: str
    call: Callable
    kwargs: dict


CASES = [
    Case("WaypointPath", WaypointPath, {"waypoints": [[0.0, 0, 0], [1, 0, 0]]}),
    Case("LineOfSightGuidance", LineOfSightGuidance, {"path": PATH, "params": None}),
    Case("docking_spiral", docking_spiral, {"start_xy": (20.0, -20.0), "extra_turns": 1,
                                            "clockwise": True, "n_waypoints": 10,
                                            "z_start": -5.0, "z_end": -6.0}),
    Case("waypoint_course", waypoint_course, {"depth": -10.0}),
    Case("DynamicController", DynamicController, {"params": None}),
    Case("PoseLoop", PoseLoop, {"params": None}),
    Case("OpenLoopThrust", OpenLoopThrust, {"thrust": np.zeros(7), "joint_ref": np.zeros(8)}),
    Case("StationKeeping", StationKeeping, {
        "robot": ROBOT, "target": pin.SE3.Identity(), "pose_loop": PoseLoop(),
        "dynamic": DynamicController(), "allocator": ThrustAllocator("pinv"),
        "joint_ref": np.zeros(8), "reuse_tol": 0.0}),
    Case("PathFollowing", PathFollowing, {
        "robot": ROBOT, "guidance": LineOfSightGuidance(PATH), "dynamic": DynamicController(),
        "allocator": ThrustAllocator("pinv"), "resolution": SRMTP(),
        "configuration": ConfigurationParams()}),
    Case("CollisionAvoidanceController", CollisionAvoidanceController, {
        "robot": ROBOT, "world": WORLD, "goal": [10.0, 0.0, 0.0], "resolution": SRMTP(),
        "dynamic": DynamicController(), "allocator": ThrustAllocator("pinv"),
        "params": AvoidanceParams()}),
    Case("DeadlockMonitor", DeadlockMonitor, {"window": 8.0, "progress": 0.25}),
    Case("EscapePlanner", EscapePlanner, {"world": WORLD, "radius": 1.0, "distance": 1.5,
                                          "forward": 0.5}),
    Case("ThrusterFault", ThrusterFault, {"thruster": 2, "time": 1.0, "mode": "zero"}),
    Case("FaultSchedule", FaultSchedule, {"faults": [ThrusterFault(0, 1.0)]}),
    Case("register_control_mode", register_control_mode, {
        "name": "probe", "build": lambda robot, scenario, q0: None, "description": "x"}),
    Case("load_scenario", load_scenario, {"path": TASKS_DIR / "drift.toml",
                                          "sets": ["duration_s=1.0"]}),
    Case("run_scenario", lambda scenario, robot: run_scenario(scenario, robot).metrics, {
        "scenario": load_scenario(TASKS_DIR / "drift.toml", sets=["duration_s=0.02"]),
        "robot": ROBOT}),
]
BAD = [None, "nope", "", b"x", True, -1, 0, -1.0, 0.0, math.nan, math.inf, -math.inf, 1e308,
       [], [1.0], [[1.0, 2.0], [3.0]], np.full(3, np.nan), np.zeros((2, 2, 2)), {"a": 1},
       object(), ROBOT, PATH]


@settings(max_examples=600, deadline=None, derandomize=True)
@given(data=st.data())
def test_bad_arguments_raise_a_usm_qp_error_naming_them(data):
    from usm_qp.scenarios.modes import CONTROL_MODES

    case = data.draw(st.sampled_from(CASES))
    key = data.draw(st.sampled_from(sorted(case.kwargs)))
    value = data.draw(st.sampled_from(BAD))
    TALLY["tried"] += 1
    try:
        case.call(**{**case.kwargs, key: value})
    except UsmQpError as e:
        TALLY["refused"] += 1
        named = key in str(e) or key.replace("_", " ") in str(e)
        named |= isinstance(value, str) and bool(value) and value in str(e)  # a file name
        assert named, (case.name, key, str(e))
    else:
        TALLY["accepted"] += 1
    finally:
        CONTROL_MODES.pop("probe", None)


def test_the_fuzzing_refused_most_cases():
    """Run after the fuzz above (same module): most bad values must have been refused."""
    if TALLY["tried"]:
        print(f"API cases tried: {TALLY}")
        assert TALLY["refused"] > 0.7 * TALLY["tried"]
