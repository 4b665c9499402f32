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
