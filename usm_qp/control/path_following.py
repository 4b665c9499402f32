"""The path-following controller of thesis fig. 4.1: WLOS + configuration controller.

Each control tick:

1. kinematics once (one :class:`~usm_qp.kinematics.KinematicState`);
2. WLOS guidance (eq. 4.1-4.6) gives the base velocity reference V_r;
3. the configuration guidance law (eq. 4.7-4.9) places the front and rear references,
   and the configuration controller (eq. 4.10-4.15) resolves the two position tasks on
   the joints only (eq. 4.13) with SRMTP or the HQP (any resolution), joint posture as a
   lower level; the joint velocities are integrated into the servo references;
4. the dynamic controller (eq. 3.6-3.7) and thrust allocation (eq. 3.13 or the QP).

With the configuration controller off the joints hold their initial angles (straight in
the thesis' 5.3.2 runs). The run ends at the path's end when the guidance's
``stop_at_end`` says so.
"""

from __future__ import annotations

import time

import numpy as np

from usm_qp.checks import clip_into
from usm_qp.control.added_mass import AddedMassParams
from usm_qp.control.allocation import ThrustAllocator
from usm_qp.control.controllers import (
    BaseMatrices,
    Controller,
    ControlOutput,
    check_allocator,
    check_robot,
)
from usm_qp.control.dynamic import NO_ACCELERATION, DynamicController
from usm_qp.errors import ControlError
from usm_qp.guidance import LineOfSightGuidance, end_references
from usm_qp.kinematics import Robot
from usm_qp.params import F, Params
from usm_qp.resolutions import Resolution
from usm_qp.stack import Stack
from usm_qp.tasks import FramePosition, JointPosture, JointsOnly


class ConfigurationParams(Params):
    """Configuration controller parameters (thesis 4.1.2-4.1.3, table 5.1)."""

    error = ControlError

    curve_factor: float = F(0.3, "curve factor c_f [-] (thesis: <= 0.5)", ge=0.0, le=1.0)
    gain: float = F(0.5, "K_IK of the front and rear position tasks [1/s]", ge=0.0)
    posture_gain: float = F(0.1, "gain of the lower posture level [1/s]", ge=0.0)
    front_length: float | None = F(None, "L_f [m]; unset: the straight base-to-end-effector "
                                   "distance", gt=0.0)
    rear_length: float | None = F(None, "L_r [m]; unset: the straight base-to-rear distance",
                                  gt=0.0)


