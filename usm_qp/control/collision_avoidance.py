"""The collision-avoidance controller of thesis fig. 4.10 (section 4.2.1), in two forms.

* ``form = "tasks"`` (the thesis): one switched CA task per CAP (eq. 4.16-4.20) at the top
  level, the directional task tau_D of the end effector below. ``points`` may add modules
  (thesis 4.2.1: more points, more of the body guarded), whose R_o,i is
  ``module_radius`` from the capsule surface. The thesis solves the rear CAP's task with
  the joints only (the "rear problem", base velocities taken from the front one);
  ``rear_joints_only`` wraps the rear points' tasks in :class:`JointsOnly` likewise. It
  is off by default: one SRMTP solve over the whole zeta has no split to respect, and in
  the obstacle course the joints-only rear modules rubbed on the cylinders.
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

Deadlocks (thesis ch. 6, future work): no ``deadlock_progress`` [m] towards the goal in
``deadlock_time`` [s] is counted (``deadlocks``, ``deadlock_times``) and escaped by a
sub-goal beside the blocking obstacle (:mod:`usm_qp.control.deadlock`) that tau_D and the
deactivation rule eq. 4.20 steer to for at most ``escape_timeout`` [s] (``escape_time``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from usm_qp.control.added_mass import BaseInertia
from usm_qp.control.allocation import ThrustAllocator
from usm_qp.control.controllers import ControlOutput
from usm_qp.control.deadlock import DeadlockMonitor, EscapePlanner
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

REAR_POINTS = ("cap_r", "module_0", "module_1", "module_2", "module_3")  # behind the base:
# the thesis' joints-only rear problem


@dataclass(frozen=True)
class AvoidanceParams:
    """Collision-avoidance parameters (thesis 4.2.2 and section 5.4)."""

    form: str = "tasks"  # "tasks" (thesis CA tasks) or "damper" (HQP inequalities)
    points: tuple[str, ...] = ("cap_e", "cap_b", "cap_r")
    radius: float = 1.0  # R_o [m]
    module_radius: float = 0.25  # R_o,i of module points (``module_*`` in points) [m]
    rear_joints_only: bool = False  # tasks form: the thesis' split rear problem (see above)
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
    deadlock_time: float = 8.0  # no progress for this long is a deadlock [s]; 0: off
    deadlock_progress: float = 0.25  # progress: goal distance shrinks by this [m]
    escape_distance: float = 1.5  # escape sub-goal offset beside the obstacle [m]
    escape_timeout: float = 10.0  # give up a sub-goal after this long [s]

    def __post_init__(self) -> None:
        if self.form not in ("tasks", "damper"):
            raise ConfigError(f"avoidance form must be 'tasks' or 'damper', not {self.form!r}")
        for name in ("radius", "cruise_speed", "influence", "goal_tolerance",
                     "deadlock_progress", "escape_distance", "escape_timeout",
                     "module_radius"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"avoidance {name} must be > 0, got {getattr(self, name)}")
        if not self.points and not (self.form == "damper" and self.whole_body):
            raise ConfigError("avoidance points is empty: name at least one CAP or module "
                              "(or use the damper form with whole_body = true)")
        if not self.deadlock_time >= 0:
            raise ConfigError(f"avoidance deadlock_time must be >= 0, got {self.deadlock_time}")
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
        self.joint_ref: np.ndarray | None = None  # from the first q seen (the initial joints)
        self.reached_at: float | None = None
        self.stop_at_goal = stop_at_goal
        self.done = False  # read by the closed loop: the goal has been reached
        p = self.params
        self.monitor = DeadlockMonitor(p.deadlock_time, p.deadlock_progress)
        self.planner = EscapePlanner(world, p.radius, p.escape_distance)
        self.deadlocks = 0  # deadlocks detected
        self.deadlock_times: list[float] = []  # when each was detected [s]
        self.escape_time = 0.0  # total time spent steering to escape sub-goals [s]
        self.subgoal: np.ndarray | None = None  # the escape sub-goal being steered to
        self._escape_since = 0.0
        self._state = None  # one KinematicState, updated in place each tick
        self.ca_tasks: list[CollisionAvoidance] = []  # the tasks form's switched CA tasks
        self.collision_tasks: list = []  # the tasks that query the World (timing split)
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
            self.collision_tasks = [damper]
            return [damper, JointLimits(self.robot, gain=1.0), limits]
        self.ca_tasks = [CollisionAvoidance(self.world, point, self._radius(point), p.ca_gain,
                                            self.goal) for point in p.points]
        self.collision_tasks = list(self.ca_tasks)
        if not p.rear_joints_only:
            return list(self.ca_tasks)
        return [JointsOnly(t) if t.geometry in REAR_POINTS else t for t in self.ca_tasks]

    def _set_target(self, target: np.ndarray) -> None:
        """Steer tau_D (and eq. 4.20's goal direction) to ``target`` [m]."""
        self.directional.set_target(target)
        for task in self.ca_tasks:
            task.set_goal(target)  # eq. 4.20 compares with the direction being steered to

    def _watch(self, state, t: float, dt: float) -> None:
        """Deadlock detection and escape: steer tau_D to a sub-goal beside the obstacle."""
        p_e = state.position("end_effector")
        to_goal = float(np.linalg.norm(p_e - self.goal))
        if self.subgoal is not None:
            self.escape_time += dt
            if (np.linalg.norm(p_e - self.subgoal) < self.params.goal_tolerance
                    or t - self._escape_since > self.params.escape_timeout):
                self.subgoal = None
                self._set_target(self.goal)
                self.monitor.reset(to_goal, t)
        elif self.reached_at is None and self.monitor.update(to_goal, t):
            self.deadlocks += 1
            self.deadlock_times.append(float(t))
            self.subgoal = self.planner.plan(p_e, self.goal)
            self._escape_since = t
            self._set_target(self.subgoal)

    def _radius(self, point: str) -> float:
        """R_o,i [m]: the CAPs' R_o; a module's (capsule surface) ``module_radius``."""
        return self.params.module_radius if point.startswith("module_") else self.params.radius

    def _update_targets(self, state) -> None:
        """Cap the directional rate; face the target with zero roll."""
        p = self.params
        target = self.goal if self.subgoal is None else self.subgoal
        sigma = float(np.linalg.norm(state.position("end_effector") - target))
        self.directional.gain[:] = min(p.directional_gain, p.cruise_speed / max(sigma, 1e-9))
        heading = target - state.position("base")
        if np.linalg.norm(heading) > 1e-6:
            self.orientation.set_target(desired_rotation(heading))

    def reference(self, state, t: float, dt: float) -> np.ndarray:
        """zeta_r [m/s, rad/s] at time t [s]: deadlock watch, targets, stack, resolution.

        Also records the goal's arrival (``reached_at``); the kinematic part of
        :meth:`__call__`, usable on its own in a kinematic loop.
        """
        t0 = time.perf_counter()
        self._watch(state, t, dt)
        self._update_targets(state)
        levels = self.stack.evaluate(state)
        solution = self.resolution.solve_levels(levels)
        queries = sum(task.query_s for task in self.collision_tasks)
        self._split = (queries, time.perf_counter() - t0 - queries)  # [s] World, the rest
        if self.reached_at is None and np.linalg.norm(
                state.position("end_effector") - self.goal) < self.params.goal_tolerance:
            self.reached_at = t
            self.done = self.stop_at_goal
        return solution.zeta

    def __call__(self, q, zeta, t, dt) -> ControlOutput:
        t0 = time.perf_counter()
        state = self._state = self.robot.state(q, out=self._state)
        T, M11 = state.thruster_matrix(), self.inertia.matrix(q)
        t1 = time.perf_counter()
        if self.joint_ref is None:
            self.joint_ref = np.array(q[7:], dtype=float)
        zeta_r = self.reference(state, t, dt)
        V_r = zeta_r[:6]
        self.joint_ref = np.clip(self.joint_ref + zeta_r[6:] * dt,
                                 self.robot.joint_lower, self.robot.joint_upper)
        tau_c = self.dynamic.wrench(M11, zeta[:6], V_r, np.zeros(6), dt)
        t2 = time.perf_counter()
        result = self.allocator.allocate(T, tau_c)
        t3 = time.perf_counter()
        collision = self._split[0]  # the collision tasks' World queries (Coal and rows)
        timing = {"kinematics": t1 - t0, "collision": collision,
                  "solve": t2 - t1 - collision, "allocation": t3 - t2}
        return ControlOutput(thrust=result.u, joint_ref=self.joint_ref.copy(), V_r=V_r,
                             tau_c=tau_c, allocation=result, timing=timing)
