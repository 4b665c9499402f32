"""Metrics and time series of the guided scenarios (thesis ch. 5).

Path following: the path deviation (shortest distance from the base to the polyline),
its time integral, the steady-state deviation (mean over the last 10 s of a straight
segment on which the base stayed >= 20 s; the last such segment is reported, like the
thesis' "after the last turn"), the largest deviation after first converging (below
0.1 m) and, for a docking spiral, the distance from the base to the dock once the last
waypoint is passed. Segments are recomputed by replaying the guidance's switching rule
on the logged positions, independently of the controller's own state.

Collision avoidance: Coal distances of every CAP and module to the nearest obstacle at
every tick, their minima, MuJoCo contact events (a tick with contacts after one
without), and whether / when the end effector reached its goal.

Self-collision (both guided modes: a snake can fold in a tight turn as well as on its
way to a goal): the distance of the closest guarded module pair at every tick
(``self_distance``: Coal's capsule distances of :class:`~usm_qp.collision.ModulePairs`,
the pairs the self-collision task guards at the scenario's ``[avoidance] self_safety``),
recomputed from the logged configurations whether the task ran or not, and its minimum.

The path and the world are rebuilt from the scenario; what only the controller knows
(when the goal was reached, deadlocks, whether the path's end was passed) comes from its
``diagnostics()`` record.
"""

from __future__ import annotations

import warnings

import numpy as np

from usm_qp.collision import ModulePairs
from usm_qp.guidance import GuidanceParams, GuidanceWarning, LineOfSightGuidance, WaypointPath
from usm_qp.scenarios.guided import build_path, build_world

CONVERGED_M = 0.1  # [m] deviation below which the base counts as on the path
STEADY_WINDOW_S = 10.0  # [s]
STEADY_MIN_DWELL_S = 20.0  # [s]


def replay_segments(path: WaypointPath, params: GuidanceParams,
                    positions: np.ndarray) -> np.ndarray:
    """The segment the WLOS rule selects at each logged base position (a clamped switch
    distance was reported when the controller's guidance was built)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GuidanceWarning)
        replay = LineOfSightGuidance(path, params)
    eye = np.eye(3)
    return np.array([replay.update(p, eye).segment for p in positions])


def path_following_series(scenario, log, q0) -> dict[str, np.ndarray]:
    """Per-tick deviation [m] and active segment."""
    path, positions = build_path(scenario, q0), log.q[:, :3]
    return {"path_deviation": path.distance(positions),
            "segment": replay_segments(path, scenario.guidance, positions)}


def path_following_metrics(scenario, log, q0, diagnostics: dict, series, dt: float) -> dict:
    """Deviation figures, the path's end, and the dock error of a spiral."""
    dev, seg = series["path_deviation"], series["segment"]
    window, dwell = int(round(STEADY_WINDOW_S / dt)), int(round(STEADY_MIN_DWELL_S / dt))
    per_segment = {}
    for k in np.unique(seg):
        ticks = np.flatnonzero(seg == k)
        if len(ticks) >= dwell:
            per_segment[int(k)] = float(dev[ticks[-window:]].mean())
    converged = np.flatnonzero(dev < CONVERGED_M)
    path = build_path(scenario, q0)
    metrics = {
        "path_deviation_integral": float(dev.sum() * dt),  # [m s]
        "path_deviation_final_m": float(dev[-1]),
        "steady_state_deviation": (per_segment[max(per_segment)] if per_segment else None),
        "steady_state_deviation_per_segment": {str(k): v for k, v in per_segment.items()},
        "max_deviation_after_convergence": (float(dev[converged[0]:].max())
                                            if converged.size else None),
        "path_finished": diagnostics["path_finished"],
        "path_length_m": path.length,
        "configuration_controller": diagnostics["configuration_controller"],
        "switch_distance_clamped_segments": diagnostics["switch_distance_clamped"],
    }
    if scenario.guidance.path == "spiral":
        metrics["dock_error_m"] = float(np.linalg.norm(log.q[-1, :3] - path.waypoints[-1]))
    return metrics


