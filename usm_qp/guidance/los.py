"""3D waypoint line-of-sight guidance, WLOS (thesis section 4.1.1, eq. 4.1-4.6).

Waypoint switching rule: the guidance follows segment k until the base's along-track
position on it comes within ``switch_distance`` of the segment's end waypoint (a
"circle of acceptance" measured along the track, so a path that doubles back on itself
is never skipped), then moves to segment k+1; it never switches backwards. On the last
segment it keeps following the line past the final waypoint and reports ``finished``
once the along-track position passes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from usm_qp.errors import ConfigError
from usm_qp.guidance.path import WaypointPath

UPRIGHT_ROLL = np.pi  # thesis 4.1.1: zero roll for a z-down body in a z-up world


def los_vector(p_base: np.ndarray, a: np.ndarray, n: np.ndarray, lookahead: float) -> np.ndarray:
    """v_LOS = d + Delta n with d the shortest vector from the base to the line (eq. 4.1-4.2)."""
    rel = a - p_base
    d = rel - (rel @ n) * n
    return d + lookahead * n


def desired_rotation(v_los: np.ndarray) -> np.ndarray:
    """R_d^I = R_x(pi) R_z(psi) R_y(theta): x axis along v_LOS, zero roll (eq. 4.4).

    After the roll of pi about the inertial x axis, psi is the angle of v_LOS projected
    onto the new xy plane, and theta the angle between the twice-rotated x axis and v_LOS.
    """
    R_x = pin.utils.rotate("x", UPRIGHT_ROLL)
    v1 = R_x.T @ v_los
    psi = np.arctan2(v1[1], v1[0])
    theta = np.arctan2(-v1[2], np.hypot(v1[0], v1[1]))
    return R_x @ pin.utils.rotate("z", psi) @ pin.utils.rotate("y", theta)


@dataclass(frozen=True)
class GuidanceOutput:
    """One WLOS tick: body-frame base velocity reference V_r (eq. 4.6) and diagnostics."""

    V_ref: np.ndarray  # (6,) [u, v, w, p, q, r] in the base frame [m/s, rad/s]
    R_desired: np.ndarray  # R_d^I
    v_los: np.ndarray  # world frame [m]
    segment: int
    cross_track: float  # |d| [m]
    finished: bool


class LineOfSightGuidance:
    """WLOS guidance of the base frame along a waypoint path (thesis fig. 4.1, eq. 4.1-4.6).

    Reference rates come from the attitude error R~ = (R_b^I)^T R_d^I (eq. 4.5) as
    ``attitude_gain * log3(R~)``: to first order these are the Euler angles the thesis
    extracts from R~ (unit gain), but they stay well defined for large errors.
    """

    def __init__(self, path: WaypointPath, lookahead: float, surge_speed: float,
                 switch_distance: float = 1.0, attitude_gain: float = 1.0):
        for name, value in (("lookahead", lookahead), ("surge_speed", surge_speed)):
            if not np.isfinite(value) or value <= 0:
                raise ConfigError(f"guidance.{name} must be > 0, got {value}")
        if not np.isfinite(switch_distance) or switch_distance < 0:
            raise ConfigError(f"guidance.switch_distance must be >= 0, got {switch_distance}")
        if not np.isfinite(attitude_gain) or attitude_gain <= 0:
            raise ConfigError(f"guidance.attitude_gain must be > 0, got {attitude_gain}")
        self.path = path
        self.lookahead = float(lookahead)
        self.surge_speed = float(surge_speed)
        self.switch_distance = float(switch_distance)
        self.attitude_gain = float(attitude_gain)
        self.segment = 0

    def reset(self) -> None:
        self.segment = 0

    def _advance(self, p_base: np.ndarray) -> float:
        """Switch segments per the module rule; return the along-track position [m]."""
        while True:
            a, n, length = self.path.segment(self.segment)
            along = float((p_base - a) @ n)
            last = self.segment == self.path.n_segments - 1
            if last or along < length - self.switch_distance:
                return along
            self.segment += 1

    def update(self, p_base: np.ndarray, R_base: np.ndarray) -> GuidanceOutput:
        """Guidance for the base at position p_base (world) with orientation R_b^I."""
        p_base = np.asarray(p_base, dtype=float)
        along = self._advance(p_base)
        a, n, length = self.path.segment(self.segment)
        v = los_vector(p_base, a, n, self.lookahead)
        R_d = desired_rotation(v)
        omega = self.attitude_gain * pin.log3(R_base.T @ R_d)
        V_ref = np.r_[self.surge_speed, 0.0, 0.0, omega]
        last = self.segment == self.path.n_segments - 1
        rel = a - p_base
        cross = float(np.linalg.norm(rel - (rel @ n) * n))
        return GuidanceOutput(V_ref, R_d, v, self.segment, cross, last and along >= length)
