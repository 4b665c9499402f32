"""Signed distances between the robot and the obstacles, and their Jacobians (thesis 4.2.1).

Sign conventions (docs/collision.md):

* ``distance`` d [m] is Coal's signed distance: positive when apart, negative when
  penetrating (minus the penetration depth);
* ``normal`` n is the unit vector along which the robot must move to increase d: from the
  obstacle's witness point towards the robot's when apart, so that always
  ``point_robot = point_obstacle + d n``;
* the distance Jacobian is ``d_dot = n^T J_p(point_robot) zeta`` with J_p the world-frame
  point Jacobian of the robot-side witness point on its body (obstacles are static), the
  derivative of eq. 4.16 used by eq. 4.18 and by the velocity damper.

Degenerate queries (Coal returns a zero normal, e.g. a CAP exactly at a sphere's centre)
fall back to the direction from the obstacle geom's centre to the robot's witness point,
then to world +z; the obstacle witness point is then ``point_robot - d n``. Never NaN.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import coal
import numpy as np

from usm_qp.checks import as_choice, as_float, as_matrix, as_vector
from usm_qp.collision import kernels
from usm_qp.collision.distances import Distance, Distances, check_influence
from usm_qp.collision.pairs import PairWorkspace
from usm_qp.collision.robot_geometry import ModuleShape, RobotColliders
from usm_qp.collision.scene import Obstacle, load_obstacles
from usm_qp.errors import ModelError, StateError
from usm_qp.kinematics import KinematicState, Robot

if TYPE_CHECKING:
    from collections.abc import Sequence


def _robot(state, what: str) -> Robot:
    """``state.robot``; a StateError naming the call unless ``state`` is a KinematicState."""
    if not isinstance(state, KinematicState):
        raise StateError(f"{what}: state must be a KinematicState (robot.state(q)), got "
                         f"{type(state).__name__}")
    return state.robot


def _rows_per_index(value, what: str, k: int) -> np.ndarray:
    """A (k, 3) float matrix: one row per collider index; StateError naming ``what``."""
    rows = as_matrix(value, what, (None, 3), error=StateError)
    if len(rows) != k:
        raise StateError(f"{what} must be {k} x 3 (one row per collider_idx entry), got "
                         f"{len(rows)} x 3")
    return rows


class World:
    """Static obstacles as Coal shapes, queried against a robot's CAPs and modules.

    ``tolerance`` is GJK's and EPA's (Coal's ``gjk_tolerance`` / ``epa_tolerance``) [m].
    The robot's colliders are built on first use from ``state.robot`` (CAP points and
    module capsules, or cylinders with ``module_shape="cylinder"``).
    """

    def __init__(self, obstacles: list[Obstacle], path: Path | None = None,
                 module_shape: ModuleShape = "capsule", tolerance: float = 1e-9):
        if path is not None and not isinstance(path, str | Path):
            raise ModelError(f"World: path must be the scene's file path or None, got "
                             f"{path!r}")
        if not isinstance(obstacles, list | tuple):
            raise ModelError(f"World: obstacles must be a list of Obstacle (see "
                             f"load_obstacles), got {type(obstacles).__name__}")
        if not obstacles:
            raise ModelError(f"{path or 'world'}: no obstacles")
        if not all(isinstance(o, Obstacle) for o in obstacles):
            raise ModelError("World: obstacles must be a list of Obstacle (see "
                             "load_obstacles), or use World.from_mjcf(path)")
        tolerance = as_float(tolerance, "World: tolerance", gt=0.0, error=ModelError)
        module_shape = as_choice(module_shape, "World: module_shape", ("capsule", "cylinder"),
                                 error=ModelError)
        self.obstacles = list(obstacles)
        self.path = path
        self.module_shape = module_shape
        self.tolerance = float(tolerance)
        self.obstacle_names = [o.name for o in self.obstacles]
        self._geoms = [g for o in self.obstacles for g in o.geoms]
        self._owner_array = np.array([i for i, o in enumerate(self.obstacles) for _ in o.geoms],
                                     dtype=np.intp)  # the obstacle of each geom
        lower = np.array([g.aabb_lower for g in self._geoms])  # (G, 3) world AABBs
        upper = np.array([g.aabb_upper for g in self._geoms])
        capsule = np.array([g.capsule for g in self._geoms])  # (G, 7) [a, b, radius]
        axis = capsule[:, 3:6] - capsule[:, :3]
        self._bounds = np.ascontiguousarray(np.column_stack([  # the broad phase's rows
            (lower + upper) / 2, (upper - lower) / 2, capsule[:, :3], axis, capsule[:, 6],
            np.linalg.norm(axis, axis=1)]))
        self._centre = np.array([g.placement.translation for g in self._geoms])
        self._robot = None

    @classmethod
    def from_mjcf(cls, path: str | Path, **kwargs) -> World:
        """Obstacles of a scene MJCF (bodies/geoms named ``obstacle_*``); see scene.py."""
        return cls(load_obstacles(path), Path(path), **kwargs)

    def colliders(self, robot: Robot) -> RobotColliders:
        """The robot's colliders (built once per robot, with the pair workspace)."""
        if self._robot is not robot:
            if not isinstance(robot, Robot):
                raise ModelError(f"World.colliders: robot must be a usm_qp.Robot, got "
                                 f"{type(robot).__name__}")
            rc = RobotColliders.from_robot(robot, self.module_shape)
            self._pairs = PairWorkspace(rc, self._geoms, self.tolerance)
            self._rc, self._robot = rc, robot
            self._all = np.arange(len(rc.names), dtype=np.int64)
            self._one = [self._all[i:i + 1] for i in range(len(rc.names))]  # idx of one
            self._names = (list(rc.names), list(self.obstacle_names))
            self._collider_bounds = np.ascontiguousarray(
                np.column_stack([rc.bound_radius, rc.capsule]))
        return self._rc

    # -- queries ---------------------------------------------------------------------
    def distance(self, state: KinematicState, name: str) -> Distance:
        """Signed distance from robot geometry ``name`` to the nearest obstacle (any
        distance: the rows of :meth:`distances` for that geometry, without an influence
        limit, and the nearest of them)."""
        i = self.colliders(_robot(state, "World.distance")).collider_index(name)
        F = self._rows(state, self._one[i], np.inf)
        if not len(F):  # no finite Coal distance (NaN or inf)
            raise ModelError(f"no finite distance from {name!r} to any obstacle")
        k = int(F[:, 2].argmin())
        row = F[k].copy()
        return Distance(name, self.obstacle_names[int(row[1])], float(row[2]), row[3:6],
                        row[9:12], row[6:9], row[kernels.COLUMNS:])

    def distances(self, state: KinematicState, names: Sequence[str] | None = None,
                  influence: float = 1.0) -> Distances:
        """Every pair (robot geometry in ``names``, obstacle) with d < ``influence`` [m].

        ``names`` defaults to every collider (CAPs, then modules; a name given twice
        counts once). The broad phase (compiled) skips a pair when a lower bound of its
        distance is ``influence`` or more: the collider's bounding sphere against the
        geom's world AABB, then the collider's capsule against the geom's bounding capsule
        (``ObstacleGeom.capsule``); one ``pin.computeDistances`` call runs Coal on the
        rest. For an obstacle of several geoms, the row is its nearest geom.
        """
        influence = check_influence(influence)
        idx = self._indices(state, names)
        if not len(idx):  # nothing to query
            return Distances(np.zeros((0, kernels.COLUMNS + state.robot.nv)), self._names)
        return Distances(self._rows(state, idx, influence), self._names)

    def _indices(self, state: KinematicState, names: Sequence[str] | None) -> np.ndarray:
        """Distinct collider indices of ``names`` in their order (all colliders for None)."""
        rc = self.colliders(_robot(state, "World.distances"))
        if names is None:
            return self._all
        if isinstance(names, str) or not isinstance(names, list | tuple):
            raise ModelError(f"World.distances: names must be a list of robot geometries, "
                             f"got {names!r}")
        return np.array(list(dict.fromkeys([rc.collider_index(n) for n in names])),
                        dtype=np.int64)

    def _rows(self, state: KinematicState, idx: np.ndarray, influence: float) -> np.ndarray:
        """The rows F of :class:`Distances` for colliders ``idx`` (broad phase, Coal, gather).

        When the gather signals a pair that needs repair (a sphere inside a cylinder, a
        depth below the pair's capsule bound, a non-finite witness point), the pairs are
        read one by one (:meth:`PairWorkspace.read` corrects the sphere's depth); a depth
        still below the bound, which Coal's EPA gives when it stops on a face that is not
        the nearest, is replaced by the bounding capsules' own signed distance
        (:meth:`_capsule_rows`): a conservative value.
        """
        work = self._pairs
        count = self._broad_phase(state, idx, influence)
        work.run()
        args = (count, work.epa_pairs, influence, self._owner_array, self._centre,
                state.joint_jacobians, self._rc.support_mask)
        F = None
        if work.result_rows is not None:
            F = kernels.gather(work.result_rows, work.pairs, work.lower, *args)
        if F is None or F.shape[1] == 0:  # no result map, or a depth to repair
            pairs, lower = work.pairs[:count], work.lower[:count]
            rows = np.zeros((len(work.results), 7))
            rows[pairs] = work.read_many(pairs)
            failed = (rows[pairs, 0] < lower) | ~np.isfinite(rows[pairs, 4:7]).all(axis=1)
            if failed.any():
                rows[pairs[failed]] = self._capsule_rows(pairs[failed])
            F = kernels.gather(rows, work.pairs, work.unbounded, count, work.no_epa, *args[2:])
        return F

    def _capsule_rows(self, pairs: np.ndarray) -> np.ndarray:
        """Rows [d, Coal-style normal (robot -> obstacle), robot point] of ``pairs`` from
        the bounding capsules (collider capsule, ``ObstacleGeom.capsule``): the segments'
        distance minus both radii, a lower bound of the shapes' signed distance (exact for
        a module capsule beside a cylinder's side, loose for boxes and ellipsoids). Axes
        that cross take their common normal (:meth:`_crossing_normal`)."""
        P = self._pairs.placements()
        out = np.zeros((len(pairs), 7))
        axis = np.zeros((1, 6))
        for k, p in enumerate(pairs.tolist()):
            i, g = divmod(p, len(self._geoms))
            r_c = self._collider_bounds[i, 2]
            kernels.collider_axis(P, self._collider_bounds, i, axis)
            s, t, _ = kernels.segment_closest(axis, 0, 0, self._bounds, g, 6)
            on_robot = axis[0, :3] + s * axis[0, 3:]
            w = on_robot - (self._bounds[g, 6:9] + t * self._bounds[g, 9:12])
            gap = float(np.linalg.norm(w))
            n = w / gap if gap > 1e-12 else self._crossing_normal(axis[0], g)
            out[k, 0] = gap - r_c - self._bounds[g, 12]
            out[k, 1:4], out[k, 4:7] = -n, on_robot - r_c * n
        return out

    def _crossing_normal(self, axis: np.ndarray, g: int) -> np.ndarray:
        """Obstacle -> robot normal of two crossing capsule axes: their common normal,
        turned towards the collider's centre (zero when the axes are parallel: the
        gather's degenerate-normal rule then decides)."""
        n = np.cross(axis[3:], self._bounds[g, 9:12])
        norm = float(np.linalg.norm(n))
        if norm < 1e-12 * (1.0 + np.linalg.norm(axis[3:]) * self._bounds[g, 13]):
            return np.zeros(3)
        away = axis[:3] + 0.5 * axis[3:] - (self._bounds[g, 6:9] + 0.5 * self._bounds[g, 9:12])
        return (n if n @ away >= 0.0 else -n) / norm

    def _broad_phase(self, state: KinematicState, idx: np.ndarray, influence: float) -> int:
        """Placements at ``state``, then the compiled broad phase: the candidate pairs in
        ``self._pairs.pairs[:count]``, their distance bounds in ``.lower`` and its
        active-pair mask; count."""
        work = self._pairs
        work.update(state)
        return kernels.broad_phase(work.placements(), idx, self._collider_bounds, influence,
                                   self._bounds, work.mask, work.pairs, work.lower)

    def candidates(self, state: KinematicState, names: Sequence[str] | None = None,
                   influence: float = 1.0) -> np.ndarray:
        """(n, 2) [collider, obstacle geom] indices of the pairs the broad phase of
        :meth:`distances` hands to Coal (every pair closer than ``influence`` among them).
        Geom g is ``[g for o in world.obstacles for g in o.geoms][g]``."""
        influence = check_influence(influence)
        idx = self._indices(state, names)
        pairs = self._pairs.pairs[:self._broad_phase(state, idx, influence)]
        return np.column_stack(np.divmod(pairs, len(self._geoms)))

    def jacobian_rows(self, state: KinematicState, collider_idx: Sequence[int],
                      points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """Rows n_k^T J_p(p_k) (k, nv): d_dot of each pair (eq. 4.18 with n as direction).

        ``state.joint_jacobians`` (Pinocchio's ``data.J``) holds every joint's world-frame
        Jacobian (spatial velocity at the world origin), so the point velocity is
        ``v + w x p`` on the body's support:
        n^T (v + w x p) = [n; p x n]^T [v; w].
        """
        rc = self.colliders(_robot(state, "World.jacobian_rows"))
        idx = np.asarray(collider_idx)
        if idx.size == 0:
            return np.zeros((0, rc.robot.nv))
        if idx.ndim != 1 or idx.dtype.kind not in "iu" or idx.min() < 0 \
                or idx.max() >= len(rc.names):
            raise StateError(f"World.jacobian_rows: collider_idx must be indices below "
                             f"{len(rc.names)}, got {collider_idx!r}")
        points, normals = (_rows_per_index(v, f"World.jacobian_rows: {what}", idx.size)
                           for v, what in ((points, "points"), (normals, "normals")))
        return kernels.jacobian_rows(points, normals, state.joint_jacobians,
                                     rc.support_mask[idx.astype(np.intp)])

    def point_distance(self, point: np.ndarray) -> tuple[float, str]:
        """Distance [m] from a world point to the nearest obstacle surface (Coal), and that
        obstacle's name; <= 0 when the point is on or inside it. No robot involved."""
        point = as_vector(point, "World.point_distance: point", 3, error=StateError)
        probe = coal.Sphere(1e-9)
        where = coal.Transform3s(np.eye(3), point)
        request, result = coal.DistanceRequest(), coal.DistanceResult()
        best, name = np.inf, ""
        for obstacle in self.obstacles:
            for geom in obstacle.geoms:
                result.clear()
                placement = coal.Transform3s(geom.placement.rotation,
                                             geom.placement.translation)
                d = coal.distance(probe, where, geom.shape, placement, request, result)
                if d < best:
                    best, name = float(d), obstacle.name
        return best, name

    def distance_jacobian(self, state: KinematicState, result: Distance) -> np.ndarray:
        """d_dot = n^T J_p(point_robot) zeta as a (nv,) row, for a :class:`Distance`."""
        if not isinstance(result, Distance):
            raise StateError(f"World.distance_jacobian: result must be a Distance (from "
                             f"World.distance), got {type(result).__name__}")
        i = self.colliders(_robot(state, "World.distance_jacobian")).collider_index(
            result.geometry)
        return self.jacobian_rows(state, [i], result.point_robot[None], result.normal[None])[0]
