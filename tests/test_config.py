"""Scenario tables are the components' parameter objects (usm_qp/scenarios/config.py).

* each table is its component's ``Params`` class (or that class plus the scenario-only
  keys), and the builders hand the validated table object itself to the component;
* modes are ``Literal`` types defined once; optional keys are ``None`` (no "0 means
  default"); checks across keys run once, in the parameter class;
* errors: from Python the component's category (never ConfigError), from a file
  ``file:line: [table] key: message``, from the command line the flag.
"""

from __future__ import annotations

import re
import typing
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from usm_qp.control.allocation import AllocationParams
from usm_qp.control.collision_avoidance import AvoidanceForm, AvoidanceParams
from usm_qp.control.dynamic import DynamicParams, PoseParams
from usm_qp.control.path_following import ConfigurationParams
from usm_qp.errors import ConfigError, UsmQpError
from usm_qp.guidance import GuidanceParams, PathParams
from usm_qp.paths import ROBOTS_DIR, TASKS_DIR
from usm_qp.scenarios import load_scenario
from usm_qp.scenarios.config import (
    RESOLUTIONS,
    Avoidance,
    Configuration,
    Control,
    Current,
    Guidance,
    Initial,
    Pose,
    ResolutionName,
    Scenario,
    Simulation,
)
from usm_qp.scenarios.loading import schema_markdown
from usm_qp.scenarios.modes import CONTROL_MODES
from usm_qp.scenarios.runner import build_controller, initial_configuration, load_robot
from usm_qp.simulation.faults import FaultParams
from usm_qp.simulation.hydrodynamics import HydroParams

# table -> (component class(es), the keys the scenario adds to them)
TABLES = {
    "avoidance": ((AvoidanceParams,), {"scene", "goal"}),
    "configuration": ((ConfigurationParams,), {"enabled"}),
    "control.dynamic": ((DynamicParams,), set()),
    "control.pose": ((PoseParams,), {"target_position", "target_rpy_deg"}),
    "guidance": ((GuidanceParams, PathParams), set()),
    "faults": ((FaultParams,), set()),
    "hydrodynamics": ((HydroParams,), set()),
    "allocation": ((AllocationParams,), set()),
}


def _table_class(key: str):
    model = Scenario
    for name in key.split("."):
        model = model.model_fields[name].annotation
    return model


@pytest.mark.parametrize("key", sorted(TABLES))
def test_each_table_is_its_components_parameter_class(key):
    table = _table_class(key)
    components, extra = TABLES[key]
    assert all(issubclass(table, c) for c in components)
    inherited = set().union(*(c.model_fields for c in components))
    assert set(table.model_fields) == inherited | extra  # no key redefined, none dropped
    for component in components:
        for name, field in component.model_fields.items():  # same default, bounds, text
            assert repr(table.model_fields[name]) == repr(field), name


def _built(name: str, **sets):
    scenario = load_scenario(TASKS_DIR / f"{name}.toml",
                             sets=[f"{k}={v}" for k, v in sets.items()])
    robot = load_robot(scenario)
    return scenario, build_controller(robot, scenario, initial_configuration(robot, scenario))


def test_builders_hand_the_table_objects_to_the_components():
    scenario, ctl = _built("pf_waypoints_cc_on")
    assert ctl.guidance.params is scenario.guidance
    assert ctl.configuration is scenario.configuration
    assert ctl.dynamic.params is scenario.control.dynamic
    scenario, ctl = _built("ca_single_tb", resolution='"hqp"')
    assert ctl.params is scenario.avoidance and ctl.dynamic.params is scenario.control.dynamic
    assert ctl.form == "damper"  # unset form: by resolution
    scenario, ctl = _built("station_keeping")
    assert ctl.pose_loop.params is scenario.control.pose


def test_modes_are_literals_defined_once():
    assert RESOLUTIONS == typing.get_args(ResolutionName) == ("srmtp", "hqp", "weighted")
    schema = Scenario.model_json_schema()
    defs = schema["$defs"]
    assert defs["Avoidance"]["properties"]["form"]["anyOf"][0]["enum"] == list(
        typing.get_args(AvoidanceForm))
    assert schema["properties"]["resolution"]["enum"] == list(RESOLUTIONS)
    with pytest.raises(ConfigError, match=r"--set control.mode: must be one of "
                       + ", ".join(CONTROL_MODES)):
        load_scenario(TASKS_DIR / "drift.toml", sets=['control.mode="hover"'])


