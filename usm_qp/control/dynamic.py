"""Dynamic control of the base (thesis eq. 3.6-3.7) and a small pose loop for station keeping.

The dynamic controller turns a base velocity reference V_r (body frame, [v; w]) into the
commanded wrench

    tau_c = M11(q) a^b,   a^b = V_dot_r + K_p (V_r - V) + K_I int_0^t (V_r - V) dt

(eq. 3.6 without the unknown linearising term n, eq. 3.7 with the stabilising sign:
the thesis' tilde convention would make K_p destabilising as printed). M11 comes from
:class:`usm_qp.control.added_mass.BaseInertia` (CRBA plus added mass).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from usm_qp.errors import ConfigError


def _gain(name: str, value, size: int = 6) -> np.ndarray:
    g = np.broadcast_to(np.asarray(value, dtype=float), (size,)).copy()
    if not np.all(np.isfinite(g)) or np.any(g < 0.0):
        raise ConfigError(f"{name} must be finite and >= 0, got {value!r}")
    return g


class DynamicController:
    """Velocity-tracking base controller, thesis eq. 3.6-3.7 (stabilising sign).

    ``kp`` [1/s] and ``ki`` [1/s^2] are diagonals (6,) in [surge, sway, heave, roll,
    pitch, yaw]; ``integral_limit`` bounds each integrated velocity error [m, rad]
    (anti-windup while the thrusters saturate).
    """

    def __init__(self, kp=1.0, ki=0.0, integral_limit: float = 1.0):
        self.kp = _gain("dynamic controller kp", kp)
        self.ki = _gain("dynamic controller ki", ki)
        if not integral_limit > 0.0:
            raise ConfigError(f"integral_limit must be > 0, got {integral_limit}")
        self.integral_limit = float(integral_limit)
        self.integral = np.zeros(6)

    def reset(self) -> None:
        """Zero the integrator."""
        self.integral[:] = 0.0

    def acceleration(self, V: np.ndarray, V_r: np.ndarray, V_r_dot: np.ndarray,
                     dt: float) -> np.ndarray:
        """a^b of eq. 3.7 [m/s^2, rad/s^2]; integrates V_r - V over dt [s]."""
        error = V_r - V
        self.integral = np.clip(self.integral + error * dt, -self.integral_limit,
                                self.integral_limit)
        return V_r_dot + self.kp * error + self.ki * self.integral

    def wrench(self, M11: np.ndarray, V: np.ndarray, V_r: np.ndarray, V_r_dot: np.ndarray,
               dt: float) -> np.ndarray:
        """tau_c = M11 a^b (eq. 3.6) [N, N m], body frame."""
        return M11 @ self.acceleration(V, V_r, V_r_dot, dt)


class PoseLoop:
    """Outer kinematic loop: V_r = K log6(T_b^-1 T_d), saturated (station keeping).

    The body-frame twist that would carry the base to the desired pose in one second,
    scaled by ``gain`` (6,) [1/s] and limited to ``v_max`` [m/s] / ``w_max`` [rad/s].
    """

    def __init__(self, gain=0.5, v_max: float = 0.5, w_max: float = 0.5):
        self.gain = _gain("pose loop gain", gain)
        if not (v_max > 0.0 and w_max > 0.0):
            raise ConfigError("pose loop: v_max and w_max must be > 0")
        self.v_max, self.w_max = float(v_max), float(w_max)

    def reference(self, base: pin.SE3, desired: pin.SE3) -> np.ndarray:
        """V_r [v; w] in base axes from the base placement and the desired one."""
        V_r = self.gain * pin.log6(base.actInv(desired)).vector
        for part, limit in ((slice(0, 3), self.v_max), (slice(3, 6), self.w_max)):
            norm = np.linalg.norm(V_r[part])
            if norm > limit:
                V_r[part] *= limit / norm
        return V_r
