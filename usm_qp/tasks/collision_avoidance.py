"""Collision-avoidance tasks (thesis 4.2.1, eq. 4.16-4.20; docs/collision.md).

* :class:`CollisionAvoidance` is the thesis' CA task tau_CA,i: the position norm between a
  robot point and the closest obstacle surface point with desired norm R_o (eq. 4.16-4.18),
  switched on by eq. 4.19 and off by eq. 4.20. Active, it is the EQUALITY row
  ``n^T J_p zeta = K_CA (R_o - sigma)``; inactive, zero rows (the contract of
  :mod:`usm_qp.tasks.base`), so SRMTP and HQP treat it alike.
* :class:`VelocityDamper` is the HQP inequality ``d_dot >= -xi (d - d_s) / (d_i - d_s)``
  for every (robot geometry, obstacle) pair with d < d_i, written ``A zeta <= b`` with
  ``A = -n^T J_p``; usable at any level.
* :func:`directional_task` is the thesis' tau_D: a :class:`PositionNorm` to the goal with
  desired norm 0.

sigma is Coal's signed distance d [m] from :class:`usm_qp.collision.World` (negative when
penetrating), which equals eq. 4.16's ||p_o - p_CAP|| whenever the CAP is outside.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from usm_qp.errors import TaskError
from usm_qp.tasks.base import Task, TaskKind, TaskRows, check_gain, check_vector
from usm_qp.tasks.position_norm import PositionNorm


def _positive(name: str, what: str, value, allow_zero: bool = False) -> float:
    v = float(check_vector(name, what, value, 1)[0])
    if v < 0 or (v == 0 and not allow_zero):
        raise TaskError(f"task {name!r}: {what} must be {'>= 0' if allow_zero else '> 0'}, "
                        f"got {v}")
    return v


class CollisionAvoidance(Task):
    """Thesis CA task tau_CA for one robot geometry (eq. 4.16-4.20).

    ``geometry`` is a CAP site (``cap_e``, ``cap_b``, ``cap_r``) or a module
    (``module_3``); ``radius`` is R_o [m], ``gain`` K_CA [1/s], ``goal`` the desired
    position [m] whose direction v_d = goal - p decides deactivation.

    Activation (eq. 4.19): active once sigma < R_o. Deactivation (eq. 4.20): inactive
    once sigma >= R_o and v_n^T v_d >= 0, with v_n = p - p_o the vector from the closest
    obstacle point to the robot point (so v_n^T v_d >= 0 means the obstacle is no longer
    between the point and the goal). Without a goal, eq. 4.20 reduces to sigma >= R_o.
    The rule is idempotent: evaluating rows twice at one state gives one answer.
    """

    def __init__(self, world, geometry: str = "cap_e", radius: float = 1.0, gain: float = 1.0,
                 goal=None, name: str | None = None):
        super().__init__(f"collision_avoidance[{geometry}]" if name is None else name,
                         TaskKind.EQUALITY)
        self.world = world
        self.geometry = geometry
        self.radius = _positive(self.name, "radius R_o", radius)
        self.gain = check_gain(self.name, gain, 1)
        self.goal = None if goal is None else check_vector(self.name, "goal", goal, 3)
        self.active = False
        self.query_s = 0.0  # [s] wall time of the last World query

    def set_goal(self, goal) -> None:
        """New desired position [m] (world) for the deactivation rule eq. 4.20."""
        self.goal = None if goal is None else check_vector(self.name, "goal", goal, 3)

    def reset(self) -> None:
        """Forget the activation (start of a new run)."""
        self.active = False

    def update_activation(self, sigma: float, v_n: np.ndarray, p: np.ndarray) -> bool:
        """Apply eq. 4.19 / 4.20 to sigma [m], v_n and the robot point p; returns active."""
        if sigma < self.radius:
            self.active = True
        elif self.active:
            clear = True if self.goal is None else float(v_n @ (self.goal - p)) >= 0.0
            self.active = not clear
        return self.active

    def rows(self, state) -> TaskRows:
        """``n^T J_p zeta = K_CA (R_o - sigma)`` while active, zero rows otherwise."""
        t0 = time.perf_counter()
        dist = self.world.distance(state, self.geometry)
        self.query_s = time.perf_counter() - t0  # [s] the World's query, for timing splits
        was = self.active
        active = self.update_activation(dist.distance, dist.normal, dist.point_robot)
        info = {"distance": dist.distance, "obstacle": dist.obstacle, "active": active,
                "switched": active != was, "point": dist.point_robot}
        if not active:
            return TaskRows.empty(self.name, state.robot.nv, self.kind, info)
        J = dist.J[None]  # n^T J_p(point_robot) at this state
        v = self.gain * (self.radius - dist.distance)
        if not math.isfinite(v[0]):  # the World's rows are finite: a gain set to NaN?
            raise TaskError(f"task {self.name!r}: desired rate not finite (gain "
                            f"{self.gain!r}, R_o {self.radius!r})")
        return TaskRows(self.name, J, v, v, self.kind, info)


class VelocityDamper(Task):
    """Velocity damper ``d_dot >= -xi (d - d_s) / (d_i - d_s)`` for every pair with d < d_i.

    One row per (robot geometry, obstacle) pair within the influence distance d_i [m]
    (``influence``), as ``-n^T J_p zeta <= xi (d - d_s) / (d_i - d_s)`` (INEQUALITY);
    ``safety`` is d_s [m], ``gain`` xi [m/s]. ``geometries`` lists CAPs and/or modules;
    None means the whole body (every CAP and every module). With d_dot = 0 at d = d_s, a
    kinematic loop that honours the rows never brings d below d_s (for small steps).
    """

    def __init__(self, world, geometries: Sequence[str] | None = None, influence: float = 1.0,
                 safety: float = 0.1, gain: float = 0.5, name: str = "velocity_damper"):
        super().__init__(name, TaskKind.INEQUALITY)
        self.world = world
        self.geometries = None if geometries is None else tuple(geometries)
        self.influence = _positive(name, "influence distance d_i", influence)
        self.safety = _positive(name, "safety distance d_s", safety, allow_zero=True)
        if self.safety >= self.influence:
            raise TaskError(f"task {name!r}: safety distance d_s = {self.safety} must be "
                            f"below the influence distance d_i = {self.influence}")
        self.gain = _positive(name, "gain xi", gain)
        self.query_s = 0.0  # [s] wall time of the last World query

    def rows(self, state) -> TaskRows:
        """``-J_d zeta <= xi (d - d_s) / (d_i - d_s)`` for the pairs closer than d_i."""
        t0 = time.perf_counter()
        D = self.world.distances(state, self.geometries, influence=self.influence)
        self.query_s = time.perf_counter() - t0  # [s] the World's query, for timing splits
        info = {"distances": D}
        if len(D) == 0:
            return TaskRows.empty(self.name, state.robot.nv, self.kind, info)
        b = self.gain * (D.distance - self.safety) / (self.influence - self.safety)
        if not math.isfinite(b.sum()):  # the World's rows are finite: a gain set to NaN?
            raise TaskError(f"task {self.name!r}: damper bounds not finite (gain "
                            f"{self.gain!r}, d_s {self.safety!r}, d_i {self.influence!r})")
        return TaskRows(self.name, -D.J, np.full(len(D), -np.inf), b, self.kind,
                                info)


def collision_avoidance_tasks(world, geometries: Sequence[str] = ("cap_e", "cap_b", "cap_r"),
                              radius: float = 1.0, gain: float = 1.0,
                              goal=None) -> list[CollisionAvoidance]:
    """One thesis CA task per geometry (thesis T = {tau_CA,e, tau_CA,b, tau_CA,r})."""
    return [CollisionAvoidance(world, g, radius, gain, goal) for g in geometries]


def directional_task(robot, frame: str, goal, gain: float = 1.0,
                     name: str | None = None) -> PositionNorm:
    """The thesis' directional task tau_D: position norm to the goal, desired 0 (4.2.1)."""
    return PositionNorm(robot, frame, goal, desired=0.0, gain=gain,
                        name=name or f"directional[{frame}]")
