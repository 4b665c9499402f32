"""Configuration guidance law: where to put the front and rear ends (thesis eq. 4.7-4.9).

The base-frame x axis e_1 is rotated towards the LOS vector by a fraction c_f (the curve
factor) of the angle gamma between them; the front reference is L_f e_1 rotated by
+c_f gamma, the rear reference -L_r e_1 rotated by -c_f gamma, so both ends point
towards the path (thesis fig. 4.7-4.8). Both rotations are about an axis normal to e_1,
so they are written out (Rodrigues' formula with k_bar . e_1 = 0).
"""

from __future__ import annotations

import math

import numpy as np

from usm_qp.checks import as_float
from usm_qp.errors import GuidanceError

PARALLEL_TOL = 1e-9  # |e_1 x v| below this: LOS along the body, no bending


def end_references(p_base: np.ndarray, R_base: np.ndarray, v_los_world: np.ndarray,
                   curve_factor: float, front_length: float, rear_length: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """World-frame references p_f,d and p_r,d for the front and rear ends (eq. 4.7-4.9)."""
    curve_factor = as_float(curve_factor, "end_references: curve_factor", ge=0.0, le=1.0,
                            error=GuidanceError)
    v = R_base.T @ np.asarray(v_los_world, dtype=float)  # LOS vector in the base frame
    vy, vz = float(v[1]), float(v[2])
    k_norm = math.sqrt(vz * vz + vy * vy)  # |k|, k = e_1 x v = (0, -v_z, v_y) (eq. 4.7)
    if k_norm > PARALLEL_TOL * max(math.sqrt(v @ v), 1.0):
        # eq. 4.8-4.9 written out: e_1 rotated by phi about k_bar = k / |k| (which is
        # normal to e_1) is cos(phi) e_1 + sin(phi) (k_bar x e_1), k_bar x e_1 = (0, v_y,
        # v_z) / |k|; the front end turns by +c_f gamma, the rear end by -c_f gamma
        phi = curve_factor * math.atan2(k_norm, float(v[0]))
        c, s = math.cos(phi), math.sin(phi) / k_norm
        ends = np.array([[front_length * c, front_length * s * vy, front_length * s * vz],
                         [-rear_length * c, rear_length * s * vy, rear_length * s * vz]])
    else:  # the LOS along the body: both ends on the x axis
        ends = np.array([[front_length, 0.0, 0.0], [-rear_length, 0.0, 0.0]])
    p_f, p_r = p_base + ends @ R_base.T  # p_b + R_b^I w for both ends at once
    return p_f, p_r
