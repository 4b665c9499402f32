"""Metrics and time series of the guided scenarios (thesis ch. 5, SPEC section 8).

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
"""

from __future__ import annotations

import numpy as np

from usm_qp.guidance import LineOfSightGuidance

CONVERGED_M = 0.1  # [m] deviation below which the base counts as on the path
STEADY_WINDOW_S = 10.0  # [s]
STEADY_MIN_DWELL_S = 20.0  # [s]


def replay_segments(guidance: LineOfSightGuidance, positions: np.ndarray) -> np.ndarray:
    """The segment the WLOS rule selects at each logged base position."""
    replay = LineOfSightGuidance(guidance.path, guidance.lookahead, guidance.surge_speed,
                                 guidance.switch_distance, guidance.attitude_gain)
    eye = np.eye(3)
    return np.array([replay.update(p, eye).segment for p in positions])


def path_following_series(controller, log) -> dict[str, np.ndarray]:
    """Per-tick deviation [m] and active segment."""
    positions = log.q[:, :3]
    return {"path_deviation": controller.guidance.path.distance(positions),
            "segment": replay_segments(controller.guidance, positions)}


def path_following_metrics(controller, log, series, dt: float, spiral: bool) -> dict:
    dev, seg = series["path_deviation"], series["segment"]
    window, dwell = int(round(STEADY_WINDOW_S / dt)), int(round(STEADY_MIN_DWELL_S / dt))
    per_segment = {}
    for k in np.unique(seg):
        ticks = np.flatnonzero(seg == k)
        if len(ticks) >= dwell:
            per_segment[int(k)] = float(dev[ticks[-window:]].mean())
    converged = np.flatnonzero(dev < CONVERGED_M)
    path = controller.guidance.path
    finished = bool(controller.last_guidance is not None and controller.last_guidance.finished)
    metrics = {
        "path_deviation_integral": float(dev.sum() * dt),  # [m s]
        "path_deviation_final_m": float(dev[-1]),
        "steady_state_deviation": (per_segment[max(per_segment)] if per_segment else None),
        "steady_state_deviation_per_segment": {str(k): v for k, v in per_segment.items()},
        "max_deviation_after_convergence": (float(dev[converged[0]:].max())
                                            if converged.size else None),
        "path_finished": finished,
        "path_length_m": path.length,
        "configuration_controller": controller.configuration is not None,
    }
    if spiral:
        metrics["dock_error_m"] = float(np.linalg.norm(log.q[-1, :3] - path.waypoints[-1]))
    return metrics


def avoidance_series(robot, controller, log) -> dict[str, np.ndarray]:
    """Per-tick distance [m] of each CAP and of the closest module to any obstacle."""
    world = controller.world
    names = world.colliders(robot).names
    caps = [n for n in names if n.startswith("cap_")]
    modules = [n for n in names if n.startswith("module_")]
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


def avoidance_metrics(controller, log, series) -> dict:
    contact = log.contacts > 0
    events = int(contact[0]) + int(np.sum(contact[1:] & ~contact[:-1]))
    per_point = {k.removeprefix("distance_"): float(v.min()) for k, v in series.items()
                 if k.startswith("distance_cap_")}
    return {
        "min_distance": min(per_point.values()),
        "min_distance_per_point": per_point,
        "min_distance_whole_body": float(series["distance_whole_body"].min()),
        "collisions": events,
        "goal_reached": controller.reached_at is not None,
        "time_to_goal": controller.reached_at,
        "avoidance_form": controller.params.form,
        "radius": controller.params.radius,
        "deadlocks": int(controller.deadlocks),
        "deadlock_times": [float(t) for t in controller.deadlock_times],
        "escape_time_s": float(controller.escape_time),
    }


def guided_series(robot, scenario, log, controller) -> dict[str, np.ndarray]:
    """Extra per-tick series of a guided scenario (empty for the others)."""
    mode = scenario.control.mode
    if mode == "path_following":
        return path_following_series(controller, log)
    if mode == "collision_avoidance":
        return avoidance_series(robot, controller, log)
    return {}


def guided_metrics(scenario, log, controller, series) -> dict:
    """The metrics.json entries of a guided scenario (empty for the others)."""
    mode, dt = scenario.control.mode, 1.0 / scenario.simulation.control_hz
    if mode == "path_following":
        return path_following_metrics(controller, log, series, dt,
                                      spiral=scenario.guidance.path == "spiral")
    if mode == "collision_avoidance":
        return avoidance_metrics(controller, log, series)
    return {}
