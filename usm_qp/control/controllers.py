"""Controllers that the closed loop calls once per control tick (thesis fig. 3.1).

The controller protocol (every controller here follows it; :class:`Controller` is its
base class):

* ``controller(q, zeta, t, dt) -> ControlOutput`` with the Pinocchio configuration, the
  system velocity zeta (eq. 2.4), the time [s] and the control period [s]; it returns
  thrust commands [N] and joint references [rad] with per-part timings;
* ``done``: True once the controller has finished (its goal or the end of its path
  reached); the closed loop then stops;
* ``allocator``: the :class:`~usm_qp.control.allocation.ThrustAllocator` that thruster
  faults are reported to (None for a controller without one);
* ``warm_up(q, zeta, t, dt)`` (optional): load or compile the compiled kernels its ticks
  will call, leaving the controller as it was; the closed loop calls it before its timed
  loop, so no compilation lands in a run's timings;
* ``diagnostics() -> dict``: everything a run's metrics read from the controller, as
  plain JSON-ready values: the resolution's ``diagnostics()`` under ``"resolution"``,
  the allocator's under ``"allocation"`` (each present when the controller has one), and
  the controller's own entries (goal reached at, deadlocks, path finished, ...). Metrics
  never read a controller's attributes: what they need is in this record.
"""

from __future__ import annotations

import copy
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from usm_qp.checks import as_float, as_vector
from usm_qp.control.added_mass import AddedMassParams, BaseInertia
from usm_qp.control.allocation import AllocationResult, ThrustAllocator
from usm_qp.control.dynamic import DynamicController, PoseLoop
from usm_qp.errors import ControlError, ModelError
from usm_qp.kinematics import Robot

# Parts of a tick's wall time [s] in ControlOutput.timing: the state, T(q) and M11; the
# collision tasks' World queries (Coal and their rows; 0 without obstacles); the rest of
# the IK (targets, the other tasks' rows, the resolution) and the dynamic controller; the
# thrust allocation.
TIMING_PARTS = ("kinematics", "collision", "solve", "allocation")


class WarmUpWarning(UserWarning):
    """:meth:`Controller.warm_up` could not copy the controller and skipped the warm-up:
    the run goes on, its first tick compiles the kernels (and its timing shows it)."""


@dataclass
class ControlOutput:
    """One tick: thrust command u [N], joint references, and what led to them.

    A controller gives either ``joint_ref`` or ``joint_rate`` (the joint part of zeta_r,
    which the loop integrates into the servo references), or neither (joints held).
    """

    thrust: np.ndarray
    joint_ref: np.ndarray | None = None  # absolute joint references [rad], or
    joint_rate: np.ndarray | None = None  # qdot_r [rad/s], integrated by the loop
    V_r: np.ndarray = field(default_factory=lambda: np.full(6, np.nan))  # [m/s, rad/s]
    tau_c: np.ndarray = field(default_factory=lambda: np.full(6, np.nan))  # [N, N m]
    allocation: AllocationResult | None = None
    timing: dict[str, float] = field(default_factory=lambda: dict.fromkeys(TIMING_PARTS, 0.0))


class Controller:
    """Base of the controllers: the protocol of this module's docstring.

    A subclass sets ``allocator`` / ``resolution`` when it has them, implements
    ``__call__`` and extends :meth:`diagnostics` with its own entries.
    """

    allocator: ThrustAllocator | None = None
    resolution = None  # a Resolution, for controllers that resolve a task stack
    done: bool = False

    def __call__(self, q, zeta, t: float, dt: float) -> ControlOutput:
        raise NotImplementedError

    def _shared(self) -> tuple:
        """What a warm-up copy shares with this controller instead of copying it: the
        robot model (read only) and, in subclasses, the world (its queries keep no
        result between calls)."""
        robot = getattr(self, "robot", None)
        return () if robot is None else (robot,)

    def warm_up(self, q, zeta, t: float, dt: float) -> None:
        """Compile (or load from the cache) the kernels of a tick before the run: one
        tick of a copy of this controller at (q, zeta, t), which leaves this one (its
        integrators, references, warm starts) untouched."""
        try:
            probe = copy.deepcopy(self, {id(obj): obj for obj in self._shared()})
        except (TypeError, RuntimeError, copy.Error) as e:  # an object that cannot be copied
            warnings.warn(f"{type(self).__name__}.warm_up: skipped, the controller cannot be "
                          f"copied ({type(e).__name__}: {e}); the first tick compiles the "
                          f"kernels, and its timing counts that", WarmUpWarning, stacklevel=2)
            return
        probe(q, zeta, t, dt)

    def diagnostics(self) -> dict:
        """What the run's metrics read: the resolution's and allocator's diagnostics."""
        out = {}
        if self.resolution is not None:
            out["resolution"] = self.resolution.diagnostics()
        if self.allocator is not None:
            out["allocation"] = self.allocator.diagnostics()
        return out


