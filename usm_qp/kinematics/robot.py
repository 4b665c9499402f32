"""The USM model on Pinocchio: forward kinematics, geometric Jacobians, thruster matrix.

The MJCF in ``robots/`` is the single source of truth; MuJoCo simulates it and
Pinocchio reads it here. Configurations ``q`` are Pinocchio's (base position, base
quaternion x y z w, joint angles) and velocities are the thesis' system velocity
zeta = [v_b^b; w_b^b; qdot] (eq. 2.4), which is Pinocchio's ``v``.

:class:`Robot` is the immutable description; :class:`KinematicState` is one tick's
kinematics, computed once and shared by every task (model apart from data).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin

from usm_qp.errors import FrameNotFound, ModelError

REQUIRED_SITES = ("base", "end_effector", "rear", "cap_e", "cap_b", "cap_r")
Reference = Literal["local", "world"]
_REFERENCES = {"local": pin.ReferenceFrame.LOCAL, "world": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED}
# upright: body z down in a z-up world, a rotation of pi about world x (thesis 4.1.1)
UPRIGHT_QUAT_XYZW = np.array([1.0, 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class Module:
    """One rigid module of the USM: its body, joint frame and collision cylinder [m]."""

    index: int
    name: str
    joint_frame: str  # name of the body frame in Pinocchio
    length: float  # [m]
    radius: float  # [m]
    mass: float  # [kg]


def _site_names(root: ET.Element) -> list[str]:
    return [s.get("name") for s in root.iter("site") if s.get("name")]


def _read_mjcf(path: Path) -> ET.Element:
    if not path.is_file():
        raise ModelError(f"{path}: robot description not found")
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ModelError(f"{path}: malformed MJCF ({e})") from e


class Robot:
    """An underwater swimming manipulator read from MJCF by Pinocchio (thesis ch. 2).

    Frames are the MJCF sites: ``base`` (centre-module CM, F_b), ``end_effector``
    (F_e), ``rear``, ``thruster_1..m`` (x axis = thrust direction, F_tj) and the
    collision-avoidance points ``cap_e``, ``cap_b``, ``cap_r``.
    """

    def __init__(self, model: pin.Model, geometry: pin.GeometryModel, path: Path):
        self.model = model
        self.geometry = geometry
        self.path = path
        self._data = model.createData()
        self._frame_ids = {
            f.name: i for i, f in enumerate(model.frames) if f.type == pin.FrameType.OP_FRAME
        }
        self.thruster_names = sorted(
            (n for n in self._frame_ids if n.startswith("thruster_")),
            key=lambda n: int(n.split("_")[1]),
        )
        self._thruster_ids = [self._frame_ids[n] for n in self.thruster_names]
        self.modules = self._read_modules()

    @classmethod
    def from_mjcf(cls, path: str | Path) -> Robot:
        """Read a USM from an MJCF file; it must have the sites in REQUIRED_SITES and thrusters."""
        path = Path(path)
        root = _read_mjcf(path)
        sites = _site_names(root)
        missing = [s for s in REQUIRED_SITES if s not in sites]
        if not any(s.startswith("thruster_") for s in sites):
            missing.append("thruster_1..m")
        if missing:
            raise ModelError(f"{path}: missing required sites: {', '.join(missing)}")
        try:
            model = pin.buildModelFromMJCF(str(path))
            geometry = pin.buildGeomFromMJCF(model, str(path), pin.GeometryType.COLLISION)
        except Exception as e:  # Pinocchio raises bare RuntimeError/ValueError on bad MJCF
            raise ModelError(f"{path}: Pinocchio cannot read this MJCF ({e})") from e
        if model.joints[1].shortname() != "JointModelFreeFlyer":
            raise ModelError(f"{path}: the root body must carry a free joint (the base)")
        return cls(model, geometry, path)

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
        return self.model.nv - 6

    @property
    def n_thrusters(self) -> int:
        return len(self.thruster_names)

    @property
    def frame_names(self) -> list[str]:
        """Names of every site frame, in model order."""
        return list(self._frame_ids)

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

    def frame_id(self, frame: str) -> int:
        """Pinocchio frame index of a site; raises FrameNotFound listing valid names."""
        try:
            return self._frame_ids[frame]
        except (KeyError, TypeError):
            raise FrameNotFound(frame, self.frame_names) from None

    def _read_modules(self) -> list[Module]:
        modules = []
        for obj in self.geometry.geometryObjects:
            shape = obj.geometry
            if not obj.name.startswith("module_") or not hasattr(shape, "halfLength"):
                continue
            frame = self.model.frames[obj.parentFrame]
            mass = self.model.inertias[obj.parentJoint].mass
            modules.append(
                Module(
                    index=int(obj.name.split("_")[1]),
                    name=obj.name,
                    joint_frame=frame.name,
                    length=2.0 * float(shape.halfLength),
                    radius=float(shape.radius),
                    mass=float(mass),
                )
            )
        return sorted(modules, key=lambda m: m.index)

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
        """A random configuration: base in [-1, 1]^3 [m], uniform SO(3), joints within limits."""
        q = np.empty(self.nq)
        q[:3] = rng.uniform(-1.0, 1.0, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        q[7:] = rng.uniform(self.joint_lower + margin, self.joint_upper - margin)
        return q

    def check_configuration(self, q: np.ndarray) -> np.ndarray:
        """Return q as a float array, raising ValueError on a wrong size or non-finite entry."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise ValueError(f"configuration has shape {q.shape}, expected ({self.nq},)")
        # q @ q is finite iff every entry is (unless it overflows: then check each entry)
        if not math.isfinite(q @ q) and not np.all(np.isfinite(q)):
            raise ValueError("configuration contains NaN or inf")
        return q

    def state(self, q: np.ndarray, out: KinematicState | None = None) -> KinematicState:
        """Compute forward kinematics and every joint Jacobian once for configuration q.

        A fresh :class:`KinematicState`, or ``out`` (a state of this robot, e.g. the
        previous tick's) recomputed in place by :meth:`KinematicState.update`.
        """
        if out is None:
            return KinematicState(self, q)
        if out.robot is not self:
            raise ValueError("robot.state(q, out=...): out belongs to another robot")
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
        if key not in self._jacobians:
            if reference not in _REFERENCES:
                raise ValueError(f"reference must be 'local' or 'world', not {reference!r}")
            self._jacobians[key] = pin.getFrameJacobian(
                self.robot.model, self.data, frame_id, _REFERENCES[reference]
            )
        return self._jacobians[key]

    def jacobian(self, frame: str, reference: Reference = "local") -> np.ndarray:
        """Geometric Jacobian J_g of a site, 6 x nv, rows [linear; angular] (thesis eq. 2.20).

        ``local``: the frame's body twist V_If^f (eq. 2.20/2.21); ``world``: the velocity
        of the frame origin and the angular velocity, both in world axes.
        """
        return self.frame_jacobian(self.robot.frame_id(frame), reference).copy()

    def point_jacobian(self, frame: str, point_world: np.ndarray) -> np.ndarray:
        """3 x nv world-frame Jacobian of a point rigidly attached to a frame's body."""
        J = self.frame_jacobian(self.robot.frame_id(frame), "world")
        offset = np.asarray(point_world) - self.position(frame)
        return J[:3] - pin.skew(offset) @ J[3:]

    def thruster_matrix(self) -> np.ndarray:
        """T(q) = [B_1 ... B_m]: base wrench per unit thrust (thesis eq. 3.9-3.12).

        Column j is H J_g,tj^T [1, 0_5]^T: the base rows of the transposed thruster
        Jacobian applied to a unit force along the thruster frame's x axis.
        """
        columns = [self.frame_jacobian(fid, "local")[0, :6] for fid in self.robot._thruster_ids]
        return np.column_stack(columns)