class PathFollowing(Controller):
    """WLOS path following with an optional configuration controller (thesis fig. 4.1).

    ``configuration`` None: the configuration controller is off (joints held).
    ``reuse_tol`` [rad]: T(q) and M11(q) are recomputed only when some joint has moved
    more than this (:class:`~usm_qp.control.controllers.BaseMatrices`; 0: whenever the
    joints changed). ``hydro``: the added-mass model of M11 (rho, axial added mass; the
    simulator's HydroParams fit).
    """

    def __init__(self, robot: Robot, guidance: LineOfSightGuidance, dynamic: DynamicController,
                 allocator: ThrustAllocator, resolution: Resolution | None = None,
                 configuration: ConfigurationParams | None = None, reuse_tol: float = 0.0,
                 hydro: AddedMassParams | None = None):
        if not isinstance(guidance, LineOfSightGuidance):
            raise ControlError(f"PathFollowing: guidance must be a LineOfSightGuidance, got "
                               f"{type(guidance).__name__}")
        if configuration is not None and not isinstance(configuration, ConfigurationParams):
            raise ControlError(f"PathFollowing: configuration must be ConfigurationParams or "
                               f"None, got {type(configuration).__name__}")
        if resolution is not None and not isinstance(resolution, Resolution):
            raise ControlError(f"PathFollowing: resolution must be a Resolution or None, got "
                               f"{type(resolution).__name__}")
        if configuration is not None and resolution is None:
            raise ControlError("PathFollowing: the configuration controller needs a "
                               "resolution (SRMTP, HQP, ...)")
        if not isinstance(dynamic, DynamicController):
            raise ControlError(f"PathFollowing: dynamic must be a DynamicController, got "
                               f"{type(dynamic).__name__}")
        self.robot = check_robot(robot, "PathFollowing")
        self.guidance = guidance
        self.dynamic = dynamic
        self.allocator = check_allocator(allocator, "PathFollowing")
        self.resolution = resolution
        self.configuration = configuration
        self.matrices = BaseMatrices(robot, reuse_tol, "PathFollowing", hydro)
        self.inertia = self.matrices.inertia
        self._joint_lower, self._joint_upper = robot.joint_lower, robot.joint_upper  # once
        self.joint_ref: np.ndarray | None = None  # from the first q seen (the initial joints)
        self.last_guidance = None
        self._state = None  # one KinematicState, updated in place each tick
        if configuration is not None:
            self._configuration_tasks(configuration)

    def _configuration_tasks(self, c: ConfigurationParams) -> None:
        """Front and rear position tasks on the joints (eq. 4.13), posture below."""
        robot = self.robot
        straight = robot.state(robot.neutral())
        p_b = straight.position("base")
        self.front_length = c.front_length or float(
            np.linalg.norm(straight.position("end_effector") - p_b))
        self.rear_length = c.rear_length or float(
            np.linalg.norm(straight.position("rear") - p_b))
        self.front = FramePosition(robot, "end_effector", straight.position("end_effector"),
                                   gain=c.gain, name="front")
        self.rear = FramePosition(robot, "rear", straight.position("rear"), gain=c.gain,
                                  name="rear")
        posture = JointPosture(robot, gain=c.posture_gain)
        self.stack = Stack([[JointsOnly(self.front), JointsOnly(self.rear)], posture])

    def _configuration_step(self, state, p_b: np.ndarray, R_b: np.ndarray, v_los: np.ndarray,
                            dt: float) -> None:
        """Resolve the front/rear tasks (eq. 4.14-4.15), integrate the joint references
        (``p_b``, ``R_b``: the base's position [m] and rotation R_b^I at ``state``)."""
        p_f, p_r = end_references(p_b, R_b, v_los, self.configuration.curve_factor,
                                  self.front_length, self.rear_length)
        # end_references computes finite points (eq. 4.7-4.9): set, not re-validated
        self.front.desired, self.rear.desired = p_f, p_r
        qdot = self.resolution.solve(self.stack, state).zeta[6:]
        joint_ref = self.joint_ref + qdot * dt  # clipped to the joint limits
        self.joint_ref = clip_into(joint_ref, self._joint_lower, self._joint_upper)

    def __call__(self, q, zeta, t, dt) -> ControlOutput:
        t0 = time.perf_counter()
        state = self._state = self.robot.state(q, out=self._state)
        if self.joint_ref is None:  # hold the initial joint angles (straight with CC off)
            self.joint_ref = np.array(q[7:], dtype=float)
        T, M11 = self.matrices.at(q, state)
        t1 = time.perf_counter()
        p_b, R_b = state.position("base"), state.rotation("base")  # read once per tick
        g = self.guidance.update(p_b, R_b)
        self.last_guidance = g
        self.done = self.guidance.params.stop_at_end and g.finished
        if self.configuration is not None:
            self._configuration_step(state, p_b, R_b, g.v_los, dt)
        tau_c = self.dynamic.wrench(M11, zeta[:6], g.V_ref, NO_ACCELERATION, dt)
        t2 = time.perf_counter()
        result = self.allocator.allocate(T, tau_c)
        t3 = time.perf_counter()
        timing = {"kinematics": t1 - t0, "collision": 0.0, "solve": t2 - t1,
                  "allocation": t3 - t2}
        return ControlOutput(thrust=result.u, joint_ref=self.joint_ref.copy(), V_r=g.V_ref,
                             tau_c=tau_c, allocation=result, timing=timing)

    def diagnostics(self) -> dict:
        """Resolution and allocator diagnostics, whether the path's end was passed,
        whether the configuration controller ran, and the segments whose switch distance
        the guidance clamped."""
        finished = self.last_guidance is not None and self.last_guidance.finished
        return super().diagnostics() | {
            "path_finished": bool(finished),
            "configuration_controller": self.configuration is not None,
            "switch_distance_clamped": list(self.guidance.clamped)}
