"""Bad input to the closed loop, the shared World query and the watchers (hypothesis).

As tests/test_api_errors.py: one argument at a time is replaced by a bad value (it must
raise the UsmQpError subclass of the table naming the argument) or a valid one (it must
be accepted). Covered here: :func:`usm_qp.simulation.runner.run` (its arguments, and a
controller whose first output is not a ControlOutput of the robot's thruster count),
:class:`~usm_qp.tasks.collision_avoidance.WorldQuery` and the geometry checks, and the
reports layer (decorations, offscreen frames, the video, the live viewer, replay).
Per-frame calls (drawing, a tick's rendering) trust their arrays; their boundaries are
checked here (tests/test_public_api_errors.py lists them).
"""

from __future__ import annotations

import atexit
import math
import shutil
import tempfile
import warnings
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
from api_fuzz import Arg, Case, Fresh, fixed, flag, instance, number, property_test, vector

from usm_qp import DEFAULT_ROBOT, Robot
from usm_qp.collision import World
from usm_qp.control import ControlOutput, OpenLoopThrust
from usm_qp.errors import (
    GuidanceError,
    ModelError,
    ParameterError,
    ResultsError,
    SimulationError,
    StateError,
    TaskError,
)
from usm_qp.paths import SCENES_DIR, TASKS_DIR
from usm_qp.reports.decorations import Decorations
from usm_qp.reports.display import RenderingError
from usm_qp.reports.replay import load_model, replay
from usm_qp.reports.video import FrameRenderer, VideoRecorder
from usm_qp.reports.viewer import LiveViewer, copy_model
from usm_qp.scenarios import load_scenario
from usm_qp.simulation import Simulator, ThrusterFault
from usm_qp.simulation.runner import run, tick_callbacks
from usm_qp.tasks.collision_avoidance import WorldQuery, check_geometries, check_world

ROBOT = Robot.from_mjcf(DEFAULT_ROBOT)
STATE = ROBOT.state(ROBOT.neutral())
M = ROBOT.n_thrusters
MODEL = mujoco.MjModel.from_xml_path(str(DEFAULT_ROBOT))
SCENE = SCENES_DIR / "single_cylinder.xml"
WORLD = World.from_mjcf(SCENE)
DECORATIONS = Decorations(ROBOT, "probe", world=WORLD, caps=("cap_e",), radius=1.0)
OUT = Path(tempfile.mkdtemp(prefix="usm_qp_reports_api_"))
atexit.register(shutil.rmtree, OUT, ignore_errors=True)


def _sim() -> Simulator:
    sim = Simulator(ROBOT)
    sim.reset(ROBOT.neutral())
    return sim


SIM = _sim()
HOLD = OpenLoopThrust(np.zeros(M))


def _returns(value):
    """A controller whose every output is ``value`` (a bad one: the first tick refuses it)."""
    return lambda q, zeta, t, dt: value


BAD_CONTROLLERS = [_returns(np.zeros(M)), _returns(ControlOutput(np.zeros(M - 1))),
                   _returns(ControlOutput(np.zeros((M, 1)))), _returns(None), ROBOT]
CALLBACKS = fixed([1, "x", [None], [1], (print, 2), b"x"],
                  [(), lambda tick: None, [lambda tick: None, lambda tick: False]])

RUNNER = [
    Case("run", run, {"sim": Fresh(_sim), "controller": HOLD, "duration": 0.02,
                      "control_dt": 0.01, "faults": (), "on_tick": ()}, {
        "sim": Arg(instance(SIM, extra_bad=[ROBOT, MODEL]), SimulationError, "sim"),
        "controller": Arg(instance(HOLD, _returns(ControlOutput([0.0] * M)),
                                   extra_bad=BAD_CONTROLLERS), SimulationError, "controller"),
        "duration": Arg(number(0.01, 0.05, gt=0.0), SimulationError, "duration"),
        "control_dt": Arg(number(0.005, 0.02, gt=0.0), SimulationError, "control_dt"),
        "faults": Arg(fixed([1, "x", [1], [None], ThrusterFault(0, 0.0)],
                            [(), [ThrusterFault(0, 0.0)], (ThrusterFault(2, 0.01, "stuck"),)]),
                      SimulationError, "faults"),
        "on_tick": Arg(CALLBACKS, SimulationError, "on_tick")}, examples=10),
    Case("tick_callbacks", tick_callbacks, {"on_tick": (), "what": "run"},
         {"on_tick": Arg(CALLBACKS, SimulationError, "on_tick")}),
]

