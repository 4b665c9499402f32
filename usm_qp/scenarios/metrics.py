"""Run metrics (SPEC section 8): timing, thrust, saturation, memory, and per-scenario figures."""

from __future__ import annotations

import resource
import sys

import numpy as np
import pinocchio as pin

from usm_qp.control.controllers import TIMING_PARTS
from usm_qp.kinematics.robot import UPRIGHT_QUAT_XYZW
from usm_qp.simulation.runner import RunLog

_UPRIGHT = pin.Quaternion(UPRIGHT_QUAT_XYZW).toRotationMatrix()


def peak_rss_mb() -> float:
    """Peak resident memory of this process [MB]."""
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss / (1024.0 * 1024.0) if sys.platform == "darwin" else rss / 1024.0


def attitude_from_upright(q: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw [deg] of the base relative to upright (thesis 4.1.1)."""
    R = pin.Quaternion(np.asarray(q[3:7])).normalized().toRotationMatrix()
    return np.degrees(pin.rpy.matrixToRpy(_UPRIGHT.T @ R))


def compute_metrics(scenario, log: RunLog, q0: np.ndarray, target: pin.SE3 | None) -> dict:
    """metrics.json content: the common figures plus those of the scenario's control mode."""
    dt = 1.0 / scenario.simulation.control_hz
    total = log.timing.sum(axis=1) * 1e6
    metrics = {
        "scenario": scenario.name,
        "allocation": scenario.allocation.method,
        "solver": scenario.allocation.solver,
        "resolution": scenario.resolution,
        "duration_s": float(len(log.t) * dt),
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
    mode = scenario.control.mode
    if mode == "none":
        depth = log.q[:, 2] - q0[2]
        roll = np.array([attitude_from_upright(q)[0] for q in log.q[-1:]])
        metrics["depth_drift_m"] = float(np.max(np.abs(depth)))
        metrics["final_roll_deg"] = float(abs(roll[-1]))
    elif mode == "open_loop":
        metrics["final_surge_speed_mps"] = float(log.zeta[-1, 0])
    elif target is not None:
        error = np.linalg.norm(log.q[:, :3] - target.translation, axis=1)
        metrics["position_error_max_m"] = float(error.max())
        metrics["position_error_final_m"] = float(error[-1])
        metrics["mean_wrench_error"] = float(np.nanmean(log.wrench_error))
    return metrics


def solver_fallback_metrics(controller) -> dict:
    """``solver_fallbacks``: rejected attempts of the resolution's fallback chain and the
    allocator's QP failures that fell back to pinv + clip (docs/reliability.md)."""
    resolution = getattr(controller, "resolution", None)
    counts = getattr(resolution, "fallback_counts", {})
    by_reason, by_backend = {}, {}
    for (backend, reason), n in sorted(counts.items()):
        by_reason[reason] = by_reason.get(reason, 0) + n
        by_backend[backend] = by_backend.get(backend, 0) + n
    allocator = getattr(controller, "allocator", None)
    allocation = dict(sorted(getattr(allocator, "fallbacks", {}).items()))
    return {"count": int(sum(counts.values())), "by_reason": by_reason,
            "by_backend": by_backend,
            "solved_by": dict(sorted(getattr(resolution, "solved_by", {}).items())),
            "allocation_count": int(sum(allocation.values())), "allocation": allocation}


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


def reliability_metrics(scenario, log: RunLog, controller, series: dict) -> dict:
    """metrics.json entries of docs/reliability.md: solver fallbacks, thruster failure."""
    metrics = {}
    if hasattr(controller, "resolution") or hasattr(controller, "allocator"):
        metrics["solver_fallbacks"] = solver_fallback_metrics(controller)
    if scenario.faults.thrusters:
        metrics.update(thruster_failure_metrics(scenario, log, series))
    return metrics