def test_optional_keys_instead_of_zero_sentinels():
    p = AvoidanceParams(radius=1.5, ca_gain=2.0)
    assert (p.influence, p.safety, p.damper_gain) == (None, None, None)
    assert (p.safety_distance, p.influence_distance) == (1.5, 2.5)
    assert p.damper_rate == pytest.approx(2.0 * (2.5 - 1.5))  # xi = K_CA (d_i - d_s)
    assert AvoidanceParams(safety=0.0).safety_distance == 0.0  # 0 is 0, not "R_o"
    for bad in ({"influence": 0.0}, {"damper_gain": 0.0}):
        with pytest.raises(UsmQpError, match=next(iter(bad))):
            AvoidanceParams(**bad)
    with pytest.raises(UsmQpError, match="front_length"):
        ConfigurationParams(front_length=0.0)
    assert AllocationParams().rate_limit is None
    s = load_scenario(TASKS_DIR / "ca_arbitrary.toml")
    assert s.solver_time_budget_s is None and s.avoidance.form is None
    assert s.avoidance.safety == 1.3
    unset = load_scenario(TASKS_DIR / "ca_arbitrary.toml", sets=["avoidance.safety="])
    assert unset.avoidance.safety is None and unset.avoidance.safety_distance == 1.0


def test_a_check_across_keys_is_made_once_for_python_files_and_overrides(tmp_path):
    with pytest.raises(UsmQpError, match="influence distance d_i = 2 m") as python:
        AvoidanceParams(radius=1.0, safety=2.5)
    assert not isinstance(python.value, ConfigError)
    text = (TASKS_DIR / "ca_single_tb.toml").read_text().replace(
        "cruise_speed = 0.5", "cruise_speed = 0.5\nsafety = 2.5")
    path = _case(tmp_path, text)
    with pytest.raises(ConfigError, match=r"case\.toml:(\d+): \[avoidance\] safety: the "
                       r"damper's influence distance d_i = 2 m") as file:
        load_scenario(path)
    line = int(re.search(r":(\d+):", str(file.value)).group(1))
    assert path.read_text().splitlines()[line - 1] == "safety = 2.5"
    with pytest.raises(ConfigError, match=r"^--set avoidance.safety: the damper's"):
        load_scenario(TASKS_DIR / "ca_single_tb.toml", sets=["avoidance.safety=2.5"])


PYTHON_TABLES = [AvoidanceParams, ConfigurationParams, DynamicParams, PoseParams,
                 GuidanceParams, PathParams, FaultParams, HydroParams, AllocationParams,
                 Initial, Simulation, Current, Control, Pose, Guidance, Configuration,
                 Avoidance]
BAD = [float("nan"), float("inf"), -1e308, 1e308, -1, 0, "text", "", True, None, [],
       [1.0, 2.0], ["cap_x"], {"a": 1}, np.array([np.nan, 1.0]), object()]


@settings(max_examples=400, deadline=None, derandomize=True)
@given(table=st.sampled_from(PYTHON_TABLES), data=st.data())
def test_python_errors_are_the_components_category(table, data):
    """Any field set to any bad value: accepted, or refused with the class's category
    (a UsmQpError subclass, never ConfigError outside files) naming the field."""
    name = data.draw(st.sampled_from(sorted(table.model_fields)))
    value = data.draw(st.sampled_from(BAD))
    try:
        table(**{name: value})
    except UsmQpError as e:
        assert type(e) is table.error and not isinstance(e, ConfigError), e
        assert name in str(e)