def avoidance_series(robot, world, log) -> dict[str, np.ndarray]:
    """Per-tick distance [m] of each CAP and of the closest module to any obstacle."""
    colliders = world.colliders(robot)
    caps, modules = colliders.names[:colliders.n_caps], colliders.module_names
    series = {f"distance_{c}": np.empty(len(log.t)) for c in caps}
    series |= {f"position_{c}": np.empty((len(log.t), 3)) for c in caps}
    series["distance_whole_body"] = np.empty(len(log.t))
    for k, q in enumerate(log.q):
        state = robot.state(q)
        for c in caps:
            series[f"distance_{c}"][k] = world.distance(state, c).distance
            series[f"position_{c}"][k] = state.position(c)
        series["distance_whole_body"][k] = min(world.distance(state, m).distance
                                               for m in modules)
    return series


def avoidance_metrics(log, diagnostics: dict, series) -> dict:
    """Closest distances, contact events, the goal and the deadlocks."""
    contact = log.contacts > 0
    events = int(contact[0]) + int(np.sum(contact[1:] & ~contact[:-1]))
    per_point = {k.removeprefix("distance_"): float(v.min()) for k, v in series.items()
                 if k.startswith("distance_") and k != "distance_whole_body"}
    reached_at = diagnostics["goal_reached_at"]
    return {
        "min_distance": min(per_point.values()),
        "min_distance_per_point": per_point,
        "min_distance_whole_body": float(series["distance_whole_body"].min()),
        "collisions": events,
        "goal_reached": reached_at is not None,
        "time_to_goal": reached_at,
        "avoidance_form": diagnostics["avoidance_form"],
        "radius": diagnostics["radius"],
        "deadlocks": len(diagnostics["deadlock_times"]),
        "deadlock_times": diagnostics["deadlock_times"],
        "escape_time_s": diagnostics["escape_time_s"],
    }


def self_distance_series(robot, scenario, log) -> dict[str, np.ndarray]:
    """Per-tick distance [m] of the closest guarded module pair (``self_distance``);
    empty for a robot without guarded pairs."""
    pairs = ModulePairs(robot, safety=scenario.avoidance.self_safety)
    if not pairs.pairs:
        return {}
    closest, state = np.empty(len(log.t)), None
    for k, q in enumerate(log.q):
        state = robot.state(q, out=state)
        closest[k] = pairs.distances(state).distance.min()
    return {"self_distance": closest}


def self_distance_metrics(log, series) -> dict:
    """The closest approach of two guarded modules [m] and when [s] (none: no pairs)."""
    if "self_distance" not in series:
        return {}
    k = int(np.argmin(series["self_distance"]))
    return {"min_self_distance": float(series["self_distance"][k]),
            "min_self_distance_time_s": float(log.t[k])}


def guided_series(robot, scenario, log, q0) -> dict[str, np.ndarray]:
    """Extra per-tick series of a guided scenario (empty for the others)."""
    mode = scenario.control.mode
    if mode == "path_following":
        series = path_following_series(scenario, log, q0)
    elif mode == "collision_avoidance":
        series = avoidance_series(robot, build_world(scenario), log)
    else:
        return {}
    return series | self_distance_series(robot, scenario, log)


def guided_metrics(scenario, log, q0, diagnostics: dict, series) -> dict:
    """The metrics.json entries of a guided scenario (empty for the others)."""
    mode, dt = scenario.control.mode, 1.0 / scenario.simulation.control_hz
    if mode == "path_following":
        metrics = path_following_metrics(scenario, log, q0, diagnostics, series, dt)
    elif mode == "collision_avoidance":
        metrics = avoidance_metrics(log, diagnostics, series)
    else:
        return {}
    return metrics | self_distance_metrics(log, series)


def plot_context(scenario, q0) -> dict:
    """Path waypoints, obstacle geoms, R_o and the goal for the plots of a guided run."""
    mode = scenario.control.mode
    context = {"mode": mode}
    if mode == "path_following":
        context["waypoints"] = build_path(scenario, q0).waypoints
    elif mode == "collision_avoidance":
        world = build_world(scenario)
        context["obstacles"] = [g for o in world.obstacles for g in o.geoms]
        context["radius"] = scenario.avoidance.radius
        context["goal"] = np.asarray(scenario.avoidance.goal, dtype=float)
    return context
