"""Added mass of the USM modules (Schjolberg & Fossen 1994), shared by the dynamic
controller's M11 (thesis eq. 3.6) and the simulator, so that both use one model.

Each module is a cylinder of length l and radius r with displaced volume V; its added
mass about its centre, in module axes (x forward, y starboard, z down), is diagonal:

    M_A,i = diag(k rho V, rho pi r^2 l, rho pi r^2 l, 0, rho pi r^2 l^3 / 12, rho pi r^2 l^3 / 12)

(strip theory for a slender cylinder: the 2D cross-flow added mass rho pi r^2 per unit
length, integrated for translation and, weighted by x^2, for pitch and yaw; the axial
term is a fraction k = ``axial_added_mass`` of the displaced water, 0.1 by the usual
engineering estimate, which is 0.1 m for a neutrally buoyant module; roll has none for a
circular section). :class:`AddedMassParams` holds rho and k; the simulator's
:class:`~usm_qp.simulation.hydrodynamics.HydroParams` extends it, so one parameter
object configures both.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from usm_qp.errors import ControlError
from usm_qp.kinematics.robot import Module, Robot
from usm_qp.params import F, Params

RHO_WATER = 1026.0  # [kg/m^3]
AXIAL_ADDED_MASS = 0.1  # [-] surge added mass per displaced water mass


class AddedMassParams(Params):
    """Water density and the axial added-mass fraction of the module model above."""

    error = ControlError

    rho: float = F(RHO_WATER, "water density [kg/m^3] (sea water)", gt=0.0)
    axial_added_mass: float = F(AXIAL_ADDED_MASS, "surge added mass of a module as a "
                                "fraction of its displaced water rho V [-]", ge=0.0, le=1.0)


def _params(params, what: str) -> AddedMassParams:
    """``params`` (AddedMassParams or a subclass such as HydroParams), or the defaults."""
    if params is None:
        return AddedMassParams()
    if not isinstance(params, AddedMassParams):
        raise ControlError(f"{what}: params must be AddedMassParams or HydroParams (rho, "
                           f"axial_added_mass), got {type(params).__name__}")
    return params


def _module(module, what: str) -> Module:
    if not isinstance(module, Module):
        raise ControlError(f"{what}: module must be a robot module (Robot.modules), got "
                           f"{type(module).__name__}")
    return module


def module_added_mass(module: Module, params: AddedMassParams | None = None) -> np.ndarray:
    """Diagonal of M_A,i [kg, kg, kg, kg m^2, kg m^2, kg m^2] about the module centre."""
    module = _module(module, "module_added_mass")
    p = _params(params, "module_added_mass")
    cross = p.rho * np.pi * module.radius**2 * module.length
    rot = cross * module.length**2 / 12.0
    return np.array([p.axial_added_mass * (p.rho * module.volume), cross, cross, 0.0, rot, rot])


def added_mass_table(modules: Sequence[Module],
                     params: AddedMassParams | None = None) -> np.ndarray:
    """(n_modules, 6) diagonals of every module's added mass, in module order."""
    if not isinstance(modules, Sequence) or isinstance(modules, str):
        raise ControlError(f"added_mass_table: modules must be a list of robot modules "
                           f"(Robot.modules), got {type(modules).__name__}")
    for m in modules:
        _module(m, "added_mass_table: modules")
    params = _params(params, "added_mass_table")
    return np.array([module_added_mass(m, params) for m in modules]).reshape(-1, 6)


class BaseInertia:
    """M11(q) of thesis eq. 3.6: the base 6 x 6 block of the system inertia, added mass included.

    The added mass of each module splits into a rigid-body part, the cross-flow mass
    m_c = rho pi r^2 l at the centre with inertia diag(0, I_r, I_r), and an axial
    correction c = k rho V - m_c along the module axis. The rigid part goes into a copy of
    the Pinocchio model, so one CRBA gives M_dry + M_rigid; the correction adds
    sum_i c_i j_i^T j_i with j_i = x_i^T J_c,i (the axial row of the module-centre
    Jacobian). The simulator uses the same split (:mod:`usm_qp.simulation.simulator`).
    """

    def __init__(self, robot: Robot, params: AddedMassParams | None = None):
        if not isinstance(robot, Robot):
            raise ControlError(f"BaseInertia: robot must be a usm_qp.Robot, got "
                               f"{type(robot).__name__}")
        self.robot = robot
        self.params = _params(params, "BaseInertia")
        self.table = added_mass_table(robot.modules, self.params)
        self.model = pin.Model(robot.model)  # our own copy with augmented inertias
        self.joint_ids = []
        self.levers = []
        for module, diag in zip(robot.modules, self.table, strict=True):
            frame = robot.model.getFrameId(module.body, pin.FrameType.BODY)
            jid = robot.model.frames[frame].parentJoint
            dry = robot.model.inertias[jid]
            rigid = pin.Inertia(diag[1], dry.lever, np.diag([0.0, diag[4], diag[5]]))
            self.model.inertias[jid] = dry + rigid
            self.joint_ids.append(jid)
            self.levers.append(np.array(dry.lever))
        self.levers = np.array(self.levers)
        self._lever_y, self._lever_z = self.levers[:, 1:2], self.levers[:, 2:3]
        self.axial = self.table[:, 0] - self.table[:, 1]  # c_i < 0 [kg]
        self.data = self.model.createData()

    def matrix(self, q: np.ndarray) -> np.ndarray:
        """M11(q) [kg, kg m, kg m^2] in the base frame, rows/columns [v_b^b; w_b^b].

        It depends on the joint angles q[7:] only (base-frame quantity). The axial row
        j_i of module i is the base columns of its CM's axial velocity: with the module
        joint's LOCAL Jacobian [v_o; w] (joint axes, x the module axis) and the CM at
        lever l, x^T (v_o + w x l) = v_o,x + l_z w_y - l_y w_z (CRBA in the WORLD
        convention leaves the joint Jacobians in ``data``).
        """
        M = pin.crba(self.model, self.data, q, pin.Convention.WORLD)[:6, :6].copy()
        J = np.array([pin.getJointJacobian(self.model, self.data, j, pin.ReferenceFrame.LOCAL)
                      for j in self.joint_ids])  # (n_modules, 6, nv)
        rows = J[:, 0, :6] + self._lever_z * J[:, 4, :6] - self._lever_y * J[:, 5, :6]
        return M + (rows.T * self.axial) @ rows

    def added(self, q: np.ndarray) -> np.ndarray:
        """The added-mass part of M11(q) alone."""
        dry = pin.crba(self.robot.model, self.robot.model.createData(), q)[:6, :6]
        return self.matrix(q) - dry
