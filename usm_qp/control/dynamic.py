"""Dynamic control of the base (thesis eq. 3.6-3.7) and a small pose loop for station keeping.

The dynamic controller turns a base velocity reference V_r (body frame, [v; w]) into the
commanded wrench

    tau_c = M11(q) a^b,   a^b = V_dot_r + K_p (V_r - V) + K_I int_0^t (V_r - V) dt

(eq. 3.6 without the unknown linearising term n, eq. 3.7 with the stabilising sign:
the thesis' tilde convention would make K_p destabilising as printed). M11 comes from
:class:`usm_qp.control.added_mass.BaseInertia` (CRBA plus added mass).

Each takes its parameter object (:class:`DynamicParams`, :class:`PoseParams`), which is
also the scenario table ``[control.dynamic]`` (and the gains of ``[control.pose]``). Gains
are six numbers in [surge, sway, heave, roll, pitch, yaw] order; one number is repeated.
"""

from __future__ import annotations

import numbers

import numpy as np
import pinocchio as pin
from pydantic import field_validator

from usm_qp.checks import clip_into
from usm_qp.errors import ControlError
from usm_qp.params import F, Params

Vec6 = tuple[float, float, float, float, float, float]
# V_dot_r of eq. 3.7 where the reference's rate is not modelled (path following's LOS
# reference, collision avoidance's IK references, both recomputed tick by tick)
NO_ACCELERATION = np.zeros(6)
NO_ACCELERATION.setflags(write=False)


def _six(value):
    """One gain for all six axes: a number is repeated (bools are left to be refused)."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_):
        return (value,) * 6
    return value


def _nonnegative(value: tuple) -> tuple:
    if any(v < 0.0 for v in value):
        raise ValueError(f"every gain must be >= 0, got {list(value)}")
    return value


class DynamicParams(Params):
    """Gains of the dynamic controller, thesis eq. 3.6-3.7 (stabilising sign)."""

    error = ControlError

    kp: Vec6 = F((1.0,) * 6, "K_p per [surge, sway, heave, roll, pitch, yaw] [1/s]")
    ki: Vec6 = F((0.25,) * 6, "K_I per axis [1/s^2]")
    integral_limit: float = F(1.0, "bound of each integrated velocity error [m, rad]", gt=0.0)

    _broadcast = field_validator("kp", "ki", mode="before")(_six)

    _gains = field_validator("kp", "ki")(_nonnegative)


class PoseParams(Params):
    """Gains and limits of the station-keeping pose loop V_r = K log6(T_b^-1 T_d)."""

    error = ControlError

    gain: Vec6 = F((0.5,) * 6, "pose loop gains [1/s]")
    v_max: float = F(0.5, "linear velocity limit [m/s]", gt=0.0)
    w_max: float = F(0.5, "angular velocity limit [rad/s]", gt=0.0)

    _broadcast = field_validator("gain", mode="before")(_six)

    _gains = field_validator("gain")(_nonnegative)


def _params(value, kind: type[Params], owner: str, fields: dict):
    """``value`` (a ``kind`` or None: the defaults) with the keyword ``fields`` applied."""
    if value is None:
        return kind(**fields)
    if not isinstance(value, kind):
        raise ControlError(f"{owner}: params must be a {kind.__name__}, got "
                           f"{type(value).__name__}")
    return value.replace(**fields) if fields else value


class DynamicController:
    """Velocity-tracking base controller, thesis eq. 3.6-3.7 (stabilising sign).

    ``params.kp`` [1/s] and ``params.ki`` [1/s^2] are the diagonals of K_p and K_I;
    ``params.integral_limit`` bounds each integrated velocity error [m, rad] (anti-windup
    while the thrusters saturate). Keyword fields (``DynamicController(kp=2.0)``) are
    applied to ``params`` (or to the defaults).
    """

    def __init__(self, params: DynamicParams | None = None, **fields):
        self.params = _params(params, DynamicParams, "DynamicController", fields)
        self.kp = np.array(self.params.kp)
        self.ki = np.array(self.params.ki)
        self.integral_limit = self.params.integral_limit
        self.integral = np.zeros(6)

    def reset(self) -> None:
        """Zero the integrator."""
        self.integral[:] = 0.0

    def acceleration(self, V: np.ndarray, V_r: np.ndarray, V_r_dot: np.ndarray,
                     dt: float) -> np.ndarray:
        """a^b of eq. 3.7 [m/s^2, rad/s^2]; integrates V_r - V over dt [s]."""
        error = V_r - V
        integral = self.integral + error * dt
        limit = self.integral_limit
        self.integral = clip_into(integral, -limit, limit)  # anti-windup: +-integral_limit
        return V_r_dot + self.kp * error + self.ki * self.integral

    def wrench(self, M11: np.ndarray, V: np.ndarray, V_r: np.ndarray, V_r_dot: np.ndarray,
               dt: float) -> np.ndarray:
        """tau_c = M11 a^b (eq. 3.6) [N, N m], body frame."""
        return M11 @ self.acceleration(V, V_r, V_r_dot, dt)


class PoseLoop:
    """Outer kinematic loop: V_r = K log6(T_b^-1 T_d), saturated (station keeping).

    The body-frame twist that would carry the base to the desired pose in one second,
    scaled by ``params.gain`` (6,) [1/s] and limited to ``v_max`` [m/s] / ``w_max`` [rad/s];
    keyword fields are applied to ``params`` (or to the defaults).
    """

    def __init__(self, params: PoseParams | None = None, **fields):
        self.params = _params(params, PoseParams, "PoseLoop", fields)
        self.gain = np.array(self.params.gain)
        self.v_max, self.w_max = self.params.v_max, self.params.w_max

    def reference(self, base: pin.SE3, desired: pin.SE3) -> np.ndarray:
        """V_r [v; w] in base axes from the base placement and the desired one."""
        V_r = self.gain * pin.log6(base.actInv(desired)).vector
        for part, limit in ((slice(0, 3), self.v_max), (slice(3, 6), self.w_max)):
            norm = np.linalg.norm(V_r[part])
            if norm > limit:
                V_r[part] *= limit / norm
        return V_r