GEOMETRIES = fixed(["cap_e", [1], 1, {"cap_e": 1}, [["cap_e"]], [""], ["nope"], ["module_9"]],
                   [[], ["cap_e"], ("module_3", "cap_b", "cap_b"), ["module_8"]])
WORLD_ARG = Arg(instance(WORLD, extra_bad=[SCENE, ROBOT]), TaskError, "world")
ROBOT_ARG = Arg(instance(ROBOT, optional=True, extra_bad=[STATE, DEFAULT_ROBOT]), TaskError,
                "robot")
QUERY = WorldQuery(WORLD, ("cap_e", "cap_b"))
QUERIES = [
    Case("WorldQuery", WorldQuery, {"world": WORLD, "geometries": None,
                                    "influence": math.inf, "robot": ROBOT}, {
        "world": WORLD_ARG, "robot": ROBOT_ARG,
        "geometries": Arg(GEOMETRIES, (TaskError, ModelError), ("geometries", "geometry")),
        "influence": Arg(number(0.1, 5.0, gt=0.0, inf_ok=True), ModelError, "influence")}),
    Case("WorldQuery.at", QUERY.at, {"state": STATE}, {
        "state": Arg(instance(STATE, extra_bad=[ROBOT, STATE.q]), StateError, "state")}),
    Case("WorldQuery.nearest", QUERY.nearest, {"state": STATE, "geometry": "cap_e"}, {
        "state": Arg(instance(STATE, extra_bad=[ROBOT, STATE.q]), StateError, "state"),
        "geometry": Arg(fixed([None, 1, "", "nope", "module_3", "cap_r", ["cap_e"]],
                              ["cap_e", "cap_b"]), ModelError, "geometry")}),
    Case("check_world", check_world, {"world": WORLD, "what": "probe"}, {"world": WORLD_ARG}),
    Case("check_geometries", check_geometries, {"world": WORLD, "geometries": ["cap_e"],
                                                "what": "probe", "robot": ROBOT}, {
        "geometries": Arg(GEOMETRIES, (TaskError, ModelError), ("geometries", "geometry")),
        "robot": ROBOT_ARG}),
]


def _closed(make):
    """``make(**kwargs)`` and, when built, closed at once (a GL context, an encoder)."""
    def call(**kwargs):
        built = make(**kwargs)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a recorder without frames says so
            (built.abort if hasattr(built, "abort") else built.close)()
    return call


def _viewer(**kwargs):
    """LiveViewer checks its arguments before it looks for a display: a bad argument is
    refused anywhere; a good one opens a window, or, where this session has no display
    (CI), gets as far as that check (a RenderingError about the display)."""
    try:
        LiveViewer(**kwargs).close()
    except RenderingError as e:
        if "display" not in str(e):
            raise


MODEL_ARG = Arg(instance(MODEL, extra_bad=[ROBOT, str(DEFAULT_ROBOT), SIM]), ParameterError,
                "model")
SIZE = fixed([15, 20, 0, -8, 4104, 1.5, "64", None, True], [16, 64])
DECORATIONS_ARG = Arg(instance(DECORATIONS, optional=True, extra_bad=[ROBOT, WORLD]),
                      ParameterError, "decorations")
RECORD = SimpleNamespace(arrays={"t": np.array([0.0, 0.01]), "q": np.array([STATE.q] * 2),
                                 "zeta": np.zeros((2, ROBOT.nv))},
                         model_path=DEFAULT_ROBOT, folder="probe")
SHORT = SimpleNamespace(arrays={"t": np.array([0.0]), "q": np.zeros((1, 3))},
                        model_path=DEFAULT_ROBOT, folder="probe")
FILES = [None, 1, b"x", SCENES_DIR / "no_such_scene.xml", SCENES_DIR]

