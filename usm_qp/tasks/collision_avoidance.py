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
* :class:`WorldQuery` is one World query per kinematic state, shared by the tasks that
  read it: a controller with one CA task per CAP queries the World once per tick for all
  of them (and times that query itself) instead of once per task.

sigma is Coal's signed distance d [m] from :class:`usm_qp.collision.World` (negative when
penetrating), which equals eq. 4.16's ||p_o - p_CAP|| whenever the CAP is outside.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from usm_qp.collision import World, kernels
from usm_qp.collision.distances import check_influence
from usm_qp.errors import ModelError, TaskError
from usm_qp.kinematics import Robot
from usm_qp.tasks.base import Task, TaskKind, TaskRows, check_gain, check_vector
from usm_qp.tasks.position_norm import PositionNorm

if TYPE_CHECKING:
    from usm_qp.collision import Distances

_UNSET = object()  # a WorldQuery that has not run yet


def _positive(name: str, what: str, value, allow_zero: bool = False) -> float:
    v = float(check_vector(name, what, value, 1)[0])
    if v < 0 or (v == 0 and not allow_zero):
        raise TaskError(f"task {name!r}: {what} must be {'>= 0' if allow_zero else '> 0'}, "
                        f"got {v}")
    return v


def check_world(world, what: str) -> World:
    """``world`` if it is a :class:`~usm_qp.collision.World`, else a TaskError."""
    if not isinstance(world, World):
        raise TaskError(f"{what}: world must be a usm_qp.collision.World (World.from_mjcf), "
                        f"got {type(world).__name__}")
    return world


def check_geometries(world: World, geometries, what: str,
                     robot: Robot | None = None) -> tuple[str, ...]:
    """``geometries`` (a list or tuple of robot geometry names) as a tuple. The names
    are checked now against ``robot``'s colliders when the robot is given (a ModelError
    listing the valid names); a world serves any robot, so without one they are checked
    at the first query, against the robot of the state queried."""
    if isinstance(geometries, str) or not isinstance(geometries, list | tuple):
        raise TaskError(f"{what}: geometries must be a list of robot geometry names (CAPs "
                        f"such as 'cap_e', modules), got {geometries!r}")
    for g in geometries:
        if not isinstance(g, str) or not g:
            raise TaskError(f"{what}: each robot geometry must be a name, got {g!r} in "
                            f"geometries")
    if robot is not None:
        if not isinstance(robot, Robot):
            raise TaskError(f"{what}: robot must be a usm_qp.Robot or None, got "
                            f"{type(robot).__name__}")
        colliders = world.colliders(robot)
        for g in geometries:
            colliders.collider_index(g)
    return tuple(geometries)


class WorldQuery:
    """The World's rows for some robot geometries at one kinematic state, computed once.

    ``geometries`` (CAPs and/or modules; None: every collider) against every obstacle
    closer than ``influence`` [m] (inf: every obstacle, whatever its distance); the
    names are checked against ``robot`` when given, else at the first query.
    :meth:`at` runs :meth:`usm_qp.collision.World.distances` the first time it sees a
    state update and returns the same rows until the next one (a
    :class:`~usm_qp.kinematics.KinematicState` gets a new read-only ``q`` at every
    update: that is what is compared), so the tasks sharing a query cost one query per
    tick, and their owner can run it first and time it as the tick's collision step.
    """

    def __init__(self, world, geometries: Sequence[str] | None = None,
                 influence: float = math.inf, robot: Robot | None = None):
        self.world = check_world(world, "WorldQuery")
        checked = check_geometries(world, () if geometries is None else geometries,
                                   "WorldQuery", robot)
        self.geometries = None if geometries is None else checked
        self.influence = check_influence(influence, "WorldQuery: influence")
        self._state, self._q = _UNSET, None
        self._rows: Distances | None = None
        self._nearest: dict[int, int] = {}

    def at(self, state) -> Distances:
        """The rows at ``state`` (queried on the first call after each state update)."""
        if state is not self._state or state.q is not self._q:
            self._rows = self.world.distances(state, self.geometries, self.influence)
            self._nearest = {}
            self._state, self._q = state, state.q
        return self._rows

    def nearest(self, state, geometry: str) -> np.ndarray:
        """The row (view of ``Distances.F``) of ``geometry``'s nearest obstacle at
        ``state``: :meth:`World.distance` read from the shared query. ModelError when no
        obstacle has a finite distance."""
        D = self.at(state)
        i = self.world.colliders(state.robot).collider_index(geometry)
        k = self._nearest.get(i)
        if k is None:
            rows = np.flatnonzero(D.F[:, 0] == i)
            if not len(rows):
                self._no_row(geometry)
            k = self._nearest[i] = int(rows[D.F[rows, 2].argmin()])
        return D.F[k]


    def _no_row(self, geometry: str) -> None:
        """Why :meth:`nearest` has no row for ``geometry``: outside the query, or no
        obstacle at a finite distance within the influence."""
        if self.geometries is not None and geometry not in self.geometries:
            raise ModelError(f"WorldQuery.nearest: geometry {geometry!r} is not among the "
                             f"query's geometries ({', '.join(self.geometries)})")
        raise ModelError(f"no finite distance from {geometry!r} to any obstacle within "
                         f"{self.influence:g} m")


