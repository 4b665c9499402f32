"""Bad input to the collision and guidance API, and the collision tasks (hypothesis).

As tests/test_api_errors.py: one argument at a time is replaced by a bad value (it must
raise the UsmQpError subclass of the table naming the argument) or a valid one (it must
be accepted). Per-tick calls (``LineOfSightGuidance.update``, ``ModulePairs.query``,
a task's ``rows``) trust their arrays, as the house rules ask of the hot path; their
boundaries are checked here (tests/test_public_api_errors.py lists them).
"""

from __future__ import annotations

import numpy as np
from api_fuzz import (
    Arg,
    Case,
    choice,
    fixed,
    flag,
    instance,
    integer,
    matrix,
    name,
    number,
    property_test,
    vector,
)
from hypothesis import strategies as st

from usm_qp import (
    DEFAULT_ROBOT,
    ROBOTS_DIR,
    CollisionAvoidance,
    Robot,
    SelfCollision,
    VelocityDamper,
)
from usm_qp.collision import ModulePairs, RobotColliders, World, load_obstacles
from usm_qp.errors import (
    FrameNotFound,
    GuidanceError,
    ModelError,
    StateError,
    TaskError,
)
from usm_qp.guidance import (
    GuidanceParams,
    LineOfSightGuidance,
    PathParams,
    WaypointPath,
    docking_spiral,
    segment_switch_distances,
    switch_distance_bounds,
    waypoint_course,
)
from usm_qp.paths import SCENES_DIR
from usm_qp.tasks.collision_avoidance import collision_avoidance_tasks, directional_task

ROBOT = Robot.from_mjcf(DEFAULT_ROBOT)
OTHER = Robot.from_mjcf(ROBOTS_DIR / "usm7.xml")
STATE = ROBOT.state(ROBOT.neutral())
SCENE = SCENES_DIR / "single_cylinder.xml"
WORLD = World.from_mjcf(SCENE)
COLLIDERS = list(WORLD.colliders(ROBOT).names)
DISTANCE = WORLD.distance(STATE, "cap_e")
PATH = WaypointPath([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [5.0, 5.0, 0.0]])
MISSING = SCENES_DIR / "no_such_scene.xml"
FILES = [None, 1, b"x", SCENES_DIR, MISSING, SCENES_DIR / "make_scenes.py"]

STATE_ARG = Arg(instance(STATE, extra_bad=[ROBOT, STATE.q]), StateError, "state")
INFLUENCE = Arg(number(0.1, 5.0, gt=0.0, inf_ok=True), ModelError, "influence")
NAMES = Arg(fixed(["cap_e", ["nope"], [1], 1, {"cap_e": 1}, [["cap_e"]]],
                  [None, [], ["cap_e"], COLLIDERS, ("module_3", "cap_b", "cap_b")]), ModelError,
            ("names", "geometry"))
MODULE_PAIRS = fixed([["module_0"], [("module_0", "module_0")], [("module_0", "nope")], "ab",
                      1, [("module_0", "module_1")], [("module_0", 2)]],
                     [None, [("module_0", "module_4")], (("module_7", "module_1"),)])

