"""The USM model on Pinocchio: forward kinematics, geometric Jacobians, thruster matrix.

The MJCF is the single source of truth; MuJoCo simulates it and Pinocchio reads it here.
Its USM contract (modules, thrusters, servos, frames: docs/robot.md) is checked on load
by :mod:`usm_qp.kinematics.layout`. Configurations ``q`` are Pinocchio's (base position,
base quaternion x y z w, joint angles) and velocities are the thesis' system velocity
zeta = [v_b^b; w_b^b; qdot] (eq. 2.4), which is Pinocchio's ``v``.

:class:`Robot` is the immutable description; :class:`KinematicState` is one tick's
kinematics, computed once and shared by every task (model apart from data).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import cached_property
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin

from usm_qp.checks import as_float, as_vector
from usm_qp.errors import FrameNotFound, ModelError, ParameterError, StateError
from usm_qp.kinematics.arguments import check_frame_request, checked_vector
from usm_qp.kinematics.contract import read_layout
from usm_qp.kinematics.layout import CAP_ROLES, ROLES, Layout, Module, compile_mjcf

__all__ = ["ROLES", "UPRIGHT_QUAT_XYZW", "KinematicState", "Module", "Robot"]

Reference = Literal["local", "world"]
_REFERENCES = {"local": pin.ReferenceFrame.LOCAL, "world": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED}
# upright: body z down in a z-up world, a rotation of pi about world x (thesis 4.1.1)
UPRIGHT_QUAT_XYZW = np.array([1.0, 0.0, 0.0, 0.0])


def _pinocchio(path: Path) -> tuple[pin.Model, pin.GeometryModel]:
    try:
        model = pin.buildModelFromMJCF(str(path))
        geometry = pin.buildGeomFromMJCF(model, str(path), pin.GeometryType.COLLISION)
    except Exception as e:  # Pinocchio raises bare RuntimeError/ValueError on bad MJCF
        raise ModelError(f"{path}: Pinocchio cannot read this MJCF ({e})") from e
    if model.njoints < 2 or model.joints[1].shortname() != "JointModelFreeFlyer":
        raise ModelError(f"{path}: the root body must carry a free joint (the base)")
    return model, geometry


def _check_agreement(model: pin.Model, geometry: pin.GeometryModel, layout: Layout,
                     path: Path) -> None:
    """Pinocchio reads the modules as MuJoCo does: same geoms, same masses."""
    geoms = {o.name for o in geometry.geometryObjects}
    for module in layout.modules:
        if module.name not in geoms:
            raise ModelError(f"{path}: Pinocchio has no collision geom {module.name!r}")
        joint = model.frames[model.getFrameId(module.body, pin.FrameType.BODY)].parentJoint
        mass = model.inertias[joint].mass
        if not math.isclose(mass, module.mass, rel_tol=1e-9, abs_tol=1e-12):
            raise ModelError(f"{path}: body {module.body!r}: MuJoCo's mass {module.mass:g} kg "
                             f"differs from Pinocchio's {mass:g} kg (give it an <inertial>)")


class Robot:
    """An underwater swimming manipulator read from MJCF by Pinocchio (thesis ch. 2).

    Frames are the MJCF sites, by their own names and by role (``base`` = F_b,
    ``end_effector`` = F_e, ``rear``, and the collision-avoidance points ``cap_e``,
    ``cap_b``, ``cap_r`` of thesis fig. 5.9; see :meth:`from_mjcf`). Thrusters are the
    site-attached motors in actuator order (``thruster_names``: their sites, F_tj).
    """

    def __init__(self, model: pin.Model, geometry: pin.GeometryModel, path: Path,
                 layout: Layout):
        self.model = model
        self.geometry = geometry
        self.path = path
        self.layout = layout
        self._data = model.createData()
        self._frame_ids = {
            f.name: i for i, f in enumerate(model.frames) if f.type == pin.FrameType.OP_FRAME
        }
        self._lookup = dict(self._frame_ids)
        self._lookup.update({role: self._frame_ids[site] for role, site in layout.roles.items()})
        self.thruster_names = list(layout.thrusters.sites)
        self._thruster_ids = [self._frame_ids[n] for n in self.thruster_names]
        self._thruster_gear = layout.thrusters.gear.copy()
        self.modules = list(layout.modules)

    @classmethod
    def from_mjcf(cls, path: str | Path, frames: Mapping[str, str] | None = None) -> Robot:
        """Read a USM from an MJCF file and check its contract (docs/robot.md).

        ``frames`` maps roles (``base``, ``end_effector``, ``rear``, ``cap_e``,
        ``cap_b``, ``cap_r``) to the file's own site names; a role missing from it is the
        site of that name, and the CAPs default to the end effector, base and rear sites.
        A role then names its site everywhere a frame name is taken.
        """
        if not isinstance(path, str | Path):
            raise ModelError(f"Robot.from_mjcf: path must be a file path, got {path!r}")
        if frames is not None and not isinstance(frames, Mapping):
            raise ModelError(f"Robot.from_mjcf: frames must map roles to site names, got "
                             f"{frames!r}")
        path = Path(path)
        layout = read_layout(compile_mjcf(path), path, frames)
        model, geometry = _pinocchio(path)
        _check_agreement(model, geometry, layout, path)
        return cls(model, geometry, path, layout)

    # -- description -----------------------------------------------------------------
    @property
    def nq(self) -> int:
        """Configuration size: 7 (position + quaternion) + n joints."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Size of zeta = [v_b^b; w_b^b; qdot] (thesis eq. 2.4): 6 + n."""
        return self.model.nv

    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return self.model.nv - 6

    @property
    def n_thrusters(self) -> int:
        """Number of thrusters m (columns of T(q))."""
        return len(self.thruster_names)

    @property
    def frame_names(self) -> list[str]:
        """Names of every site frame, in model order (roles are aliases of some of them)."""
        return list(self._frame_ids)

    @property
    def roles(self) -> dict[str, str]:
        """Role -> site name (``base``, ``end_effector``, ``rear``, ``cap_e``, ...)."""
        return dict(self.layout.roles)

    @property
    def cap_names(self) -> tuple[str, ...]:
        """The collision-avoidance points CAP_e, CAP_b, CAP_r (thesis fig. 5.9), as frame
        names (roles, resolved by :meth:`frame_id`)."""
        return CAP_ROLES

    @property
    def rear_modules(self) -> tuple[str, ...]:
        """Names of the modules behind the base (the rear chain), tail first."""
        return self.layout.rear_modules

    @property
    def thrust_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) thrust [N] per thruster, from the MJCF's ctrlrange/forcerange."""
        return self.layout.thrusters.lower.copy(), self.layout.thrusters.upper.copy()

    @cached_property
    def joint_names(self) -> list[str]:
        """Actuated joint names in the order of q[7:] and zeta[6:] (depth-first tree order)."""
        return [str(n) for n in self.model.names[2:]]

    @property
    def joint_lower(self) -> np.ndarray:
        """Lower joint limits [rad], in joint_names order."""
        return self.model.lowerPositionLimit[7:].copy()

    @property
    def joint_upper(self) -> np.ndarray:
        """Upper joint limits [rad], in joint_names order."""
        return self.model.upperPositionLimit[7:].copy()

    @property
    def total_mass(self) -> float:
        """Dry mass [kg]."""
        return float(sum(i.mass for i in self.model.inertias))

    @property
    def total_volume(self) -> float:
        """Displaced volume of every module [m^3] (docs/robot.md: explicit or the geoms')."""
        return float(sum(m.volume for m in self.modules))

    def frame_id(self, frame: str) -> int:
        """Pinocchio frame index of a site or role; raises FrameNotFound listing valid names."""
        try:
            return self._lookup[frame]
        except (KeyError, TypeError):
            valid = self.frame_names + [r for r in ROLES if r not in self._frame_ids]
            raise FrameNotFound(frame, valid) from None

    @property
    def total_length(self) -> float:
        """Sum of module lengths [m]."""
        return float(sum(m.length for m in self.modules))

    # -- configurations ---------------------------------------------------------------
    def neutral(self) -> np.ndarray:
        """Upright, straight configuration at the origin (body z down, thesis 4.1.1)."""
        q = pin.neutral(self.model)
        q[3:7] = UPRIGHT_QUAT_XYZW
        return q

    def random_configuration(self, rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
        """A random configuration: base in [-1, 1]^3 [m], uniform SO(3), joints within limits
        shrunk by ``margin`` [rad] on each side (less than half the narrowest range)."""
        if not isinstance(rng, np.random.Generator):
            raise ParameterError(f"random_configuration: rng must be a numpy Generator "
                                 f"(np.random.default_rng(seed)), got {type(rng).__name__}")
        half = float(np.min(self.joint_upper - self.joint_lower)) / 2 if self.n_joints else 1.0
        margin = as_float(margin, "random_configuration: margin [rad]", ge=0.0, lt=half)
        q = np.empty(self.nq)
        q[:3] = rng.uniform(-1.0, 1.0, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        q[7:] = rng.uniform(self.joint_lower + margin, self.joint_upper - margin)
        return q

    def check_configuration(self, q: np.ndarray) -> np.ndarray:
        """Return q as a float array, raising StateError on a wrong size or non-finite entry."""
        return checked_vector(q, self.nq, "configuration")

    def check_velocity(self, zeta: np.ndarray) -> np.ndarray:
        """Return zeta as a float array, raising StateError on a wrong size or NaN/inf."""
        return checked_vector(zeta, self.nv, "velocity zeta")

    def integrate(self, q: np.ndarray, zeta: np.ndarray, dt: float) -> np.ndarray:
        """The configuration reached from q moving at constant zeta for dt [s].

        zeta = [v_b^b; w_b^b; qdot] (thesis eq. 2.4) is a body-frame twist of the base
        plus joint rates, integrated on the Lie group (Pinocchio's ``integrate``: the
        base moves along exp(dt [v; w]) in SE(3), the joints by dt qdot).
        """
        q = self.check_configuration(q)
        zeta = self.check_velocity(zeta)
        if isinstance(dt, bool) or not isinstance(dt, int | float | np.floating) \
                or not math.isfinite(dt):
            raise StateError(f"integrate: dt must be a finite number [s], got {dt!r}")
        return pin.integrate(self.model, q, zeta * float(dt))

    def state(self, q: np.ndarray, out: KinematicState | None = None) -> KinematicState:
        """Compute forward kinematics and every joint Jacobian once for configuration q.

        A fresh :class:`KinematicState`, or ``out`` (a state of this robot, e.g. the
        previous tick's) recomputed in place by :meth:`KinematicState.update`.
        """
        if out is None:
            return KinematicState(self, q)
        if not isinstance(out, KinematicState):
            raise StateError(f"robot.state(q, out=...): out must be a KinematicState or None, "
                             f"got {type(out).__name__}")
        if out.robot is not self:
            raise StateError("robot.state(q, out=...): out belongs to another robot")
        return out.update(q)

    # -- one-shot conveniences (each computes a fresh state) ---------------------------
    def placement(self, q: np.ndarray, frame: str) -> np.ndarray:
        """4x4 homogeneous transform T_frame^I of a site (thesis eq. 2.6)."""
        return self.state(q).placement(frame)

    def jacobian(self, q: np.ndarray, frame: str, reference: Reference = "local") -> np.ndarray:
        """Geometric Jacobian (6 x nv, rows [linear; angular]) of a site (thesis eq. 2.20)."""
        return self.state(q).jacobian(frame, reference)

    def thruster_matrix(self, q: np.ndarray) -> np.ndarray:
        """Thruster configuration matrix T(q) = [B_1 ... B_m] (6 x m, thesis eq. 3.10-3.12)."""
        return self.state(q).thruster_matrix()


class KinematicState:
    """Kinematics of one configuration, computed once (thesis eq. 2.6 and 2.20).

    ``q`` is read-only; every placement and Jacobian comes from the same Pinocchio data,
    so tasks that share a state never recompute forward kinematics. :meth:`update`
    recomputes it in place for a new q (no new ``pin.Data`` per tick), bitwise equal to
    a fresh ``robot.state(q)``. Arrays returned earlier (placements, positions,
    Jacobians, T(q), the old ``q``) are copies and keep their values; only ``data``
    itself (and references taken into it) changes.

    ``joint_jacobians`` is the exception, on purpose: a read-only live view of Pinocchio's
    stacked world-frame joint Jacobians ``data.J`` (6, nv) (column j: the spatial
    velocity at the world origin of unit motion of dof j), which :meth:`update` refreshes
    in place; the collision step reads its point Jacobians from it every tick.
    """

    def __init__(self, robot: Robot, q: np.ndarray):
        if not isinstance(robot, Robot):
            raise StateError(f"KinematicState: robot must be a usm_qp.Robot, got "
                             f"{type(robot).__name__}")
        self.robot = robot
        self.data = robot.model.createData()
        self._bind_jacobians()
        self._jacobians: dict[tuple[int, str], np.ndarray] = {}
        self.update(q)

    def _bind_jacobians(self) -> None:
        self.joint_jacobians = self.data.J.view()  # live: Eigen's memory, refreshed in place
        self.joint_jacobians.flags.writeable = False

    def __getstate__(self) -> dict:  # copies and pickles bind their own data's view
        state = self.__dict__.copy()
        del state["joint_jacobians"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_jacobians()

    def update(self, q: np.ndarray) -> KinematicState:
        """Recompute forward kinematics and every joint Jacobian in place at ``q``; self.

        ``q`` is checked and copied (the state's ``q`` is a new read-only array, the
        caller's array is never kept); the Jacobian cache is cleared.
        """
        q = self.robot.check_configuration(q).copy()
        q.setflags(write=False)
        model = self.robot.model
        pin.computeJointJacobians(model, self.data, q)
        pin.updateFramePlacements(model, self.data)
        self._jacobians.clear()
        self.q = q
        return self

    def placement(self, frame: str) -> np.ndarray:
        """4x4 transform T_frame^I (world from frame)."""
        return self.data.oMf[self.robot.frame_id(frame)].homogeneous.copy()

    def position(self, frame: str) -> np.ndarray:
        """Origin of a frame in world coordinates [m]."""
        return self.data.oMf[self.robot.frame_id(frame)].translation.copy()

    def rotation(self, frame: str) -> np.ndarray:
        """Rotation R_frame^I."""
        return self.data.oMf[self.robot.frame_id(frame)].rotation.copy()

    def se3(self, frame: str) -> pin.SE3:
        """Placement of a frame as a Pinocchio SE3 (a copy)."""
        return pin.SE3(self.data.oMf[self.robot.frame_id(frame)])

    def frame_jacobian(self, frame_id: int, reference: Reference = "local") -> np.ndarray:
        """Jacobian of a frame given by its Pinocchio index; cached for this state."""
        key = (frame_id, reference)
        try:
            J = self._jacobians.get(key)
            if J is None:
                if type(frame_id) is bool:  # an int to Pinocchio, not an index to us
                    raise TypeError
                J = self._jacobians[key] = pin.getFrameJacobian(
                    self.robot.model, self.data, frame_id, _REFERENCES[reference])
            return J
        except (KeyError, TypeError, ValueError, OverflowError):  # a bad index or reference
            return self._checked_jacobian(frame_id, reference)

    def _checked_jacobian(self, frame_id, reference) -> np.ndarray:
        """:meth:`frame_jacobian` after a failure: the error naming the bad argument, or
        the Jacobian of an index Pinocchio did not take as it came (a numpy integer)."""
        check_frame_request(frame_id, reference, _REFERENCES, self.robot.model.nframes)
        return self.frame_jacobian(int(frame_id), reference)

    def jacobian(self, frame: str, reference: Reference = "local") -> np.ndarray:
        """Geometric Jacobian J_g of a site, 6 x nv, rows [linear; angular] (thesis eq. 2.20).

        ``local``: the frame's body twist V_If^f (eq. 2.20/2.21); ``world``: the velocity
        of the frame origin and the angular velocity, both in world axes.
        """
        return self.frame_jacobian(self.robot.frame_id(frame), reference).copy()

    def point_jacobian(self, frame: str, point_world: np.ndarray) -> np.ndarray:
        """3 x nv world-frame Jacobian of a point rigidly attached to a frame's body."""
        point_world = as_vector(point_world, "point_jacobian: point_world", 3,
                                error=StateError)
        J = self.frame_jacobian(self.robot.frame_id(frame), "world")
        offset = point_world - self.position(frame)
        return J[:3] - pin.skew(offset) @ J[3:]

    def thruster_matrix(self) -> np.ndarray:
        """T(q) = [B_1 ... B_m]: base wrench per unit thrust (thesis eq. 3.9-3.12).

        Column j is H J_g,tj^T g_j: the base rows of the transposed thruster Jacobian
        applied to the actuator's gear g_j = [force; torque] per unit thrust in the
        thruster frame (a motor along the site's x axis: g_j = [1, 0_5]).
        """
        robot, local = self.robot, _REFERENCES["local"]
        if not robot._thruster_ids:
            return np.zeros((6, 0))
        J = np.array([pin.getFrameJacobian(robot.model, self.data, fid, local)
                      for fid in robot._thruster_ids])  # (m, 6, nv), one array: ~5x faster
        return np.einsum("jk,jkl->lj", robot._thruster_gear, J[:, :, :6])
