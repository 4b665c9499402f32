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
the thesis' 5.3.2 runs).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from usm_qp.control.added_mass import BaseInertia
from usm_qp.control.allocation import ThrustAllocator
from usm_qp.control.controllers import ControlOutput
from usm_qp.control.dynamic import DynamicController
from usm_qp.errors import ConfigError
from usm_qp.guidance import LineOfSightGuidance, end_references
from usm_qp.kinematics import Robot
from usm_qp.resolutions import Resolution
from usm_qp.stack import Stack
from usm_qp.tasks import FramePosition, JointPosture, JointsOnly


@dataclass(frozen=True)
class ConfigurationParams:
    """Configuration controller parameters (thesis 4.1.2-4.1.3, table 5.1).

    ``curve_factor`` c_f (<= 0.5 per the thesis); ``front_length`` L_f and
    ``rear_length`` L_r [m] (None: the straight distance from the base to the end
    effector / rear tip); ``gain`` K_IK [1/s]; ``posture_gain`` [1/s] of the lower level
    that pulls unused joint freedom back to straight.
    """

    curve_factor: float = 0.3
    front_length: float | None = None
    rear_length: float | None = None
    gain: float = 0.5
    posture_gain: float = 0.1

    def __post_init__(self) -> None:
        if not 0.0 <= self.curve_factor <= 1.0:
            raise ConfigError(f"curve_factor must be in [0, 1], got {self.curve_factor}")
        for name in ("front_length", "rear_length"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ConfigError(f"{name} must be > 0, got {value}")


class PathFollowing:
    """WLOS path following with an optional configuration controller (thesis fig. 4.1)."""

    def __init__(self, robot: Robot, guidance: LineOfSightGuidance, dynamic: DynamicController,
                 allocator: ThrustAllocator, resolution: Resolution | None = None,
                 configuration: ConfigurationParams | None = None, stop_at_end: bool = False):
        if configuration is not None and resolution is None:
            raise ConfigError("the configuration controller needs a resolution (srmtp or hqp)")
        self.robot = robot
        self.guidance = guidance
        self.dynamic = dynamic
        self.allocator = allocator
        self.resolution = resolution
        self.configuration = configuration
        self.inertia = BaseInertia(robot)
        self.joint_ref: np.ndarray | None = None  # from the first q seen (the initial joints)
        self.last_guidance = None
        self._state = None  # one KinematicState, updated in place each tick
        self.stop_at_end = stop_at_end
        self.done = False  # read by the closed loop: the last waypoint has been passed
        if configuration is not None:
            straight = robot.state(robot.neutral())
            p_b = straight.position("base")
            self.front_length = configuration.front_length or float(
                np.linalg.norm(straight.position("end_effector") - p_b))
            self.rear_length = configuration.rear_length or float(
                np.linalg.norm(straight.position("rear") - p_b))
            self.front = FramePosition(robot, "end_effector", straight.position("end_effector"),
                                       gain=configuration.gain, name="front")
            self.rear = FramePosition(robot, "rear", straight.position("rear"),
                                      gain=configuration.gain, name="rear")
            posture = JointPosture(robot, gain=configuration.posture_gain)
            self.stack = Stack([[JointsOnly(self.front), JointsOnly(self.rear)], posture])

    def _configuration_step(self, state, v_los: np.ndarray, dt: float) -> None:
        """Resolve the front/rear tasks (eq. 4.14-4.15), integrate the joint references."""
        p_b, R_b = state.position("base"), state.rotation("base")
        p_f, p_r = end_references(p_b, R_b, v_los, self.configuration.curve_factor,
                                  self.front_length, self.rear_length)
        self.front.set_target(p_f)
        self.rear.set_target(p_r)
        qdot = self.resolution.solve(self.stack, state).zeta[6:]
        self.joint_ref = np.clip(self.joint_ref + qdot * dt, self.robot.joint_lower,
                                 self.robot.joint_upper)

    def __call__(self, q, zeta, t, dt) -> ControlOutput:
        t0 = time.perf_counter()
        state = self._state = self.robot.state(q, out=self._state)
        if self.joint_ref is None:  # hold the initial joint angles (straight with CC off)
            self.joint_ref = np.array(q[7:], dtype=float)
        T, M11 = state.thruster_matrix(), self.inertia.matrix(q)
        t1 = time.perf_counter()
        g = self.guidance.update(state.position("base"), state.rotation("base"))
        self.last_guidance = g
        self.done = self.stop_at_end and g.finished
        if self.configuration is not None:
            self._configuration_step(state, g.v_los, dt)
        tau_c = self.dynamic.wrench(M11, zeta[:6], g.V_ref, np.zeros(6), dt)
        t2 = time.perf_counter()
        result = self.allocator.allocate(T, tau_c)
        t3 = time.perf_counter()
        timing = {"kinematics": t1 - t0, "collision": 0.0, "solve": t2 - t1,
                  "allocation": t3 - t2}
        return ControlOutput(thrust=result.u, joint_ref=self.joint_ref.copy(), V_r=g.V_ref,
                             tau_c=tau_c, allocation=result, timing=timing)