COLLISION = [
    Case("World", World, {"obstacles": WORLD.obstacles, "path": None,
                          "module_shape": "capsule", "tolerance": 1e-9}, {
        "obstacles": Arg(fixed([[], None, "x", 1, [1], WORLD.obstacles[0], [ROBOT]],
                               [WORLD.obstacles, tuple(WORLD.obstacles)]), ModelError,
                         "obstacles"),
        "path": Arg(fixed([1, {}, b"x", ROBOT], [None, SCENE, str(SCENE)]), ModelError, "path"),
        "module_shape": Arg(choice(["capsule", "cylinder"]), ModelError, "module_shape"),
        "tolerance": Arg(number(1e-12, 1e-3, gt=0.0), ModelError, "tolerance")}),
    Case("World.from_mjcf", World.from_mjcf, {"path": SCENE}, {
        "path": Arg(fixed(FILES + [DEFAULT_ROBOT], [SCENE, str(SCENE)]), ModelError,
                    ("path", "{value}"))}, examples=12),
    Case("load_obstacles", load_obstacles, {"path": SCENE}, {
        "path": Arg(fixed(FILES + [DEFAULT_ROBOT], [SCENE, str(SCENE)]), ModelError,
                    ("path", "{value}"))}, examples=12),
    Case("World.colliders", WORLD.colliders, {"robot": ROBOT}, {
        "robot": Arg(instance(ROBOT, OTHER, extra_bad=[STATE, DEFAULT_ROBOT]), ModelError,
                     "robot")}),
    Case("World.distance", WORLD.distance, {"state": STATE, "name": "cap_e"}, {
        "state": STATE_ARG, "name": Arg(choice(COLLIDERS), ModelError, "geometry")}),
    Case("World.distances", WORLD.distances, {"state": STATE, "names": None,
                                              "influence": 1.0}, {
        "state": STATE_ARG, "names": NAMES, "influence": INFLUENCE}),
    Case("World.candidates", WORLD.candidates, {"state": STATE, "names": None,
                                                "influence": 1.0}, {
        "state": STATE_ARG, "names": NAMES, "influence": INFLUENCE}),
    Case("World.jacobian_rows", WORLD.jacobian_rows, {
        "state": STATE, "collider_idx": [0], "points": np.zeros((1, 3)),
        "normals": np.array([[1.0, 0.0, 0.0]])}, {
        "state": STATE_ARG,
        "collider_idx": Arg(fixed([[99], [-1], [0.5], "x", [[0]], None, [True], [0, 1]],
                                  [[0], np.array([3])]), StateError, "collider_idx"),
        "points": Arg(matrix(1, 3), StateError, "points"),
        "normals": Arg(matrix(1, 3), StateError, "normals")}),
    Case("World.point_distance", WORLD.point_distance, {"point": [0.0, 0.0, 0.0]},
         {"point": Arg(vector(3), StateError, "point")}),
    Case("World.distance_jacobian", WORLD.distance_jacobian, {"state": STATE,
                                                              "result": DISTANCE}, {
        "state": STATE_ARG, "result": Arg(instance(DISTANCE, extra_bad=[WORLD.distances(
            STATE)]), StateError, "result")}),
    Case("Distances.item", WORLD.distances(STATE, influence=np.inf).item, {"i": 0},
         {"i": Arg(integer(0, 2, ge=0, lt=len(WORLD.distances(STATE, influence=np.inf))),
                   StateError, "i")}),
    Case("RobotColliders.from_robot", RobotColliders.from_robot, {
        "robot": ROBOT, "module_shape": "capsule"}, {
        "robot": Arg(instance(ROBOT, OTHER, extra_bad=[STATE]), ModelError, "robot"),
        "module_shape": Arg(choice(["capsule", "cylinder"]), ModelError, "module_shape")}),
    Case("RobotColliders.collider_index", WORLD.colliders(ROBOT).collider_index,
         {"name": "cap_e"}, {"name": Arg(choice(COLLIDERS), ModelError, "geometry")}),
    Case("ModulePairs", ModulePairs, {"robot": ROBOT, "pairs": None, "safety": 0.05,
                                      "tolerance": 1e-9}, {
        "robot": Arg(instance(ROBOT, extra_bad=[STATE]), ModelError, "robot"),
        "pairs": Arg(MODULE_PAIRS, ModelError, "pairs"),
        "safety": Arg(number(0.0, 0.1, ge=0.0), ModelError, "safety"),
        "tolerance": Arg(number(1e-12, 1e-3, gt=0.0), ModelError, "tolerance")}, examples=15),
    Case("ModulePairs.distances", ModulePairs(ROBOT).distances, {"state": STATE,
                                                                 "influence": 1.0}, {
        "state": Arg(instance(STATE, extra_bad=[OTHER.state(OTHER.neutral()), ROBOT]),
                     StateError, "state"),
        "influence": INFLUENCE}),
]

TASK_NAME = Arg(name(optional=True), TaskError, "name")
WORLD_ARG = Arg(instance(WORLD, extra_bad=[SCENE, ROBOT]), TaskError, "world")
TASK_ROBOT = Arg(instance(ROBOT, optional=True, extra_bad=[STATE, DEFAULT_ROBOT]), TaskError,
                 "robot")  # the names are checked against it (None: at the first rows)
