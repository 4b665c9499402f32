"""Run metrics: timing, thrust, saturation, memory, and per-scenario figures.

What a metric needs from the controller comes from its ``diagnostics()`` record (the
controller protocol of :mod:`usm_qp.control.controllers`); everything else from the
scenario and the logged time series.
"""

from __future__ import annotations

import resource
import sys

import numpy as np
import pinocchio as pin

from usm_qp.control.controllers import TIMING_PARTS
from usm_qp.kinematics.robot import UPRIGHT_QUAT_XYZW
from usm_qp.simulation.runner import STOPPED_BY_CONTROLLER, RunLog

_UPRIGHT = pin.Quaternion(UPRIGHT_QUAT_XYZW).toRotationMatrix()


def peak_rss_mb() -> float:
    """Peak resident memory of this process [MB]."""
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss / (1024.0 * 1024.0) if sys.platform == "darwin" else rss / 1024.0


def attitude_from_upright(q: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw [deg] of the base relative to upright (thesis 4.1.1)."""
    R = pin.Quaternion(np.asarray(q[3:7])).normalized().toRotationMatrix()
    return np.degrees(pin.rpy.matrixToRpy(_UPRIGHT.T @ R))


def _mode_metrics(mode: str, log: RunLog, q0: np.ndarray, diagnostics: dict) -> dict:
    """Drift, open-loop and station-keeping figures."""
    if mode == "none":
        depth = log.q[:, 2] - q0[2]
        return {"depth_drift_m": float(np.max(np.abs(depth))),
                "final_roll_deg": float(abs(attitude_from_upright(log.q[-1])[0]))}
    if mode == "open_loop":
        return {"final_surge_speed_mps": float(log.zeta[-1, 0])}
    if "target_position" in diagnostics:
        error = np.linalg.norm(log.q[:, :3] - np.asarray(diagnostics["target_position"]),
                               axis=1)
        return {"position_error_max_m": float(error.max()),
                "position_error_final_m": float(error[-1]),
                "mean_wrench_error": float(np.nanmean(log.wrench_error))}
    return {}


def stopped_by(mode: str, log: RunLog) -> str:
    """Why the run ended: ``"duration"`` (it ran its whole duration), ``"goal"`` (the
    collision-avoidance controller reached its goal), ``"path_end"`` (path following
    reached the end of its path), ``"controller"`` (another controller said it was done),
    or the name of the on-tick callback that ended it (``"viewer"``: the window was
    closed; ``"interrupt"``: Ctrl-C in ``usm-qp run``)."""
    if log.stopped_by is None:
        return "duration"
    if log.stopped_by == STOPPED_BY_CONTROLLER:
        return {"collision_avoidance": "goal", "path_following": "path_end"}.get(
            mode, STOPPED_BY_CONTROLLER)
    return log.stopped_by


def compute_metrics(scenario, log: RunLog, q0: np.ndarray, diagnostics: dict) -> dict:
    """metrics.json content: the common figures plus those of the scenario's control mode."""
    dt = 1.0 / scenario.simulation.control_hz
    total = log.timing.sum(axis=1) * 1e6
    metrics = {
        "scenario": scenario.name,
        "allocation": scenario.allocation.method,
        "solver": scenario.allocation.solver,
        "resolution": scenario.resolution,
        "duration_s": float(len(log.t) * dt),
        "stopped_by": stopped_by(scenario.control.mode, log),
        "realtime_factor": float(len(log.t) * dt / log.wall_s),
        "controller_time_us": {
            "median": float(np.median(total)),
            "p95": float(np.percentile(total, 95)),
            "split": {p: float(np.median(log.timing[:, i]) * 1e6)
                      for i, p in enumerate(TIMING_PARTS)},
        },
        "thrust_integral": float(np.abs(log.thrust).sum() * dt),  # [N s]
        "saturation_fraction": float(np.mean(log.saturated)),
        "peak_rss_mb": peak_rss_mb(),
    }
    return metrics | _mode_metrics(scenario.control.mode, log, q0, diagnostics)


def solver_fallback_metrics(diagnostics: dict) -> dict:
    """``solver_fallbacks``: rejected attempts of the resolution's fallback chain (per
    reason and back-end) and the entry that answered each tick, the ticks whose levels
    were degraded (per reason, with or without a chain), and the allocator's QP failures
    that fell back to pinv + clip (docs/reliability.md)."""
    resolution = diagnostics.get("resolution") or {}
    rejected = resolution.get("fallbacks", {})  # back-end -> reason -> rejected attempts
    by_reason, by_backend = {}, {}
    for backend, reasons in sorted(rejected.items()):
        for reason, n in sorted(reasons.items()):
            by_reason[reason] = by_reason.get(reason, 0) + n
            by_backend[backend] = by_backend.get(backend, 0) + n
    allocation = diagnostics.get("allocation") or {}
    return {"count": int(sum(by_backend.values())), "by_reason": by_reason,
            "by_backend": by_backend, "solved_by": resolution.get("answered_by", {}),
            "degraded_ticks": resolution.get("degraded_ticks", 0),
            "degraded_by_reason": resolution.get("degraded_by_reason", {}),
            "allocation_count": allocation.get("fallback_count", 0),
            "allocation": allocation.get("fallbacks", {})}


def thruster_failure_metrics(scenario, log: RunLog, series: dict) -> dict:
    """``thruster_failure``: failed thrusters, their largest thrust after the failure;
    for path following also the mean path deviation [m] before / after it (top level)."""
    f = scenario.faults
    after = log.t >= f.time_s - 1e-9
    failed = [j - 1 for j in f.thrusters]
    out = {"failed_thrusters": list(f.thrusters), "failure_time_s": f.time_s,
           "failure_mode": f.mode,
           "failed_thrust_after_failure_max_n": (float(np.abs(log.thrust[after][:, failed]).max())
                                                 if after.any() else None)}
    dev = series.get("path_deviation")
    if dev is not None:
        def mean(mask):
            return float(dev[mask].mean()) if mask.any() else None

        def peak(mask):
            return float(dev[mask].max()) if mask.any() else None
        out |= {"deviation_before_failure_max_m": peak(~after),
                "deviation_after_failure_max_m": peak(after)}
        return {"thruster_failure": out, "deviation_before_failure_mean_m": mean(~after),
                "deviation_after_failure_mean_m": mean(after)}
    return {"thruster_failure": out}


def reliability_metrics(scenario, log: RunLog, diagnostics: dict, series: dict) -> dict:
    """metrics.json entries of docs/reliability.md: solver fallbacks, thruster failure."""
    metrics = {}
    if "resolution" in diagnostics or "allocation" in diagnostics:
        metrics["solver_fallbacks"] = solver_fallback_metrics(diagnostics)
    if scenario.faults.thrusters:
        metrics.update(thruster_failure_metrics(scenario, log, series))
    return metrics