class CollisionAvoidance(Task):
    """Thesis CA task tau_CA for one robot geometry (eq. 4.16-4.20).

    ``geometry`` is a CAP site (``cap_e``, ``cap_b``, ``cap_r``) or a module
    (``module_3``); ``radius`` is R_o [m], ``gain`` K_CA [1/s], ``goal`` the desired
    position [m] whose direction v_d = goal - p decides deactivation. ``query``: a
    :class:`WorldQuery` (influence inf) shared with other CA tasks, which must cover
    ``geometry``; None: the task's own. ``robot``: the robot the task serves, against
    whose colliders ``geometry`` is checked now (None: at the first :meth:`rows`, against
    the state's robot; a world serves any robot).

    Activation (eq. 4.19): active once sigma < R_o. Deactivation (eq. 4.20): inactive
    once sigma >= R_o and v_n^T v_d >= 0, with v_n = p - p_o the vector from the closest
    obstacle point to the robot point (so v_n^T v_d >= 0 means the obstacle is no longer
    between the point and the goal). Without a goal, eq. 4.20 reduces to sigma >= R_o.
    The rule is idempotent: evaluating rows twice at one state gives one answer.
    """

    def __init__(self, world, geometry: str = "cap_e", radius: float = 1.0, gain: float = 1.0,
                 goal=None, name: str | None = None, query: WorldQuery | None = None,
                 robot: Robot | None = None):
        super().__init__(f"collision_avoidance[{geometry}]" if name is None else name,
                         TaskKind.EQUALITY)
        self.world = check_world(world, f"task {self.name!r}")
        if not isinstance(geometry, str):
            raise TaskError(f"task {self.name!r}: geometry must be a robot geometry name "
                            f"(a CAP such as 'cap_e', or a module), got {geometry!r}")
        self.geometry = check_geometries(world, [geometry], f"task {self.name!r}", robot)[0]
        self.radius = _positive(self.name, "radius R_o", radius)
        self.gain = check_gain(self.name, gain, 1)
        self.goal = None if goal is None else check_vector(self.name, "goal", goal, 3)
        if query is not None and not (isinstance(query, WorldQuery) and query.world is world
                                      and query.influence == math.inf
                                      and (query.geometries is None
                                           or geometry in query.geometries)):
            raise TaskError(f"task {self.name!r}: query must be a WorldQuery of the same "
                            f"world with influence inf that covers {geometry!r}")
        self.query = WorldQuery(world, (geometry,)) if query is None else query
        self.active = False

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
        row = self.query.nearest(state, self.geometry)  # [., obstacle, d, p, n, p_o, J]
        sigma, point = float(row[2]), row[3:6]
        was = self.active
        active = self.update_activation(sigma, row[6:9], point)
        info = {"distance": sigma, "obstacle": self.world.obstacle_names[int(row[1])],
                "active": active, "switched": active != was, "point": point.copy()}
        if not active:
            return TaskRows.empty(self.name, state.robot.nv, self.kind, info)
        v = self.gain * (self.radius - sigma)
        if not math.isfinite(v[0]):  # the World's rows are finite: a gain set to NaN?
            raise TaskError(f"task {self.name!r}: desired rate not finite (gain "
                            f"{self.gain!r}, R_o {self.radius!r})")
        return TaskRows(self.name, row[None, kernels.COLUMNS:], v, v, self.kind, info)


