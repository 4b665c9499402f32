"""Per-module hydrodynamics for the MuJoCo USM, vectorised over modules (docs/hydrodynamics.md).

MuJoCo (option density 0) supplies rigid-body dynamics only; this module adds, per module
i, in one pass of numpy over all modules:

* **restoring forces**: buoyancy rho V_i g up at the centre of buoyancy, ``cb_offset`` above
  the centre of gravity (body -z when upright), V_i the module's displaced volume (the
  MJCF's ``volume_BODY`` numeric, or its collision geom's volume: docs/robot.md);
* **strip-theory (Morison) drag** on the velocity relative to the water: axial skin
  friction -1/2 rho C_f S_w |u| u (S_w = 2 pi r l), cross-flow drag -1/2 rho C_d (2 r)
  |v_perp| v_perp per unit length integrated with Gauss points along the module (which
  also yields pitch/yaw damping), nose drag -1/2 rho C_n pi r^2 |u| u on the leading end
  module, and roll damping (skin friction plus a linear term);
* the **added-mass** pieces that MuJoCo cannot hold in its isotropic body mass (see
  :mod:`usm_qp.simulation.simulator`): the weight of the extra mass put into the bodies is
  cancelled, and the surge over-count is removed with the previous acceleration.

Every coefficient and its source is in ``docs/hydrodynamics.md``.

:meth:`HydroModel.wrench` is the readable numpy form; the simulator's physics step runs
:func:`hydro_step`, the same sums compiled (numba) in one call that reads MuJoCo's body
arrays and writes ``xfrc_applied`` (a numpy pass is ~25 small calls, ~30 us, against a
MuJoCo step of ~8 us). tests/test_hydro.py checks the two equal.
"""

from __future__ import annotations

import numpy as np

from usm_qp.control.added_mass import AddedMassParams
from usm_qp.errors import SimulationError
from usm_qp.jit import jit
from usm_qp.params import F

GAUSS_X = np.array([-1.0, 1.0]) / np.sqrt(3.0)  # 2-point Gauss-Legendre on [-1, 1], weights 1


class HydroParams(AddedMassParams):
    """Hydrodynamic coefficients (docs/hydrodynamics.md gives the sources); the scenario's
    ``[hydrodynamics]`` table. The water density and the axial added mass (inherited from
    :class:`~usm_qp.control.added_mass.AddedMassParams`) are the controller's too."""

    error = SimulationError

    gravity: float = F(9.81, "gravitational acceleration [m/s^2]", ge=0.0)
    cb_offset: float = F(0.02, "centre of buoyancy above the centre of gravity [m]", ge=0.0)
    skin_friction: float = F(0.006, "axial skin-friction coefficient C_f on the wetted "
                             "area 2 pi r l [-]", ge=0.0)
    cross_flow: float = F(1.1, "cross-flow drag coefficient C_d of a circular cylinder, per "
                          "2 r of length [-]", ge=0.0)
    nose_drag: float = F(0.3, "nose drag coefficient C_n on the frontal area pi r^2 of the "
                         "leading end [-]", ge=0.0)
    roll_damping: float = F(0.1, "linear roll damping per metre of module [N m s/rad/m]",
                            ge=0.0)