REPORTS = [
    Case("Decorations", Decorations, {
        "robot": ROBOT, "name": "run", "waypoints": None, "world": WORLD, "caps": ("cap_e",),
        "radius": 1.0, "goal": None}, {
        "robot": Arg(instance(ROBOT, extra_bad=[STATE, MODEL]), ParameterError, "robot"),
        "name": Arg(fixed([None, 1, b"x", ["a"]], ["", "drift"]), ParameterError, "name"),
        "waypoints": Arg(fixed(["x", 1, np.zeros((2, 2)), np.full((2, 3), np.nan),
                                [[0.0, 0, 0]]], [None, [[0.0, 0, 0], [5.0, 0, 0]]]),
                         (ParameterError, GuidanceError), "waypoints"),
        "world": Arg(instance(WORLD, extra_bad=[SCENE, ROBOT]), ParameterError, "world"),
        "caps": Arg(fixed(["cap_e", [1], 1, None, ["nope"]],
                          [(), ["cap_e"], ("cap_e", "cap_b")]), (ParameterError, ModelError),
                    ("caps", "nope")),
        "radius": Arg(number(0.1, 2.0, gt=0.0, optional=True), ParameterError, "radius"),
        "goal": Arg(vector(3, optional=True), ParameterError, "goal")}),
    Case("Decorations.for_scenario", Decorations.for_scenario, {
        "scenario": load_scenario(TASKS_DIR / "drift.toml"), "robot": ROBOT}, {
        "scenario": Arg(instance(load_scenario(TASKS_DIR / "drift.toml"),
                                 extra_bad=[ROBOT, TASKS_DIR / "drift.toml"]), ParameterError,
                        "scenario"),
        "robot": Arg(instance(ROBOT, extra_bad=[STATE, MODEL]), ParameterError, "robot")},
         examples=8),
    Case("FrameRenderer", _closed(FrameRenderer), {
        "mj_model": MODEL, "width": 64, "height": 48, "track_body": None, "distance": 9.0}, {
        "mj_model": MODEL_ARG,
        "width": Arg(SIZE, ParameterError, "width"),
        "height": Arg(SIZE, ParameterError, "height"),
        "track_body": Arg(fixed([1, "", "no_such_body", ["base"]], [None, MODEL.body(1).name]),
                          (ParameterError, ModelError), ("track_body", "no body")),
        "distance": Arg(number(1.0, 20.0, gt=0.0), ParameterError, "distance")}, examples=6),
    Case("VideoRecorder", _closed(VideoRecorder), {
        "mj_model": MODEL, "path": OUT / "probe.mp4", "decorations": None, "fps": 10.0,
        "width": 64, "height": 48, "distance": 9.0}, {
        "mj_model": MODEL_ARG,
        "path": Arg(fixed([None, 1, b"x", ["a.mp4"]], [OUT / "a.mp4", str(OUT / "b.mp4")]),
                    ParameterError, "path"),
        "decorations": DECORATIONS_ARG,
        "fps": Arg(number(1.0, 30.0, gt=0.0, le=1000.0), ParameterError, "fps"),
        "distance": Arg(number(1.0, 20.0, gt=0.0), ParameterError, "distance")}, examples=5),
    Case("LiveViewer", _viewer, {"model": MODEL, "decorations": None, "speed": 1.0,
                                 "show_ui": False}, {
        "model": MODEL_ARG, "decorations": DECORATIONS_ARG,
        "speed": Arg(number(0.5, 4.0, gt=0.0), ParameterError, "speed"),
        "show_ui": Arg(flag(), ParameterError, "show_ui")}, examples=5),
    Case("copy_model", copy_model, {"model": MODEL}, {"model": MODEL_ARG}),
    Case("load_model", load_model, {"path": DEFAULT_ROBOT}, {
        "path": Arg(fixed(FILES, [DEFAULT_ROBOT, str(DEFAULT_ROBOT)]), ResultsError,
                    ("path", "{value}"))}, examples=6),
    Case("replay", replay, {"record": RECORD, "on_tick": (), "model": None}, {
        "record": Arg(fixed([None, 1, "x", RECORD.arrays, SHORT], [RECORD]), ResultsError,
                      ("record", "time series")),
        "on_tick": Arg(CALLBACKS, SimulationError, "on_tick"),
        "model": Arg(instance(MODEL, optional=True, extra_bad=[ROBOT, str(DEFAULT_ROBOT)]),
                     ResultsError, "model")}),
]

CASES = RUNNER + QUERIES + REPORTS
test_one_bad_argument_is_refused_and_named = property_test(CASES)
