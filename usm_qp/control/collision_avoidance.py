"""The collision-avoidance controller of thesis fig. 4.10 (section 4.2.1), in two forms.

* ``form = "tasks"`` (the thesis): one switched CA task per CAP (eq. 4.16-4.20) at the top
  level, the directional task tau_D of the end effector below. The thesis solves the
  rear CAP's task with the joints only (the "rear problem", base velocities taken from
  the front one); here the rear CAP's task is wrapped in :class:`JointsOnly` likewise.
* ``form = "damper"`` (beyond the thesis, for the HQP): velocity-damper inequalities
  d_dot >= -xi (d - d_s) / (d_i - d_s) for the CAPs, or for every module and CAP with
  ``whole_body``, with the joint limits and base velocity limits (the HQP would otherwise
  swerve at whatever sideways speed the dampers allow, far beyond the thrusters), at the
  top level; tau_D below.

Both stacks end with two regularising levels: the base orientation towards the goal
(zero roll, so the robot stays upright and faces where it goes) and the joint posture.
The resolution (SRMTP or HQP) gives zeta_r: its base part is V_r for the dynamic
controller (eq. 3.6-3.7), its joint part is integrated into the servo references.

The directional task's rate K_dir (0 - sigma) is capped at ``cruise_speed`` [m/s]: the
thesis' unit gain would ask for metres per second per metre of distance to the goal.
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
from usm_qp.guidance import desired_rotation
from usm_qp.kinematics import Robot
from usm_qp.resolutions import Resolution
from usm_qp.stack import Stack
from usm_qp.tasks import (
    BaseVelocityLimits,
    FrameOrientation,
    JointLimits,
    JointPosture,
    JointsOnly,
)
from usm_qp.tasks.collision_avoidance import CollisionAvoidance, VelocityDamper, directional_task

REAR_POINTS = ("cap_r",)  # CAPs behind the base: the thesis' joints-only rear problem


@dataclass(frozen=True)
class AvoidanceParams:
    """Collision-avoidance parameters (thesis 4.2.2 and section 5.4)."""

    form: str = "tasks"  # "tasks" (thesis CA tasks) or "damper" (HQP inequalities)
    points: tuple[str, ...] = ("cap_e", "cap_b", "cap_r")
    radius: float = 1.0  # R_o [m]
    ca_gain: float = 1.0  # K_CA [1/s]
    directional_gain: float = 1.0  # K_dir [1/s]
    cruise_speed: float = 0.5  # cap on the directional rate [m/s]
    whole_body: bool = False  # damper form: every module and CAP
    influence: float = 2.0  # d_i [m]
    safety: float = 0.2  # d_s [m]
    damper_gain: float = 0.5  # xi [m/s]
    orientation_gain: float = 0.5  # [1/s]
    posture_gain: float = 0.2  # [1/s]
    goal_tolerance: float = 0.3  # [m]
    base_speed_limit: tuple[float, float, float] = (0.6, 0.3, 0.3)  # damper form [m/s]
    base_rate_limit: float = 0.3  # damper form, each axis [rad/s]

    def __post_init__(self) -> None:
        if self.form not in ("tasks", "damper"):
            raise ConfigError(f"avoidance form must be 'tasks' or 'damper', not {self.form!r}")
        for name in ("radius", "cruise_speed", "influence", "goal_tolerance"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"avoidance {name} must be > 0, got {getattr(self, name)}")
        if not 0 <= self.safety < self.influence:
            raise ConfigError("avoidance: need 0 <= safety < influence")


class CollisionAvoidanceController:
    """Reactive CA towards a goal for the end effector (thesis fig. 4.10)."""

    def __init__(self, robot: Robot, world, goal, resolution: Resolution,
                 dynamic: DynamicController, allocator: ThrustAllocator,
                 params: AvoidanceParams | None = None, stop_at_goal: bool = False):
        self.robot = robot
        self.world = world
        self.goal = np.asarray(goal, dtype=float)
        if self.goal.shape != (3,) or not np.all(np.isfinite(self.goal)):
            raise ConfigError(f"goal must be a finite [x, y, z] point, got {goal!r}")
        self.resolution = resolution
        self.dynamic = dynamic
        self.allocator = allocator
        self.params = params or AvoidanceParams()
        self.inertia = BaseInertia(robot)
        self.joint_ref = np.zeros(robot.n_joints)
        self.reached_at: float | None = None
        self.stop_at_goal = stop_at_goal
        self.done = False  # read by the closed loop: the goal has been reached
        p = self.params
        self.directional = directional_task(robot, "end_effector", self.goal,
                                            gain=p.directional_gain)
        self.orientation = FrameOrientation(robot, "base", np.eye(3), gain=p.orientation_gain,
                                            name="heading")
        self.stack = Stack([self._avoidance_level(), self.directional, self.orientation,
                            JointPosture(robot, gain=p.posture_gain)])

    def _avoidance_level(self) -> list:
        p = self.params
        if p.form == "damper":
            geometries = None if p.whole_body else p.points
            damper = VelocityDamper(self.world, geometries, influence=p.influence,
                                    safety=p.safety, gain=p.damper_gain)
            limits = BaseVelocityLimits(self.robot, p.base_speed_limit, p.base_rate_limit)
            return [damper, JointLimits(self.robot, gain=1.0), limits]
        self.ca_tasks = [CollisionAvoidance(self.world, point, p.radius, p.ca_gain, self.goal)
                         for point in p.points]
        return [JointsOnly(t) if t.geometry in REAR_POINTS else t for t in self.ca_tasks]

    def _update_targets(self, state) -> None:
        """Cap the directional rate; face the goal with zero roll."""
        p = self.params
        sigma = float(np.linalg.norm(state.position("end_effector") - self.goal))
        self.directional.gain[:] = min(p.directional_gain, p.cruise_speed / max(sigma, 1e-9))
        heading = self.goal - state.position("base")
        if np.linalg.norm(heading) > 1e-6:
            self.orientation.set_target(desired_rotation(heading))

    def __call__(self, q, zeta, t, dt) -> ControlOutput:
        t0 = time.perf_counter()
        state = self.robot.state(q)
        T, M11 = state.thruster_matrix(), self.inertia.matrix(q)
        t1 = time.perf_counter()
        self._update_targets(state)
        levels = self.stack.evaluate(state)
        t2 = time.perf_counter()
        solution = self.resolution.solve_levels(levels)
        if self.reached_at is None and np.linalg.norm(
                state.position("end_effector") - self.goal) < self.params.goal_tolerance:
            self.reached_at = t
            self.done = self.stop_at_goal
        V_r = solution.zeta[:6]
        self.joint_ref = np.clip(self.joint_ref + solution.zeta[6:] * dt,
                                 self.robot.joint_lower, self.robot.joint_upper)
        tau_c = self.dynamic.wrench(M11, zeta[:6], V_r, np.zeros(6), dt)
        t3 = time.perf_counter()
        result = self.allocator.allocate(T, tau_c)
        t4 = time.perf_counter()
        timing = {"kinematics": t1 - t0, "collision": t2 - t1, "solve": t3 - t2,
                  "allocation": t4 - t3}
        return ControlOutput(thrust=result.u, joint_ref=self.joint_ref.copy(), V_r=V_r,
                             tau_c=tau_c, allocation=result, timing=timing)
