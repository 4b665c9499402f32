"""Configuration guidance law: where to put the front and rear ends (thesis eq. 4.7-4.9).

The base-frame x axis e_1 is rotated towards the LOS vector by a fraction c_f (the curve
factor) of the angle gamma between them; the front reference is L_f e_1 rotated by
+c_f gamma, the rear reference -L_r e_1 rotated by -c_f gamma, so both ends point
towards the path (thesis fig. 4.7-4.8). Rotations use Pinocchio's AngleAxis.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from usm_qp.checks import as_float
from usm_qp.errors import GuidanceError

PARALLEL_TOL = 1e-9  # |e_1 x v| below this: LOS along the body, no bending
_E1 = np.array([1.0, 0.0, 0.0])  # the base frame's x axis
_E1.setflags(write=False)


def end_references(p_base: np.ndarray, R_base: np.ndarray, v_los_world: np.ndarray,
                   curve_factor: float, front_length: float, rear_length: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """World-frame references p_f,d and p_r,d for the front and rear ends (eq. 4.7-4.9)."""
    curve_factor = as_float(curve_factor, "end_references: curve_factor", ge=0.0, le=1.0,
                            error=GuidanceError)
    e1 = _E1
    v = R_base.T @ np.asarray(v_los_world, dtype=float)  # LOS vector in the base frame
    k = np.array([0.0, -v[2], v[1]])  # eq. 4.7: e_1 x v (np.cross costs ~10 us)
    k_norm = math.sqrt(k @ k)  # np.linalg.norm's sqrt(k . k), without its overhead
    w_front, w_rear = front_length * e1, -rear_length * e1
    if k_norm > PARALLEL_TOL * max(math.sqrt(v @ v), 1.0):
        gamma = np.arctan2(k_norm, e1 @ v)
        k_bar = k / k_norm  # eq. 4.8 (normalised rotation axis)
        w_front = pin.AngleAxis(curve_factor * gamma, k_bar).matrix() @ w_front  # eq. 4.9
        w_rear = pin.AngleAxis(-curve_factor * gamma, k_bar).matrix() @ w_rear
    return p_base + R_base @ w_front, p_base + R_base @ w_rear