class VelocityDamper(Task):
    """Velocity damper ``d_dot >= -xi (d - d_s) / (d_i - d_s)`` for every pair with d < d_i.

    One row per (robot geometry, obstacle) pair within the influence distance d_i [m]
    (``influence``), as ``-n^T J_p zeta <= xi (d - d_s) / (d_i - d_s)`` (INEQUALITY);
    ``safety`` is d_s [m], ``gain`` xi [m/s]. ``geometries`` lists CAPs and/or modules;
    None means the whole body (every CAP and every module). With d_dot = 0 at d = d_s, a
    kinematic loop that honours the rows never brings d below d_s (for small steps).
    Its World query is :attr:`query` (a :class:`WorldQuery`), which an owner may run
    first to time it. ``robot``: as for :class:`CollisionAvoidance` (checks the names
    now).
    """

    def __init__(self, world, geometries: Sequence[str] | None = None, influence: float = 1.0,
                 safety: float = 0.1, gain: float = 0.5, name: str = "velocity_damper",
                 robot: Robot | None = None):
        super().__init__(name, TaskKind.INEQUALITY)
        self.world = check_world(world, f"task {name!r}")
        checked = check_geometries(world, () if geometries is None else geometries,
                                   f"task {name!r}", robot)  # the robot too, when given
        self.geometries = None if geometries is None else checked
        self.influence = _positive(name, "influence distance d_i", influence)
        self.safety = _positive(name, "safety distance d_s", safety, allow_zero=True)
        if self.safety >= self.influence:
            raise TaskError(f"task {name!r}: safety distance d_s = {self.safety} must be "
                            f"below the influence distance d_i = {self.influence}")
        self.gain = _positive(name, "gain xi", gain)
        self.query = WorldQuery(world, self.geometries, self.influence)
        self._lower: np.ndarray = np.zeros(0)  # -inf per row (reused while the count holds)

    def rows(self, state) -> TaskRows:
        """``-J_d zeta <= xi (d - d_s) / (d_i - d_s)`` for the pairs closer than d_i."""
        D = self.query.at(state)
        info = {"distances": D}
        if len(D) == 0:
            return TaskRows.empty(self.name, state.robot.nv, self.kind, info)
        b = self.gain * (D.distance - self.safety) / (self.influence - self.safety)
        if not math.isfinite(b.sum()):  # the World's rows are finite: a gain set to NaN?
            raise TaskError(f"task {self.name!r}: damper bounds not finite (gain "
                            f"{self.gain!r}, d_s {self.safety!r}, d_i {self.influence!r})")
        if len(self._lower) != len(D):
            self._lower = np.full(len(D), -np.inf)
            self._lower.setflags(write=False)
        return TaskRows(self.name, -D.J, self._lower, b, self.kind, info)


def collision_avoidance_tasks(world, geometries: Sequence[str] = ("cap_e", "cap_b", "cap_r"),
                              radius: float = 1.0, gain: float = 1.0, goal=None,
                              robot: Robot | None = None) -> list[CollisionAvoidance]:
    """One thesis CA task per geometry (thesis T = {tau_CA,e, tau_CA,b, tau_CA,r});
    ``robot``: as for :class:`CollisionAvoidance`."""
    check_world(world, "collision_avoidance_tasks")
    geometries = check_geometries(world, geometries, "collision_avoidance_tasks", robot)
    return [CollisionAvoidance(world, g, radius, gain, goal) for g in geometries]


def directional_task(robot, frame: str, goal, gain: float = 1.0,
                     name: str | None = None) -> PositionNorm:
    """The thesis' directional task tau_D: position norm to the goal, desired 0 (4.2.1)."""
    return PositionNorm(robot, frame, goal, desired=0.0, gain=gain,
                        name=f"directional[{frame}]" if name is None else name)
