"""The collision-avoidance controller of thesis fig. 4.10 (section 4.2.1), in two forms.

* ``form = "tasks"`` (the thesis): one switched CA task per CAP (eq. 4.16-4.20) at the top
  level, the directional task tau_D of the end effector below. ``points`` may add modules
  (thesis 4.2.1: more points, more of the body guarded), whose R_o,i is
  ``module_radius`` from the capsule surface. The thesis solves the rear CAP's task with
  the joints only (the "rear problem", base velocities taken from the front one);
  ``rear_joints_only`` wraps the tasks of the points behind the base (on the kinematic
  chain from the base to the ``rear`` frame) in :class:`JointsOnly` likewise. It is off
  by default: one SRMTP solve over the whole zeta has no split to respect, and in the
  obstacle course the joints-only rear modules rubbed on the cylinders.
* ``form = "damper"`` (beyond the thesis, for the HQP): velocity-damper inequalities
  d_dot >= -xi (d - d_s) / (d_i - d_s) for the points, or for every module and CAP with
  ``whole_body``, with the joint limits and base velocity limits (the HQP would otherwise
  swerve at whatever sideways speed the dampers allow, far beyond the thrusters), at the
  top level; tau_D below.

Unset, the form follows the resolution: ``tasks`` for SRMTP, ``damper`` for the QPs.
``points`` unset are the robot's CAPs. With ``self_collision`` the top level also holds
the self-collision task of the non-adjacent module pairs
(:class:`~usm_qp.tasks.self_collision.SelfCollision`): its damper form beside the
obstacle dampers, its switched form (the thesis' eq. 4.19-4.20 per pair) beside the CA
tasks; both the obstacles and the body itself are safety, so they share the top priority.

Both stacks end with two regularising levels: the base orientation towards the goal
(zero roll, so the robot stays upright and faces where it goes) and the joint posture.
The resolution (SRMTP or HQP) gives zeta_r: its base part is V_r for the dynamic
controller (eq. 3.6-3.7), its joint part is integrated into the servo references.

The directional task's rate K_dir (0 - sigma) is capped at ``cruise_speed`` [m/s]: the
thesis' unit gain would ask for metres per second per metre of distance to the goal.

Deadlocks (thesis ch. 6, future work): no ``deadlock_progress`` [m] towards the goal in
``deadlock_time`` [s] is counted and escaped by a sub-goal beside the blocking obstacle
(:mod:`usm_qp.control.deadlock`) that tau_D and the deactivation rule eq. 4.20 steer to
for at most ``escape_timeout`` [s]; :meth:`CollisionAvoidanceController.diagnostics`
reports them.
"""

from __future__ import annotations

import copy
import math
import time
from typing import Literal

import numpy as np
from pydantic import model_validator

from usm_qp.checks import as_vector, clip_into
from usm_qp.collision import World
from usm_qp.control.added_mass import AddedMassParams
from usm_qp.control.allocation import ThrustAllocator
from usm_qp.control.controllers import (
    BaseMatrices,
    Controller,
    ControlOutput,
    check_allocator,
    check_robot,
)
from usm_qp.control.deadlock import DeadlockMonitor, EscapePlanner
from usm_qp.control.dynamic import NO_ACCELERATION, DynamicController
from usm_qp.errors import ControlError
from usm_qp.guidance import desired_rotation
from usm_qp.kinematics import Robot
from usm_qp.params import F, Params
from usm_qp.resolutions import SRMTP, Resolution
from usm_qp.stack import Stack
from usm_qp.tasks import (
    BaseVelocityLimits,
    FrameOrientation,
    JointLimits,
    JointPosture,
    JointsOnly,
    LinearInequality,
    TaskKind,
)
from usm_qp.tasks.collision_avoidance import (
    CollisionAvoidance,
    VelocityDamper,
    WorldQuery,
    directional_task,
)
from usm_qp.tasks.self_collision import SelfCollision

AvoidanceForm = Literal["tasks", "damper"]