COLLISION_TASKS = [
    Case("CollisionAvoidance", CollisionAvoidance, {
        "world": WORLD, "geometry": "cap_e", "radius": 1.0, "gain": 1.0, "goal": None,
        "name": None, "robot": ROBOT}, {
        "world": WORLD_ARG, "robot": TASK_ROBOT,
        "geometry": Arg(choice(COLLIDERS), (TaskError, ModelError), "geometry"),
        "radius": Arg(vector(1, gt=0.0, lo=0.1, broadcast=True), TaskError, "radius"),
        "gain": Arg(vector(1, ge=0.0, broadcast=True), TaskError, "gain"),
        "goal": Arg(vector(3, optional=True), TaskError, "goal"), "name": TASK_NAME}),
    Case("CollisionAvoidance.set_goal", CollisionAvoidance(WORLD).set_goal, {"goal": None},
         {"goal": Arg(vector(3, optional=True), TaskError, "goal")}),
    Case("VelocityDamper", VelocityDamper, {
        "world": WORLD, "geometries": None, "influence": 1.0, "safety": 0.1, "gain": 0.5,
        "name": "damper", "robot": ROBOT}, {
        "world": WORLD_ARG, "robot": TASK_ROBOT,
        "geometries": Arg(NAMES.kind, (TaskError, ModelError), ("geometries", "geometry")),
        "influence": Arg(vector(1, gt=0.1, lo=0.2, broadcast=True), TaskError, "influence"),
        "safety": Arg(number(0.0, 0.9, ge=0.0, lt=1.0), TaskError, "safety"),
        "gain": Arg(vector(1, gt=0.0, lo=0.1, broadcast=True), TaskError, "gain"),
        "name": Arg(name(), TaskError, "name")}),
    Case("SelfCollision", SelfCollision, {
        "robot": ROBOT, "safety": 0.05, "influence": 0.3, "gain": 0.5, "form": "damper",
        "pairs": None, "name": "self_collision"}, {
        "robot": Arg(instance(ROBOT, OTHER, extra_bad=[STATE]), TaskError, "robot"),
        "safety": Arg(number(0.0, 0.05, ge=0.0, lt=0.3), TaskError, "safety"),
        "influence": Arg(number(0.1, 1.0, gt=0.05), TaskError, "influence"),
        "gain": Arg(number(0.1, 2.0, gt=0.0), TaskError, "gain"),
        "form": Arg(choice(["damper", "switched"]), TaskError, "form"),
        "pairs": Arg(MODULE_PAIRS, TaskError, "pairs"), "name": Arg(name(), TaskError, "name")},
         examples=20),
    Case("SelfCollision.distances", SelfCollision(ROBOT).distances, {"state": STATE}, {
        "state": Arg(instance(STATE, extra_bad=[OTHER.state(OTHER.neutral()), ROBOT]),
                     StateError, "state")}),
    Case("directional_task", directional_task, {"robot": ROBOT, "frame": "end_effector",
                                                "goal": [1.0, 0, 0], "gain": 1.0,
                                                "name": None}, {
        "robot": Arg(instance(ROBOT, extra_bad=[STATE]), TaskError, "robot"),
        "frame": Arg(choice(ROBOT.frame_names), FrameNotFound, "frame"),
        "goal": Arg(vector(3), TaskError, "point"),
        "gain": Arg(vector(1, ge=0.0, broadcast=True), TaskError, "gain"), "name": TASK_NAME}),
    Case("collision_avoidance_tasks", collision_avoidance_tasks, {
        "world": WORLD, "geometries": ("cap_e", "cap_b"), "radius": 1.0, "gain": 1.0,
        "goal": None, "robot": ROBOT}, {
        "world": WORLD_ARG, "robot": TASK_ROBOT,
        "geometries": Arg(fixed(["cap_e", ["nope"], [1], 1, None], [(), ["cap_e"], COLLIDERS]),
                          (TaskError, ModelError), ("geometries", "geometry")),
        "radius": Arg(vector(1, gt=0.0, lo=0.1, broadcast=True), TaskError, "radius")}),
]

