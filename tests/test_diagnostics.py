"""The diagnostics protocol (usm_qp/control/controllers.py): what a run's metrics read from
a controller comes from ``controller.diagnostics()``, composed of the resolution's and
the allocator's own ``diagnostics()`` and the controller's entries.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario
from usm_qp.scenarios.runner import build_controller, initial_configuration, load_robot
from usm_qp.simulation.runner import run

ROOT = Path(__file__).resolve().parents[1]


def _ticks(name: str, n: int, *sets: str):
    """The controller of a shipped scenario after ``n`` closed-loop ticks."""
    from usm_qp.scenarios.runner import build_simulator

    scenario = load_scenario(TASKS_DIR / f"{name}.toml", sets=list(sets))
    robot = load_robot(scenario)
    q0 = initial_configuration(robot, scenario)
    controller = build_controller(robot, scenario, q0)
    sim = build_simulator(robot, scenario)
    sim.reset(q0)
    dt = 1.0 / scenario.simulation.control_hz
    log = run(sim, controller, n * dt, dt)
    return controller, log


@pytest.mark.parametrize(("name", "sets", "parts"), [
    ("drift", (), set()),
    ("surge", (), set()),
    ("station_keeping", (), {"allocation", "target_position"}),
    ("pf_waypoints_cc_on", (), {"allocation", "resolution", "path_finished",
                                "configuration_controller", "switch_distance_clamped"}),
    ("ca_single_tb", ('resolution="hqp"',), {"allocation", "resolution", "goal_reached_at",
                                             "deadlock_times", "escape_time_s",
                                             "avoidance_form", "radius"}),
])
def test_every_mode_reports_json_ready_diagnostics(name, sets, parts):
    controller, log = _ticks(name, 5, *sets)
    record = controller.diagnostics()
    assert set(record) == parts
    json.dumps(record)  # plain values only
    if "allocation" in record:  # the allocator's own record, as it is
        assert record["allocation"] == controller.allocator.diagnostics()
        assert record["allocation"]["allocations"] == len(log.t)
    if "resolution" in record:
        assert record["resolution"] == controller.resolution.diagnostics()


def test_goal_reached_at_agrees_with_the_trajectory(robot):
    """The controller's goal time equals the first tick whose end effector is within the
    goal tolerance, computed from the integrated trajectory."""
    from usm_qp.collision import World
    from usm_qp.control.allocation import ThrustAllocator
    from usm_qp.control.collision_avoidance import AvoidanceParams, CollisionAvoidanceController
    from usm_qp.control.dynamic import DynamicController
    from usm_qp.paths import SCENES_DIR
    from usm_qp.resolutions import SRMTP

    world = World.from_mjcf(SCENES_DIR / "single_cylinder.xml")
    goal, dt = np.array([4.5, 2.0, 0.0]), 0.05
    params = AvoidanceParams(goal_tolerance=0.3)
    ctl = CollisionAvoidanceController(robot, world, goal, SRMTP(), DynamicController(),
                                       ThrustAllocator("pinv"), params)
    q, times = robot.neutral(), []
    for k in range(400):
        state = robot.state(q)
        if np.linalg.norm(state.position("end_effector") - goal) < params.goal_tolerance:
            times.append(k * dt)
        zeta = ctl.reference(state, k * dt, dt)
        if ctl.done:
            break
        q = pin.integrate(robot.model, q, zeta * dt)
    record = ctl.diagnostics()
    assert times and record["goal_reached_at"] == times[0]
    assert record["deadlock_times"] == [] and record["avoidance_form"] == "tasks"


@pytest.mark.parametrize("module", ["metrics.py", "guided_metrics.py"])
def test_metrics_do_not_read_controller_attributes(module):
    """The metrics modules take the diagnostics record, never a controller: no getattr /
    hasattr, and no name ``controller`` at all."""
    tree = ast.parse((ROOT / "usm_qp" / "scenarios" / module).read_text())
    names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    args = {a.arg for n in ast.walk(tree) if isinstance(n, ast.arguments) for a in n.args}
    assert not {"getattr", "hasattr"} & names
    assert "controller" not in names | args