def check_robot(robot, owner: str) -> Robot:
    """``robot`` if it is a Robot, else ControlError naming ``owner``."""
    if not isinstance(robot, Robot):
        raise ControlError(f"{owner}: robot must be a usm_qp.Robot (Robot.from_mjcf(path)), "
                           f"got {type(robot).__name__}")
    return robot


def check_allocator(allocator, owner: str) -> ThrustAllocator:
    """``allocator`` if it is a ThrustAllocator, else ControlError naming ``owner``."""
    if not isinstance(allocator, ThrustAllocator):
        raise ControlError(f"{owner}: allocator must be a ThrustAllocator, got "
                           f"{type(allocator).__name__}")
    return allocator


class BaseMatrices:
    """T(q) (thesis eq. 3.10-3.12) and M11(q) (eq. 3.6, added mass included) of a robot.

    Both are base-frame quantities that depend on the joint angles q[7:] only, so
    :meth:`at` computes them again only when some joint has moved more than
    ``reuse_tol`` [rad] since they were last computed; ``reuse_tol = 0`` recomputes
    whenever the joints changed at all (to the bit), which keeps a controller's commands
    exactly those of a computation every tick. ``hydro``: the water's rho and axial
    added mass for M11 (:class:`~usm_qp.control.added_mass.AddedMassParams`, or the
    simulator's HydroParams, so that controller and plant share one model; None: the
    defaults).
    """

    def __init__(self, robot: Robot, reuse_tol: float = 0.0, owner: str = "BaseMatrices",
                 hydro: AddedMassParams | None = None):
        self.inertia = BaseInertia(robot, hydro)
        self.reuse_tol = as_float(reuse_tol, f"{owner}: reuse_tol [rad]", ge=0.0,
                                  error=ControlError)
        self._joints: np.ndarray | None = None  # the joints T and M11 were computed at
        self._joint_bytes = b""  # their bytes: reuse_tol 0 compares these (to the bit)
        self._T = self._M11 = None

    def fresh(self, q: np.ndarray) -> bool:
        """Whether T and M11 of the last computation hold for q (joints within tol)."""
        joints = self._joints
        if joints is None:
            return False
        if self.reuse_tol == 0.0:  # equal to the bit: one bytes comparison, no arrays
            return np.asarray(q[7:], dtype=float).tobytes() == self._joint_bytes
        return float(np.max(np.abs(q[7:] - joints))) <= self.reuse_tol

    @property
    def last(self) -> tuple[np.ndarray, np.ndarray]:
        """(T, M11) of the last computation."""
        return self._T, self._M11

    def at(self, q: np.ndarray, state) -> tuple[np.ndarray, np.ndarray]:
        """(T, M11) at q, ``state`` the KinematicState of q (read only when recomputing)."""
        if not self.fresh(q):
            self._T, self._M11 = state.thruster_matrix(), self.inertia.matrix(q)
            self._joints = np.array(q[7:], dtype=float)
            self._joint_bytes = self._joints.tobytes()
        return self._T, self._M11


class OpenLoopThrust(Controller):
    """Constant thrust per thruster [N] (zero: an uncontrolled drift); joints held."""

    def __init__(self, thrust, joint_ref=None):
        self.thrust = as_vector(thrust, "OpenLoopThrust: thrust [N]", error=ControlError)
        self.joint_ref = (None if joint_ref is None else
                          as_vector(joint_ref, "OpenLoopThrust: joint_ref [rad]",
                                    error=ControlError))
        for what, v in (("thrust [N] (one per thruster)", self.thrust),
                        ("joint_ref [rad] (one per joint)", self.joint_ref)):
            if v is not None and not len(v):  # the simulator checks the lengths
                raise ControlError(f"OpenLoopThrust: {what} is empty")

    def __call__(self, q, zeta, t, dt) -> ControlOutput:
        return ControlOutput(self.thrust.copy(), self.joint_ref)