class AvoidanceParams(Params):
    """Collision-avoidance parameters (thesis 4.2.2 and section 5.4; dampers beyond it)."""

    error = ControlError

    form: AvoidanceForm | None = F(None, "tasks (thesis CA tasks) or damper (HQP "
                                   "inequalities); unset: tasks for srmtp, damper otherwise")
    points: tuple[str, ...] | None = F(None, "protected CAPs (or modules); unset: the "
                                       "robot's CAPs", min_length=1)
    radius: float = F(1.0, "R_o, desired minimum obstacle distance [m]", gt=0.0)
    ca_gain: float = F(1.0, "K_CA [1/s]", ge=0.0)
    directional_gain: float = F(1.0, "K_dir of the directional task [1/s]", ge=0.0)
    cruise_speed: float = F(0.5, "cap on the directional task's rate [m/s]", gt=0.0)
    whole_body: bool = F(False, "damper form: protect every module and CAP")
    influence: float | None = F(None, "damper influence distance d_i [m]; unset: R_o + 1 m",
                                gt=0.0)
    safety: float | None = F(None, "damper safety distance d_s [m]; unset: R_o", ge=0.0)
    damper_gain: float | None = F(None, "damper xi [m/s]; unset: K_CA (d_i - d_s)", gt=0.0)
    base_speed_limit: tuple[float, float, float] = F(
        (0.6, 0.3, 0.3), "damper form: base speed limits [surge, sway, heave] [m/s]")
    base_rate_limit: float = F(0.3, "damper form: base angular rate limit, each axis [rad/s]",
                               gt=0.0)
    orientation_gain: float = F(0.5, "gain of the heading level [1/s]", ge=0.0)
    posture_gain: float = F(0.2, "gain of the posture level [1/s]", ge=0.0)
    goal_tolerance: float = F(0.3, "end-effector distance that counts as arrived [m]", gt=0.0)
    stop_at_goal: bool = F(True, "end the run when the goal is reached")
    module_radius: float = F(0.25, "tasks form: R_o of module points (capsule surface) [m]",
                             gt=0.0)
    rear_joints_only: bool = F(False, "tasks form: the thesis' joints-only rear problem for "
                               "the points behind the base")
    self_collision: bool = F(False, "keep non-adjacent modules apart (top level)")
    self_safety: float = F(0.05, "self-collision safety distance d_s [m]", ge=0.0)
    self_influence: float = F(0.3, "self-collision influence distance d_i [m]", gt=0.0)
    self_gain: float = F(0.5, "self-collision xi [m/s] (feedback gain xi / (d_i - d_s))",
                         gt=0.0)
    deadlock_time: float = F(8.0, "no progress for this long is a deadlock [s]; 0: off",
                             ge=0.0)
    deadlock_progress: float = F(0.25, "progress that resets the deadlock clock [m]", gt=0.0)
    escape_distance: float = F(1.5, "escape sub-goal offset beside the obstacle [m]", gt=0.0)
    escape_timeout: float = F(10.0, "longest pursuit of one escape sub-goal [s]", gt=0.0)

    @model_validator(mode="after")
    def _distances(self) -> AvoidanceParams:
        if not self.safety_distance < self.influence_distance:
            key = ("influence" if self.influence is not None else
                   "safety" if self.safety is not None else "radius")
            raise ValueError(f"{key}: the damper's influence distance d_i = "
                             f"{self.influence_distance:g} m (influence, or radius + 1 m) must "
                             f"exceed its safety distance d_s = {self.safety_distance:g} m "
                             f"(safety, or radius)")
        if not self.self_safety < self.self_influence:
            raise ValueError(f"self_influence: {self.self_influence:g} m must exceed "
                             f"self_safety = {self.self_safety:g} m")
        if any(v <= 0.0 for v in self.base_speed_limit):
            raise ValueError(f"base_speed_limit: every limit must be > 0, got "
                             f"{list(self.base_speed_limit)}")
        return self

    @property
    def safety_distance(self) -> float:
        """d_s [m] of the dampers: ``safety``, or R_o."""
        return self.radius if self.safety is None else self.safety

    @property
    def influence_distance(self) -> float:
        """d_i [m] of the dampers: ``influence``, or R_o + 1 m."""
        return self.radius + 1.0 if self.influence is None else self.influence

    @property
    def damper_rate(self) -> float:
        """xi [m/s]: ``damper_gain``, or K_CA (d_i - d_s), which makes the damper
        d_dot >= -K_CA (d - d_s), the CA gain's rate (K_CA at least 1e-3 /s)."""
        if self.damper_gain is not None:
            return self.damper_gain
        return max(self.ca_gain, 1e-3) * (self.influence_distance - self.safety_distance)