GUIDANCE = [
    Case("WaypointPath", WaypointPath, {"waypoints": [[0.0, 0, 0], [1, 0, 0]]}, {
        "waypoints": Arg(matrix(2, 3, good=st.lists(st.floats(-9.0, 9.0), min_size=3,
                                                    max_size=3).map(
            lambda p: np.array([p, np.add(p, 1.0)])), extra_bad=[[[0.0, 0, 0]],
                                                                  [[1.0, 2, 3], [1, 2, 3]]]),
                         GuidanceError, "waypoints")}),
    Case("WaypointPath.segment", PATH.segment, {"k": 0},
         {"k": Arg(integer(0, 1, ge=0, lt=2), GuidanceError, "k")}),
    Case("WaypointPath.distance", PATH.distance, {"points": [1.0, 2.0, 3.0]},
         {"points": Arg(vector(3, extra_bad=[np.zeros((2, 2))]), GuidanceError, "points")}),
    Case("GuidanceParams", lambda lookahead, surge_speed, switch_distance, attitude_gain,
         stop_at_end: GuidanceParams(lookahead=lookahead, surge_speed=surge_speed,
                                     switch_distance=switch_distance,
                                     attitude_gain=attitude_gain, stop_at_end=stop_at_end),
         {"lookahead": 3.0, "surge_speed": 0.5, "switch_distance": 1.0, "attitude_gain": 1.0,
          "stop_at_end": True}, {
             "lookahead": Arg(number(0.1, 10.0, gt=0.0), GuidanceError, "lookahead"),
             "surge_speed": Arg(number(0.1, 2.0, gt=0.0), GuidanceError, "surge_speed"),
             "switch_distance": Arg(number(0.0, 5.0, ge=0.0), GuidanceError,
                                    "switch_distance"),
             "attitude_gain": Arg(number(0.1, 5.0, gt=0.0), GuidanceError, "attitude_gain"),
             "stop_at_end": Arg(flag(), GuidanceError, "stop_at_end")}),
    Case("LineOfSightGuidance", LineOfSightGuidance, {"path": PATH, "params": None}, {
        "path": Arg(instance(PATH, extra_bad=[PATH.waypoints, GuidanceParams()]),
                    GuidanceError, "path"),
        "params": Arg(instance(GuidanceParams(), optional=True, extra_bad=[{"lookahead": 1}]),
                      GuidanceError, "params")}),
    Case("LineOfSightGuidance(**fields)", lambda lookahead: LineOfSightGuidance(
        PATH, lookahead=lookahead), {"lookahead": 2.0}, {
        "lookahead": Arg(number(0.1, 10.0, gt=0.0), GuidanceError, "lookahead")}),
    Case("PathParams", lambda path, waypoints, spiral_start, spiral_waypoints: PathParams(
        path=path, waypoints=waypoints, spiral_start=spiral_start,
        spiral_waypoints=spiral_waypoints), {"path": "spiral", "waypoints": (),
                                             "spiral_start": (20.0, -20.0),
                                             "spiral_waypoints": 30}, {
        "path": Arg(choice(["spiral"], optional=True), GuidanceError, "path"),
        "waypoints": Arg(fixed([[[0.0, 0, 0], [1, 0, 0]], "x", [[1.0, 2.0]], None],
                               [(), []]), GuidanceError, "waypoints"),
        "spiral_start": Arg(vector(2), GuidanceError, "spiral_start"),
        "spiral_waypoints": Arg(integer(3, 100, ge=3, lt=10_001), GuidanceError,
                                "spiral_waypoints")}),
    Case("PathParams.points", PathParams(path="waypoint_course").points,
         {"start_depth": -5.0}, {"start_depth": Arg(number(-50.0, 0.0), GuidanceError,
                                                    "depth")}),
    Case("docking_spiral", docking_spiral, {"start_xy": (20.0, -20.0), "extra_turns": 1,
                                            "clockwise": True, "n_waypoints": 10,
                                            "z_start": -5.0, "z_end": -6.0}, {
        "start_xy": Arg(vector(2, lo=1.0, extra_bad=[(0.0, 0.0)]), GuidanceError, "start_xy"),
        "extra_turns": Arg(integer(0, 3, ge=0), GuidanceError, "extra_turns"),
        "clockwise": Arg(flag(optional=True), GuidanceError, "clockwise"),
        "n_waypoints": Arg(integer(3, 50, ge=3), GuidanceError, "n_waypoints"),
        "z_start": Arg(number(-20.0, 0.0), GuidanceError, "z_start"),
        "z_end": Arg(number(-20.0, 0.0, optional=True), GuidanceError, "z_end")}),
    Case("waypoint_course", waypoint_course, {"depth": -10.0},
         {"depth": Arg(number(-50.0, 0.0), GuidanceError, "depth")}),
    Case("switch_distance_bounds", switch_distance_bounds, {"path": PATH}, {
        "path": Arg(instance(PATH, extra_bad=[PATH.waypoints]), GuidanceError, "path")}),
    Case("segment_switch_distances", segment_switch_distances, {"path": PATH,
                                                                "switch_distance": 1.0}, {
        "path": Arg(instance(PATH, extra_bad=[PATH.waypoints]), GuidanceError, "path"),
        "switch_distance": Arg(number(0.0, 10.0, ge=0.0), GuidanceError, "switch_distance")}),
]


CASES = COLLISION + COLLISION_TASKS + GUIDANCE


test_one_bad_argument_is_refused_and_named = property_test(CASES)