class StationKeeping(Controller):
    """Hold a base pose: pose loop -> dynamic controller (eq. 3.6-3.7) -> allocation.

    The joints hold ``joint_ref``; V_r comes from :class:`PoseLoop` and V_dot_r is its
    finite difference over one tick.

    T(q) and M11(q) are base-frame quantities that depend on the joint angles only; with
    ``reuse_tol`` > 0 [rad] they are recomputed (one KinematicState, one CRBA) only when
    some joint has moved more than that since, and the base pose comes straight from q.
    ``reuse_tol = 0`` recomputes every tick. ``hydro``: the added-mass model of M11
    (:class:`BaseMatrices`).
    """

    def __init__(self, robot: Robot, target: pin.SE3, pose_loop: PoseLoop,
                 dynamic: DynamicController, allocator: ThrustAllocator, joint_ref,
                 reuse_tol: float = 0.0, hydro: AddedMassParams | None = None):
        if not isinstance(target, pin.SE3):
            raise ControlError(f"StationKeeping: target must be a pinocchio.SE3, got "
                               f"{type(target).__name__}")
        self.robot = check_robot(robot, "StationKeeping")
        self.target = target
        if not isinstance(pose_loop, PoseLoop) or not isinstance(dynamic, DynamicController):
            raise ControlError("StationKeeping: pose_loop must be a PoseLoop and dynamic a "
                               "DynamicController")
        self.pose_loop = pose_loop
        self.dynamic = dynamic
        self.allocator = check_allocator(allocator, "StationKeeping")
        self.joint_ref = as_vector(joint_ref, "StationKeeping: joint_ref [rad]",
                                   robot.n_joints, error=ControlError)
        self.matrices = BaseMatrices(robot, reuse_tol, "StationKeeping", hydro)
        self.inertia, self.reuse_tol = self.matrices.inertia, self.matrices.reuse_tol
        base_frame = robot.model.frames[robot.frame_id("base")]
        if base_frame.parentJoint != 1:
            raise ModelError("the 'base' site must sit on the root (free-joint) body")
        self._base_in_root = pin.SE3(base_frame.placement)
        self._V_r_prev: np.ndarray | None = None
        self._state = None  # one KinematicState, updated in place each tick

    def _kinematics(self, q) -> tuple[np.ndarray, np.ndarray, pin.SE3]:
        """T(q), M11(q) and the base placement, reusing T and M11 within ``reuse_tol``
        (then the base pose comes straight from q, no kinematics)."""
        if self.matrices.fresh(q):
            T, M11 = self.matrices.last
            return T, M11, pin.XYZQUATToSE3(q[:7]) * self._base_in_root
        state = self._state = self.robot.state(q, out=self._state)
        T, M11 = self.matrices.at(q, state)
        return T, M11, state.se3("base")

    def __call__(self, q, zeta, t, dt) -> ControlOutput:
        t0 = time.perf_counter()
        T, M11, base = self._kinematics(q)
        t1 = time.perf_counter()
        V_r = self.pose_loop.reference(base, self.target)
        V_r_dot = np.zeros(6) if self._V_r_prev is None else (V_r - self._V_r_prev) / dt
        self._V_r_prev = V_r
        tau_c = self.dynamic.wrench(M11, zeta[:6], V_r, V_r_dot, dt)
        t2 = time.perf_counter()
        result = self.allocator.allocate(T, tau_c)
        t3 = time.perf_counter()
        timing = {"kinematics": t1 - t0, "collision": 0.0, "solve": t2 - t1,
                  "allocation": t3 - t2}
        return ControlOutput(result.u, joint_ref=self.joint_ref, V_r=V_r, tau_c=tau_c,
                             allocation=result, timing=timing)

    def diagnostics(self) -> dict:
        """The allocator's diagnostics and the target pose (position [m])."""
        return super().diagnostics() | {
            "target_position": self.target.translation.tolist()}