def _case(tmp_path: Path, text: str) -> Path:
    """A scenario file in tmp/tasks/ beside a robots/ link (as shipped)."""
    (tmp_path / "tasks").mkdir(exist_ok=True)
    if not (tmp_path / "robots").exists():
        (tmp_path / "robots").symlink_to(ROBOTS_DIR, target_is_directory=True)
    path = tmp_path / "tasks" / "case.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("name", "old", "new", "where", "message"), [
    ("ca_single_tb", "radius = 1.0", "radius = -1", "[avoidance] radius",
     "greater than 0"),
    ("ca_single_tb", "goal = [12.0, 0.5, 0.0]", "goal = [12.0, 0.5]", "[avoidance] goal",
     "expected 3 values, got 2"),
    ("ca_single_tb", "cruise_speed = 0.5", "cruise_speed = 0.5\nspeed = 1",
     "[avoidance] speed", "unknown key; valid keys: form, points, radius"),
    ("ca_single_tb", 'solver = "daqp"', 'solver = "no_such_qp"', "[allocation] solver",
     "unknown QP solver 'no_such_qp'; installed:"),
    ("ca_single_tb", "ki = [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]", "ki = -1",
     "[control.dynamic] ki", "every gain must be >= 0"),
    ("ca_single_tb", 'mode = "collision_avoidance"', 'mode = "hover"', "[control] mode",
     "must be one of none,"),
    ("pf_spiral_a", "spiral_turns = 1", "spiral_turns = 0.5", "[guidance] spiral_turns",
     "valid integer"),
    ("pf_spiral_a", 'path = "spiral"', 'path = "spiral"\nwaypoints = [[0.0, 0.0, 0.0]]',
     "[guidance] waypoints", "not both"),
    ("thruster_failure", "[0.0, 0.0, -10.0],", "[0.0, 0.0],", "[guidance] waypoints",
     "entry 0: expected 3 values, got 2"),
    ("thruster_failure", "thrusters = [3]", "thrusters = [3, 3]", "[faults] thrusters",
     "repeated thruster"),
    ("station_keeping", "[current]", "[current]\ntable = [[0.0, 1.0, 2.0]]",
     "[current] table", "entry 0: expected 4 values, got 3"),
    ("drift", "hydro_hz = 500.0", "hydro_hz = 800.0", "[simulation] hydro_hz",
     "must be <= physics_hz"),
])
def test_file_errors_name_the_line_table_and_key(tmp_path, name, old, new, where, message):
    text = (TASKS_DIR / f"{name}.toml").read_text()
    assert old in text
    path = _case(tmp_path, text.replace(old, new, 1))
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    found = re.fullmatch(r"case\.toml:(\d+): (\[[\w.]+\] \w+): (.*)", str(info.value))
    assert found, str(info.value)
    assert found.group(2) == where and message in found.group(3)
    key = where.split()[-1]
    line = path.read_text().splitlines()[int(found.group(1)) - 1]
    assert line.startswith(key) or line.startswith("[") or line.startswith(" "), line


@pytest.mark.parametrize(("name", "sets", "expected"), [
    ("drift", ["initial.joints_deg=[1.0, 2.0]"],
     "--set initial.joints_deg: expected 8 numbers (one per joint), got 2"),
    ("surge", ["control.thrust=[1.0]"],
     "--set control.thrust: expected 7 numbers (one per thruster), got 1"),
    ("thruster_failure", ["faults.thrusters=[9]"],
     "--set faults.thrusters: thrusters: the robot has thrusters 1..7, not 9"),
    ("station_keeping", ["allocation.u_max=50.0"], "--set allocation.u_max: u_max of "
                                                   "thruster 1"),
    ("ca_single_tb", ['avoidance.points=["module_99"]'],
     "--set avoidance.points: CollisionAvoidanceController: points: unknown geometry "
     "'module_99'"),
    ("ca_single_tb", ["avoidance.goal=[6.0, 0.0, 0.0]"],
     "--set avoidance.goal: [6.0, 0.0, 0.0] lies inside obstacle 'obstacle_cylinder'"),
    ("drift", ['frames.base="no_such_site"'], "--set frames.base:"),
])
def test_checks_that_need_the_robot_name_the_key(name, sets, expected):
    scenario = load_scenario(TASKS_DIR / f"{name}.toml", sets=sets)
    with pytest.raises(ConfigError) as info:
        robot = load_robot(scenario)
        q0 = initial_configuration(robot, scenario)
        build_controller(robot, scenario, q0)
        from usm_qp.scenarios.runner import build_faults

        build_faults(robot, scenario)
    assert str(info.value).startswith(expected), str(info.value)


def test_a_robot_check_in_a_file_names_its_line(tmp_path):
    text = (TASKS_DIR / "drift.toml").read_text().replace(
        "rpy_deg = [30.0, 0.0, 0.0]", "rpy_deg = [30.0, 0.0, 0.0]\njoints_deg = [1.0]")
    scenario = load_scenario(_case(tmp_path, text))
    with pytest.raises(ConfigError, match=r"^case\.toml:(\d+): \[initial\] joints_deg: "
                                          r"expected 8 numbers"):
        initial_configuration(load_robot(scenario), scenario)


def test_replace_validates_and_keeps_the_override_labels():
    s = load_scenario(TASKS_DIR / "drift.toml", sets=["duration_s=2.0"])
    t = s.replace(duration_s=3.0)
    assert t.duration_s == 3.0 and t._overridden == s._overridden and t.source == s.source
    with pytest.raises(ConfigError, match="duration_s"):
        s.replace(duration_s=-1.0)


def test_reference_lists_every_key_and_mode():
    text = schema_markdown()
    for mode in CONTROL_MODES:
        assert f"| `{mode}` |" in text
    for name in Avoidance.model_fields:
        assert f"| `{name}` |" in text
    assert "## `avoidance`" in text and "## `control.dynamic`" in text