def _norm(v: np.ndarray) -> float:
    """||v|| of a small vector (np.linalg.norm's sqrt(v . v), without its overhead)."""
    return math.sqrt(v @ v)


def rear_points(robot: Robot, world) -> set[str]:
    """The robot geometries behind the base: those carried by the joints of the kinematic
    chain from the base to the ``rear`` frame (the thesis' "rear problem", 4.2.1)."""
    model = robot.model
    rear_joint = model.frames[robot.frame_id("rear")].parentJoint
    chain = set(model.supports[rear_joint]) - {0, 1}  # universe and the base's free joint
    colliders = world.colliders(robot)
    return {obj.name for obj in colliders.geometry.geometryObjects
            if obj.parentJoint in chain}


class CollisionAvoidanceController(Controller):
    """Reactive CA towards a goal [m] for the end effector (thesis fig. 4.10).

    ``hydro``: the added-mass model of M11 (rho, axial added mass; the simulator's
    HydroParams fit; None: the defaults).
    """

    def __init__(self, robot: Robot, world, goal, resolution: Resolution,
                 dynamic: DynamicController, allocator: ThrustAllocator,
                 params: AvoidanceParams | None = None, hydro: AddedMassParams | None = None):
        if params is not None and not isinstance(params, AvoidanceParams):
            raise ControlError(f"CollisionAvoidanceController: params must be an "
                               f"AvoidanceParams, got {type(params).__name__}")
        if not isinstance(resolution, Resolution):
            raise ControlError(f"CollisionAvoidanceController: resolution must be a "
                               f"Resolution, got {type(resolution).__name__}")
        if not isinstance(world, World):
            raise ControlError(f"CollisionAvoidanceController: world must be a "
                               f"usm_qp.World (World.from_mjcf(scene)), got "
                               f"{type(world).__name__}")
        if not isinstance(dynamic, DynamicController):
            raise ControlError(f"CollisionAvoidanceController: dynamic must be a "
                               f"DynamicController, got {type(dynamic).__name__}")
        self.robot = check_robot(robot, "CollisionAvoidanceController")
        self.world = world
        self.goal = as_vector(goal, "CollisionAvoidanceController: goal [m]", 3,
                              error=ControlError)
        self.resolution, self.dynamic = resolution, dynamic
        self.allocator = check_allocator(allocator, "CollisionAvoidanceController")
        self.params = p = params or AvoidanceParams()
        self.form = p.form or ("tasks" if isinstance(resolution, SRMTP) else "damper")
        self.points = self._points()
        self.matrices = BaseMatrices(robot, owner="CollisionAvoidanceController", hydro=hydro)
        self.inertia = self.matrices.inertia
        self._joint_lower, self._joint_upper = robot.joint_lower, robot.joint_upper  # once
        self.joint_ref: np.ndarray | None = None  # from the first q seen (the initial joints)
        self.reached_at: float | None = None  # when the goal was reached [s]
        self.monitor = DeadlockMonitor(p.deadlock_time, p.deadlock_progress)
        self.planner = EscapePlanner(world, p.radius, p.escape_distance)
        self.deadlock_times: list[float] = []  # when each deadlock was detected [s]
        self.escape_time = 0.0  # total time spent steering to escape sub-goals [s]
        self.subgoal: np.ndarray | None = None  # the escape sub-goal being steered to
        self._escape_since = 0.0
        self._state = None  # one KinematicState, updated in place each tick
        self.collision_s = 0.0  # [s] the last tick's collision queries (timed here)
        self.ca_tasks: list[CollisionAvoidance] = []  # the tasks form's switched CA tasks
        self.queries: list = []  # the tick's collision queries, run first and timed
        self.directional = directional_task(robot, "end_effector", self.goal,
                                            gain=p.directional_gain)
        self.orientation = FrameOrientation(robot, "base", np.eye(3), gain=p.orientation_gain,
                                            name="heading")
        self.stack = Stack([self._avoidance_level(), self.directional, self.orientation,
                            JointPosture(robot, gain=p.posture_gain)])

    def _points(self) -> tuple[str, ...]:
        """The protected geometries: ``params.points`` or the robot's CAPs (checked)."""
        colliders = self.world.colliders(self.robot)
        points = self.params.points or colliders.names[:colliders.n_caps]
        unknown = [p for p in points if p not in colliders.names]
        if unknown:
            raise ControlError(f"CollisionAvoidanceController: points: unknown geometry "
                               f"{unknown[0]!r}; valid: {', '.join(colliders.names)}")
        if not points and not (self.form == "damper" and self.params.whole_body):
            raise ControlError("CollisionAvoidanceController: no points to protect: the "
                               "robot has no CAPs; name modules in points")
        self._modules = set(colliders.module_names)
        return tuple(points)

    def _avoidance_level(self) -> list:
        """The top level: the obstacle tasks of the form, and self-collision if asked."""
        p = self.params
        if self.form == "damper":
            damper = VelocityDamper(self.world, None if p.whole_body else self.points,
                                    influence=p.influence_distance, safety=p.safety_distance,
                                    gain=p.damper_rate)
            limits = BaseVelocityLimits(self.robot, p.base_speed_limit, p.base_rate_limit)
            self.queries = [damper.query.at]
            level = [damper, JointLimits(self.robot, gain=1.0), limits]
        else:  # one World query for every CA task (their nearest obstacles)
            query = WorldQuery(self.world, self.points)
            self.ca_tasks = [CollisionAvoidance(self.world, point, self._radius(point),
                                                p.ca_gain, self.goal, query=query)
                             for point in self.points]
            self.queries = [query.at]
            rear = rear_points(self.robot, self.world) if p.rear_joints_only else set()
            level = [JointsOnly(t) if t.geometry in rear else t for t in self.ca_tasks]
        if p.self_collision:
            task = SelfCollision(self.robot, safety=p.self_safety, influence=p.self_influence,
                                 gain=p.self_gain,
                                 form="damper" if self.form == "damper" else "switched")
            self.queries.append(task.distances)
            level.append(task)
        return level

    def _radius(self, point: str) -> float:
        """R_o,i [m]: the CAPs' R_o; a module's (capsule surface) ``module_radius``."""
        return self.params.module_radius if point in self._modules else self.params.radius

    def _set_target(self, target: np.ndarray) -> None:
        """Steer tau_D (and eq. 4.20's goal direction) to ``target`` [m]."""
        self.directional.set_target(target)
        for task in self.ca_tasks:
            task.set_goal(target)  # eq. 4.20 compares with the direction being steered to

    def _watch(self, p_e: np.ndarray, t: float, dt: float) -> None:
        """Deadlock detection and escape: steer tau_D to a sub-goal beside the obstacle
        (``p_e`` [m]: the end effector's position at the tick)."""
        to_goal = _norm(p_e - self.goal)
        if self.subgoal is not None:
            self.escape_time += dt
            if (_norm(p_e - self.subgoal) < self.params.goal_tolerance
                    or t - self._escape_since > self.params.escape_timeout):
                self.subgoal = None
                self._set_target(self.goal)
                self.monitor.reset(to_goal, t)
        elif self.reached_at is None and self.monitor.update(to_goal, t):
            self.deadlock_times.append(float(t))
            self.subgoal = self.planner.plan(p_e, self.goal)
            self._escape_since = t
            self._set_target(self.subgoal)

    @property
    def deadlocks(self) -> int:
        """Deadlocks detected so far."""
        return len(self.deadlock_times)

    def _update_targets(self, p_e: np.ndarray, p_b: np.ndarray) -> None:
        """Cap the directional rate; face the target with zero roll (``p_e``, ``p_b``
        [m]: the end effector's and the base's positions at the tick)."""
        p = self.params
        target = self.goal if self.subgoal is None else self.subgoal
        sigma = _norm(p_e - target)
        self.directional.gain[:] = min(p.directional_gain, p.cruise_speed / max(sigma, 1e-9))
        heading = target - p_b
        if _norm(heading) > 1e-6:
            # desired_rotation builds a rotation (eq. 4.4): set, not re-validated per tick
            self.orientation.target = desired_rotation(heading)

    def reference(self, state, t: float, dt: float) -> np.ndarray:
        """zeta_r [m/s, rad/s] at time t [s]: deadlock watch, targets, stack, resolution.

        The tick's collision queries (one World query for every CA task or damper, and
        the self-collision pairs) run first, timed (``collision_s``); the tasks then read
        their result. Also records the goal's arrival (``reached_at``); the kinematic part
        of :meth:`__call__`, usable on its own in a kinematic loop.
        """
        p_e = state.position("end_effector")  # read once for the watch, targets, arrival
        self._watch(p_e, t, dt)
        self._update_targets(p_e, state.position("base"))
        t0 = time.perf_counter()
        for query in self.queries:
            query(state)
        self.collision_s = time.perf_counter() - t0
        solution = self.resolution.solve_levels(self.stack.evaluate(state))
        if self.reached_at is None and _norm(p_e - self.goal) < self.params.goal_tolerance:
            self.reached_at = t
            self.done = self.params.stop_at_goal
        return solution.zeta

    def __call__(self, q, zeta, t, dt) -> ControlOutput:
        t0 = time.perf_counter()
        state = self._state = self.robot.state(q, out=self._state)
        T, M11 = self.matrices.at(q, state)
        t1 = time.perf_counter()
        if self.joint_ref is None:
            self.joint_ref = np.array(q[7:], dtype=float)
        zeta_r = self.reference(state, t, dt)
        V_r = zeta_r[:6]
        joint_ref = self.joint_ref + zeta_r[6:] * dt  # clipped to the joint limits
        self.joint_ref = clip_into(joint_ref, self._joint_lower, self._joint_upper)
        tau_c = self.dynamic.wrench(M11, zeta[:6], V_r, NO_ACCELERATION, dt)
        t2 = time.perf_counter()
        result = self.allocator.allocate(T, tau_c)
        t3 = time.perf_counter()
        collision = self.collision_s  # the World (and self-collision) queries
        timing = {"kinematics": t1 - t0, "collision": collision,
                  "solve": t2 - t1 - collision, "allocation": t3 - t2}
        return ControlOutput(thrust=result.u, joint_ref=self.joint_ref.copy(), V_r=V_r,
                             tau_c=tau_c, allocation=result, timing=timing)

    def _shared(self) -> tuple:
        pairs = tuple(task.pairs for level in self.stack.levels for task in level
                      if isinstance(task, SelfCollision))  # Coal workspaces, like the world's
        return (*super()._shared(), self.world, *pairs)

    def warm_up(self, q, zeta, t: float, dt: float) -> None:
        """:meth:`Controller.warm_up`, and, for a QP resolution on a stack with inequality
        rows, a copy of the resolution on a one-row stack whose QP binds (the kernels of
        a level's QP, which the first tick may not reach)."""
        super().warm_up(q, zeta, t, dt)
        inequalities = any(task.kind is not TaskKind.EQUALITY for level in self.stack.levels
                           for task in level)
        if inequalities and not isinstance(self.resolution, SRMTP):
            row = np.zeros((1, self.robot.nv))
            row[0, 0] = -1.0  # surge >= 1 m/s: the zero candidate violates it
            stack = Stack([LinearInequality(row, np.array([-1.0]), name="warm_up")])
            copy.deepcopy(self.resolution).solve(stack, None)

    def diagnostics(self) -> dict:
        """Resolution and allocator diagnostics, the goal's arrival, the deadlocks and
        escapes, and the form and R_o that ran."""
        return super().diagnostics() | {
            "goal_reached_at": self.reached_at,
            "deadlock_times": list(self.deadlock_times),
            "escape_time_s": float(self.escape_time),
            "avoidance_form": self.form,
            "radius": self.params.radius,
        }
