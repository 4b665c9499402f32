"""Build the guided controllers of a scenario: path following (thesis fig. 4.1) and
collision avoidance (fig. 4.10), with their path, world and resolution.

Every check that needs the robot or the world (a path with repeated waypoints, a goal
inside an obstacle) runs here, before the simulation starts, and raises ConfigError
naming the file and the key.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from usm_qp.collision import World
from usm_qp.control.allocation import ThrustAllocator
from usm_qp.control.collision_avoidance import AvoidanceParams, CollisionAvoidanceController
from usm_qp.control.dynamic import DynamicController
from usm_qp.control.path_following import ConfigurationParams, PathFollowing
from usm_qp.errors import ConfigError
from usm_qp.guidance import LineOfSightGuidance, WaypointPath
from usm_qp.guidance.library import docking_spiral, waypoint_course
from usm_qp.kinematics import Robot
from usm_qp.resolutions import HQP, SRMTP, Resolution, WeightedQP
from usm_qp.scenarios.config import Scenario, damper_distances


def _where(scenario: Scenario) -> str:
    return Path(scenario.source).name


def build_resolution(scenario: Scenario) -> Resolution:
    """SRMTP, HQP or the weighted QP as the scenario names them (damping, back-end), with
    the fallback chain and time budget of ``resolution_fallback`` / ``solver_time_budget_s``
    (docs/reliability.md; SRMTP is closed-form and needs none)."""
    faults = {"fallback": scenario.resolution_fallback,
              "time_budget_s": scenario.solver_time_budget_s or None}
    if scenario.resolution == "hqp":
        return HQP(solver=scenario.resolution_solver, damping=scenario.resolution_damping,
                   **faults)
    if scenario.resolution == "weighted":
        return WeightedQP(solver=scenario.resolution_solver,
                          damping=max(scenario.resolution_damping, 1e-6), **faults)
    return SRMTP(damping=scenario.resolution_damping)


def build_path(scenario: Scenario, q0: np.ndarray) -> WaypointPath:
    """The waypoint path of ``[guidance]``: given waypoints or a generated one."""
    g = scenario.guidance
    if g.path == "waypoint_course":
        points = waypoint_course(g.course_depth)
    elif g.path == "spiral":
        z = g.spiral_z or (float(q0[2]), float(q0[2]))
        points = docking_spiral(tuple(g.spiral_start), n_waypoints=int(g.spiral_waypoints),
                                extra_turns=int(g.spiral_turns), z_start=z[0], z_end=z[1])
    else:
        points = np.array(g.waypoints, dtype=float)
    try:
        return WaypointPath(points)
    except ConfigError as e:
        raise ConfigError(f"{_where(scenario)}: [guidance] waypoints: {e}") from e


def build_dynamic(scenario: Scenario) -> DynamicController:
    """The dynamic controller of ``[control.dynamic]`` (thesis eq. 3.6-3.7)."""
    d = scenario.control.dynamic
    return DynamicController(d.kp, d.ki, d.integral_limit)


def build_allocator(scenario: Scenario) -> ThrustAllocator:
    """The thrust allocator of ``[allocation]`` (thesis eq. 3.13 or the saturated QP)."""
    a = scenario.allocation
    return ThrustAllocator(a.method, solver=a.solver, damping=a.damping, weights=a.weights,
                           rate_limit=a.rate_limit or None,
                           min_singular_value=a.min_singular_value)


def build_path_following(robot: Robot, scenario: Scenario, q0: np.ndarray) -> PathFollowing:
    """WLOS guidance + (optional) configuration controller + dynamic control + allocation."""
    g, c = scenario.guidance, scenario.configuration
    guidance = LineOfSightGuidance(build_path(scenario, q0), g.lookahead, g.surge_speed,
                                   g.switch_distance, g.attitude_gain)
    configuration = None
    if c.enabled:
        configuration = ConfigurationParams(c.curve_factor, c.front_length or None,
                                            c.rear_length or None, c.gain, c.posture_gain)
    return PathFollowing(robot, guidance, build_dynamic(scenario), build_allocator(scenario),
                         build_resolution(scenario), configuration, stop_at_end=g.stop_at_end)


def build_world(scenario: Scenario) -> World:
    """The Coal world of the scenario's obstacle scene."""
    return World.from_mjcf(scenario.scene_path)


def avoidance_params(scenario: Scenario) -> AvoidanceParams:
    """AvoidanceParams from ``[avoidance]`` (form by resolution when not given)."""
    a = scenario.avoidance
    form = a.form or ("tasks" if scenario.resolution == "srmtp" else "damper")
    safety, influence = damper_distances(a)
    # xi = K_CA (d_i - d_s) makes the damper d_dot >= -K_CA (d - d_s): the CA gain's rate
    xi = a.damper_gain or max(a.ca_gain, 1e-3) * (influence - safety)
    return AvoidanceParams(
        form=form, points=tuple(a.points), radius=a.radius, ca_gain=a.ca_gain,
        directional_gain=a.directional_gain, cruise_speed=a.cruise_speed,
        whole_body=a.whole_body, influence=influence, safety=safety, damper_gain=xi,
        orientation_gain=a.orientation_gain, posture_gain=a.posture_gain,
        goal_tolerance=a.goal_tolerance, module_radius=a.module_radius,
        rear_joints_only=a.rear_joints_only, deadlock_time=a.deadlock_time,
        deadlock_progress=a.deadlock_progress, escape_distance=a.escape_distance,
        escape_timeout=a.escape_timeout)


def obstacle_containing(world: World, point: np.ndarray, margin: float = 0.0) -> str | None:
    """Name of an obstacle whose surface is within ``margin`` [m] of ``point``, or None."""
    distance, name = world.point_distance(point)
    return name if distance <= margin else None


def check_goal(scenario: Scenario, world: World) -> None:
    """A goal inside (or touching) an obstacle can never be reached: refuse it up front."""
    goal = np.asarray(scenario.avoidance.goal, dtype=float)
    inside = obstacle_containing(world, goal)
    if inside is not None:
        raise ConfigError(f"{_where(scenario)}: [avoidance] goal {goal.tolist()} lies inside "
                          f"obstacle {inside!r}")


def build_collision_avoidance(robot: Robot, scenario: Scenario,
                              world: World) -> CollisionAvoidanceController:
    """CA tasks (or velocity dampers) + directional task, resolved, then dynamics."""
    for point in scenario.avoidance.points:
        if point not in world.colliders(robot).names:
            raise ConfigError(f"{_where(scenario)}: [avoidance] points: unknown geometry "
                              f"{point!r}; valid: {', '.join(world.colliders(robot).names)}")
    check_goal(scenario, world)
    return CollisionAvoidanceController(
        robot, world, scenario.avoidance.goal, build_resolution(scenario), build_dynamic(scenario),
        build_allocator(scenario), avoidance_params(scenario),
        stop_at_goal=scenario.avoidance.stop_at_goal)