def _bad_calls(robot):
    """(call, category, words the message must hold) for the public API of guidance,
    control and scenarios."""
    from usm_qp.collision import World
    from usm_qp.control import (
        CollisionAvoidanceController,
        DynamicController,
        OpenLoopThrust,
        PathFollowing,
        PoseLoop,
        StationKeeping,
        ThrustAllocator,
    )
    from usm_qp.control.deadlock import DeadlockMonitor, EscapePlanner
    from usm_qp.errors import ControlError, GuidanceError, SimulationError
    from usm_qp.guidance import (
        LineOfSightGuidance,
        WaypointPath,
        docking_spiral,
        end_references,
        waypoint_course,
    )
    from usm_qp.paths import SCENES_DIR
    from usm_qp.resolutions import SRMTP
    from usm_qp.scenarios import register_control_mode, run_scenario
    from usm_qp.simulation.faults import FaultSchedule, ThrusterFault

    path = WaypointPath([[0.0, 0, 0], [5, 0, 0]])
    world = World.from_mjcf(SCENES_DIR / "single_cylinder.xml")
    g, d, a = LineOfSightGuidance(path), DynamicController(), ThrustAllocator("pinv")
    return [
        (lambda: WaypointPath([[0.0, 0], [1, 0]]), GuidanceError, "waypoints"),
        (lambda: WaypointPath([[0.0, 0, np.nan], [1, 0, 0]]), GuidanceError, "NaN"),
        (lambda: path.segment(3), GuidanceError, "segment"),
        (lambda: path.distance("abc"), GuidanceError, "points"),
        (lambda: LineOfSightGuidance([[0, 0, 0], [1, 0, 0]]), GuidanceError, "path"),
        (lambda: LineOfSightGuidance(path, lookahead=-1.0), GuidanceError, "lookahead"),
        (lambda: LineOfSightGuidance(path, {"lookahead": 1}), GuidanceError, "params"),
        (lambda: docking_spiral((0.0, 0.0)), GuidanceError, "start_xy"),
        (lambda: docking_spiral((1.0, 1.0), n_waypoints=2), GuidanceError, "n_waypoints"),
        (lambda: waypoint_course("deep"), GuidanceError, "depth"),
        (lambda: end_references(np.zeros(3), np.eye(3), np.ones(3), "x", 1, 1),
         GuidanceError, "curve_factor"),
        (lambda: DynamicController(kp=[1.0, 2.0]), ControlError, "kp"),
        (lambda: DynamicController(gains=1.0), ControlError, "gains"),
        (lambda: PoseLoop(v_max=0.0), ControlError, "v_max"),
        (lambda: OpenLoopThrust("abc"), ControlError, "thrust"),
        (lambda: StationKeeping(robot, "pose", PoseLoop(), d, a, np.zeros(8)), ControlError,
         "target"),
        (lambda: PathFollowing(robot, "wlos", d, a), ControlError, "guidance"),
        (lambda: PathFollowing(robot, g, d, None), ControlError, "allocator"),
        (lambda: PathFollowing("eely", g, d, a), ControlError, "robot"),
        (lambda: PathFollowing(robot, g, d, a, None, ConfigurationParams()), ControlError,
         "resolution"),
        (lambda: CollisionAvoidanceController(robot, world, [1.0, 2.0], SRMTP(), d, a),
         ControlError, "goal"),
        (lambda: CollisionAvoidanceController(robot, "scene", [1.0, 2, 3], SRMTP(), d, a),
         ControlError, "world"),
        (lambda: CollisionAvoidanceController(robot, world, [1.0, 2, 3], "hqp", d, a),
         ControlError, "resolution"),
        (lambda: DeadlockMonitor(window=-1.0), ControlError, "window"),
        (lambda: EscapePlanner(world, radius=0.0), ControlError, "radius"),
        (lambda: ThrusterFault(-1, 0.0), SimulationError, "thruster"),
        (lambda: ThrusterFault(0, 0.0, "broken"), SimulationError, "mode"),
        (lambda: FaultSchedule([3]), SimulationError, "ThrusterFault"),
        (lambda: FaultParams(thrusters=(0,)), SimulationError, "numbered from 1"),
        (lambda: register_control_mode("", print, "x"), ConfigError, "name"),
        (lambda: register_control_mode("x", 3, "x"), ConfigError, "build"),
        (lambda: load_scenario(3), ConfigError, "path"),
        (lambda: load_scenario(TASKS_DIR / "drift.toml", sets="x=1"), ConfigError, "sets"),
        (lambda: run_scenario("drift"), ConfigError, "scenario"),
    ]


def test_public_calls_refuse_bad_arguments_in_the_projects_words(robot):
    calls = _bad_calls(robot)
    for k, (call, category, words) in enumerate(calls):
        with pytest.raises(UsmQpError) as info:
            call()
        assert type(info.value) is category, (k, info.value)
        assert words in str(info.value), (k, str(info.value))