def cross(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Row-wise cross product of (n, 3) arrays (faster than np.cross on small arrays)."""
    out = np.empty_like(a) if out is None else out
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    np.subtract(a1 * b2, a2 * b1, out=out[:, 0])
    np.subtract(a2 * b0, a0 * b2, out=out[:, 1])
    np.subtract(a0 * b1, a1 * b0, out=out[:, 2])
    return out


class HydroModel:
    """Hydrodynamic wrenches on n modules from MuJoCo body states (world frame, at each CM).

    ``lengths``, ``radii`` [m] and displaced ``volumes`` [m^3] are per module (in the
    caller's body order);
    ``front``/``tail`` are positions in that order of the modules whose free ends meet the
    flow when surging forward/backward; ``extra_mass`` (kg, per module) is the mass added to
    the MuJoCo bodies for the added mass, whose weight is cancelled here, and
    ``surge_correction`` (kg) is subtracted along each module's axis with the last
    acceleration (both from :mod:`usm_qp.simulation.simulator`).
    """

    def __init__(self, params: HydroParams, lengths, radii, volumes, front: int, tail: int,
                 extra_mass=None, surge_correction=None):
        p = params
        self.params = params
        n = len(lengths)
        lengths, radii, volumes = (np.asarray(x, dtype=float) for x in (lengths, radii, volumes))
        extra = np.zeros(n) if extra_mass is None else np.asarray(extra_mass, dtype=float)
        self.surge_correction = (np.zeros(n) if surge_correction is None
                                 else np.asarray(surge_correction, dtype=float))
        half = 0.5 * p.rho
        self.k_axial = half * p.skin_friction * 2.0 * np.pi * radii * lengths  # [N s^2/m^2]
        self.k_nose = half * p.nose_drag * np.pi * radii**2
        self.front, self.tail = front, tail
        # cross flow at Gauss points x_k = x_hat_k l / 2 with weights l / 2
        self.x_gauss = np.outer(lengths / 2.0, GAUSS_X)  # (n, 2) [m]
        self.a_gauss = self.x_gauss[:, 1]
        self.k_cross = half * p.cross_flow * 2.0 * radii * lengths / 2.0  # per Gauss point
        self.k_roll_lin = p.roll_damping * lengths
        # negated coefficients (drag opposes motion), shaped for the vectorised pass
        self.nk_axial = -self.k_axial
        self.nk_cross = -self.k_cross[:, None]
        self.nk_roll_lin = -self.k_roll_lin
        self.k_roll_quad = half * p.skin_friction * 2.0 * np.pi * radii * lengths * radii**3
        # world-frame vertical force: buoyancy of the displaced volume, and the cancelled
        # weight of the added mass put into the MuJoCo body
        self.buoyancy = p.rho * volumes * p.gravity  # [N]
        self.lift = self.buoyancy + extra * p.gravity
        self.h_buoyancy = p.cb_offset * self.buoyancy  # CB at (0, 0, -h): body z is down
        self._in = np.empty((n, 3, 2))  # work buffers: [v, w] in, [f, m] out
        self._out = np.empty((n, 3, 2))
        self.coefficients = np.ascontiguousarray(np.column_stack([  # rows of hydro_step
            self.nk_axial, self.k_nose, self.nk_cross[:, 0], self.a_gauss, self.nk_roll_lin,
            self.k_roll_quad, self.lift, self.h_buoyancy, self.surge_correction]))

    def wrench(self, xmat, v_cm, w, current, acc=None):
        """World-frame (force, torque) at each module CM, arrays of shape (n, 3) each.

        ``xmat`` (n, 9) are the module bodies' orientations (MuJoCo's ``xmat``: x along
        the module axis), ``v_cm``
        and ``w`` (n, 3) their CM and angular velocities in world axes, ``current`` the
        water velocity (3,) [m/s], ``acc`` the CM accelerations (n, 3) of the last step for
        the surge correction (or None).
        """
        R = xmat.reshape(-1, 3, 3)  # world from module
        vin, out = self._in, self._out
        np.subtract(v_cm, current, out=vin[:, :, 0])  # CM velocity through the water
        vin[:, :, 1] = w
        local = R.transpose(0, 2, 1) @ vin  # (n, 3, 2): [v, w] in module axes
        f = self._drag(local, out)
        if acc is not None:
            f[:, 0] += self.surge_correction * np.einsum("ij,ij->i", acc, R[:, :, 0])
        world = R @ out
        force, torque = world[:, :, 0], world[:, :, 1]
        force[:, 2] += self.lift
        # buoyancy at the CB, r_cb = R (0, 0, -h): torque += r_cb x (0, 0, B)
        torque[:, 0] -= self.h_buoyancy * R[:, 1, 2]
        torque[:, 1] += self.h_buoyancy * R[:, 0, 2]
        return force, torque

    def _drag(self, local: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Drag and damping in module axes into ``out`` (n, 3, 2) = [f, m]; returns f."""
        u = local[:, 0, 0]
        f, m = out[:, :, 0], out[:, :, 1]
        # axial skin friction and nose drag on the leading end
        f[:, 0] = self.nk_axial * np.abs(u) * u
        if u[self.front] > 0.0:
            f[self.front, 0] -= self.k_nose[self.front] * u[self.front] ** 2
        if u[self.tail] < 0.0:
            f[self.tail, 0] += self.k_nose[self.tail] * u[self.tail] ** 2
        # cross flow at the Gauss points x = -/+ a: v_perp(x) = (v + r x, w - q x)
        a = self.a_gauss
        vy = local[:, 1, 0:1] + local[:, 2, 1:2] * self.x_gauss
        vz = local[:, 2, 0:1] - local[:, 1, 1:2] * self.x_gauss
        ks = self.nk_cross * np.hypot(vy, vz)
        fy, fz = ks * vy, ks * vz
        f[:, 1] = fy[:, 0] + fy[:, 1]
        f[:, 2] = fz[:, 0] + fz[:, 1]
        m[:, 1] = a * (fz[:, 0] - fz[:, 1])  # -sum x fz
        m[:, 2] = a * (fy[:, 1] - fy[:, 0])  # sum x fy
        p_rate = local[:, 0, 1]
        m[:, 0] = (self.nk_roll_lin - self.k_roll_quad * np.abs(p_rate)) * p_rate
        return f


@jit
def hydro_step(cvel, xipos, xmat, com, current, elapsed, coefficients, front, tail,
               v_prev, acc, xfrc):
    """:meth:`HydroModel.wrench` compiled, on MuJoCo's body arrays, into ``xfrc`` (n, 6).

    ``cvel`` (n, 6) [w; v at ``com``], ``xipos`` (n, 3) CM positions, ``xmat`` (n, 9)
    orientations, ``com`` (3,) the root's subtree CM (MuJoCo's ``cvel`` reference
    point), ``current`` (3,) [m/s]; ``coefficients`` is ``HydroModel.coefficients``.
    The CM velocities v = v_com + w x (xipos - com) update ``v_prev`` (n, 3), and, when
    ``elapsed`` [s] > 0, the accelerations ``acc`` = (v - v_prev) / elapsed used by the
    surge correction. Writes [force; torque] (world axes, at each CM) into ``xfrc``.
    """
    for i in range(cvel.shape[0]):
        wx, wy, wz = cvel[i, 0], cvel[i, 1], cvel[i, 2]
        rx, ry, rz = xipos[i, 0] - com[0], xipos[i, 1] - com[1], xipos[i, 2] - com[2]
        v = (cvel[i, 3] + (wy * rz - wz * ry), cvel[i, 4] + (wz * rx - wx * rz),
             cvel[i, 5] + (wx * ry - wy * rx))
        for k in range(3):
            if elapsed > 0.0:
                acc[i, k] = (v[k] - v_prev[i, k]) / elapsed
            v_prev[i, k] = v[k]
        R = xmat[i]  # row-major: R[3 a + b] = (world from module)[a, b]
        c = coefficients[i]
        rel = (v[0] - current[0], v[1] - current[1], v[2] - current[2])
        # [v, w] in module axes: R^T rel, R^T w
        u = R[0] * rel[0] + R[3] * rel[1] + R[6] * rel[2]
        vy = R[1] * rel[0] + R[4] * rel[1] + R[7] * rel[2]
        vz = R[2] * rel[0] + R[5] * rel[1] + R[8] * rel[2]
        p = R[0] * wx + R[3] * wy + R[6] * wz
        q = R[1] * wx + R[4] * wy + R[7] * wz
        r = R[2] * wx + R[5] * wy + R[8] * wz
        fx = c[0] * abs(u) * u  # axial skin friction, nose drag on the leading end
        if i == front and u > 0.0:
            fx -= c[1] * u * u
        if i == tail and u < 0.0:
            fx += c[1] * u * u
        a = c[3]  # cross flow at the Gauss points x = -a, +a
        vy0, vz0 = vy - r * a, vz + q * a
        vy1, vz1 = vy + r * a, vz - q * a
        k0, k1 = c[2] * np.hypot(vy0, vz0), c[2] * np.hypot(vy1, vz1)
        fy0, fz0, fy1, fz1 = k0 * vy0, k0 * vz0, k1 * vy1, k1 * vz1
        fy, fz = fy0 + fy1, fz0 + fz1
        mx = (c[4] - c[5] * abs(p)) * p
        my, mz = a * (fz0 - fz1), a * (fy1 - fy0)
        fx += c[8] * (acc[i, 0] * R[0] + acc[i, 1] * R[3] + acc[i, 2] * R[6])
        for k in range(3):  # world axes: R f, R m
            xfrc[i, k] = R[3 * k] * fx + R[3 * k + 1] * fy + R[3 * k + 2] * fz
            xfrc[i, 3 + k] = R[3 * k] * mx + R[3 * k + 1] * my + R[3 * k + 2] * mz
        xfrc[i, 2] += c[6]  # buoyancy and the cancelled added-mass weight
        xfrc[i, 3] -= c[7] * R[5]  # buoyancy couple at the CB, R (0, 0, -h)
        xfrc[i, 4] += c[7] * R[2]
