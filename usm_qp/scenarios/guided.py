"""Build the parts of a scenario's controllers from its tables: the resolution, the
dynamic controller, the allocator, the path and WLOS guidance (thesis fig. 4.1), the
world and the collision-avoidance controller (fig. 4.10).

Each table is the parameter object of its component, so building is passing it on. The
checks that need the robot or the world (a path with repeated waypoints, a switch
distance longer than a segment, a goal inside an obstacle, limits beyond the robot's,
unknown points) run here, before the simulation starts; a component's error becomes a
ConfigError naming the file, the line and the key (:func:`blame`).
"""

from __future__ import annotations

import contextlib
import functools

import numpy as np

from usm_qp.collision import World
from usm_qp.control.allocation import ThrustAllocator
from usm_qp.control.collision_avoidance import CollisionAvoidanceController
from usm_qp.control.dynamic import DynamicController
from usm_qp.control.path_following import PathFollowing
from usm_qp.errors import ConfigError, UsmQpError
from usm_qp.guidance import LineOfSightGuidance, WaypointPath
from usm_qp.kinematics import Robot
from usm_qp.resolutions import HQP, SRMTP, Resolution, WeightedQP
from usm_qp.resolutions.fallback import fallback_chain
from usm_qp.scenarios.config import Scenario


@contextlib.contextmanager
def blame(scenario: Scenario, key: str):
    """Turn a component's error inside the block into ``file:line: [table] key: ...``
    (a ConfigError from a nested check passes unchanged)."""
    try:
        yield
    except ConfigError:
        raise
    except UsmQpError as e:
        message = str(e)
        table = key.split(".")[0]
        message = message.removeprefix(f"{table}: ")  # "allocation: ..." says it twice
        raise scenario.config_error(key, message) from e


def build_resolution(scenario: Scenario) -> Resolution:
    """SRMTP, HQP or the weighted QP as the scenario names them (damping, back-end), with
    the fallback chain and time budget of ``resolution_fallback`` / ``solver_time_budget_s``
    (docs/reliability.md; SRMTP is closed-form and needs none)."""
    with blame(scenario, "resolution"):
        if scenario.resolution == "hqp":
            make = functools.partial(HQP, damping=scenario.resolution_damping)
        elif scenario.resolution == "weighted":
            make = functools.partial(WeightedQP, damping=max(scenario.resolution_damping, 1e-6))
        else:
            return SRMTP(damping=scenario.resolution_damping)
        return fallback_chain(make(scenario.resolution_solver), scenario.resolution_fallback,
                              make, scenario.resolution_damping,
                              scenario.solver_time_budget_s)


def build_path(scenario: Scenario, q0: np.ndarray) -> WaypointPath:
    """The waypoint path of ``[guidance]``: given waypoints or a generated one (a planar
    spiral at the initial depth)."""
    key = "guidance.waypoints" if scenario.guidance.waypoints else "guidance.path"
    with blame(scenario, key):
        return WaypointPath(scenario.guidance.points(float(q0[2])))


def build_guidance(scenario: Scenario, q0: np.ndarray) -> LineOfSightGuidance:
    """WLOS guidance (thesis eq. 4.1-4.6) along the scenario's path."""
    path = build_path(scenario, q0)
    with blame(scenario, "guidance.switch_distance"):
        return LineOfSightGuidance(path, scenario.guidance)


def build_dynamic(scenario: Scenario) -> DynamicController:
    """The dynamic controller of ``[control.dynamic]`` (thesis eq. 3.6-3.7)."""
    return DynamicController(scenario.control.dynamic)


def build_allocator(scenario: Scenario, robot: Robot) -> ThrustAllocator:
    """The thrust allocator of ``[allocation]`` (thesis eq. 3.13 or the saturated QP), with
    the robot's thrust limits unless the table sets ``u_min`` / ``u_max``."""
    a = scenario.allocation
    key = "allocation." + ("u_min" if a.u_min is not None and a.u_max is None else "u_max")
    with blame(scenario, key):
        return ThrustAllocator.from_params(a, robot)


def build_path_following(robot: Robot, scenario: Scenario, q0: np.ndarray) -> PathFollowing:
    """WLOS guidance + (optional) configuration controller + dynamic control + allocation."""
    c = scenario.configuration
    return PathFollowing(robot, build_guidance(scenario, q0), build_dynamic(scenario),
                         build_allocator(scenario, robot), build_resolution(scenario),
                         c if c.enabled else None, hydro=scenario.hydrodynamics,
                         reuse_tol=scenario.control.reuse_tol_rad)


def build_world(scenario: Scenario) -> World:
    """The Coal world of the scenario's obstacle scene."""
    with blame(scenario, "avoidance.scene"):
        return World.from_mjcf(scenario.scene_path)


def obstacle_containing(world: World, point: np.ndarray, margin: float = 0.0) -> str | None:
    """Name of an obstacle whose surface is within ``margin`` [m] of ``point``, or None."""
    distance, name = world.point_distance(point)
    return name if distance <= margin else None


def check_goal(scenario: Scenario, world: World) -> None:
    """A goal inside (or touching) an obstacle can never be reached: refuse it up front."""
    goal = np.asarray(scenario.avoidance.goal, dtype=float)
    inside = obstacle_containing(world, goal)
    if inside is not None:
        raise scenario.config_error("avoidance.goal", f"{goal.tolist()} lies inside "
                                    f"obstacle {inside!r}")


def build_collision_avoidance(robot: Robot, scenario: Scenario,
                              world: World) -> CollisionAvoidanceController:
    """CA tasks (or velocity dampers) + directional task, resolved, then dynamics."""
    check_goal(scenario, world)
    resolution, dynamic = build_resolution(scenario), build_dynamic(scenario)
    allocator = build_allocator(scenario, robot)
    with blame(scenario, "avoidance.points"):
        return CollisionAvoidanceController(robot, world, scenario.avoidance.goal, resolution,
                                            dynamic, allocator, scenario.avoidance,
                                            hydro=scenario.hydrodynamics)
