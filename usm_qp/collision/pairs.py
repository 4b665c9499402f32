"""The per-robot workspace: one Pinocchio GeometryModel of colliders + obstacles.

Every (robot collider, obstacle geom) pair is a Pinocchio collision pair, so one
``pin.computeDistances`` call runs Coal's narrow phase for all the pairs the broad phase
activated (``GeometryData.setActiveCollisionPairs`` from a numpy mask), in C++.
Placements and results are read through live references (eigenpy returns internal
references; ``updateGeometryPlacements`` / ``computeDistances`` refresh them in place).
Pinocchio keeps the collider placements and the distance results in contiguous
``std::vector``s, so the workspace maps them as read-only numpy arrays (:func:`_struct_rows`):
rows ``[R (column-major), t]`` of the colliders' placements, and rows ``[min_distance,
normal, nearest point 1]`` of the results, which the compiled broad phase and gather
read with no Python call per pair. Those maps rely on the memory layouts of
``pinocchio::SE3`` and ``coal::DistanceResult``; each is verified value by value against
the accessors when the workspace is built, and if a check fails the per-object reads
are used.
"""

from __future__ import annotations

import contextlib
import ctypes
import warnings

import coal
import numpy as np
import pinocchio as pin

from usm_qp.collision.robot_geometry import RobotColliders
from usm_qp.collision.scene import ObstacleGeom


def _configure(request: coal.DistanceRequest, tolerance: float) -> coal.DistanceRequest:
    """Signed distances at GJK/EPA ``tolerance`` [m], GJK started from the shapes' centres.

    Pinocchio turns ``enable_cached_gjk_guess`` on: every query then starts from the
    previous one's separating direction, so the same placements can give different
    answers (deep in a cylinder, depths apart by a metre). Here GJK starts from the
    difference of the shapes' local bounding-box centres (``BoundingVolumeGuess``: the
    shapes need ``computeLocalAABB``), which depends on the placements only; it is ~7 %
    faster than the default start (benchmarks/collision_facts.py).
    """
    request.enable_signed_distance = True
    request.gjk_tolerance = tolerance
    request.epa_tolerance = tolerance
    request.gjk_initial_guess = coal.GJKInitialGuess.BoundingVolumeGuess
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # the flag's name is deprecated
        with contextlib.suppress(AttributeError):  # a Coal without the flag does not cache
            request.enable_cached_gjk_guess = False
    return request


def _address(view: np.ndarray) -> int:
    return view.__array_interface__["data"][0]


def _struct_rows(views: list[np.ndarray], offset: int, width: int) -> np.ndarray | None:
    """A read-only (n, width) float64 map of n equally spaced C++ structs, or None.

    ``views[i]`` is a live eigenpy view into struct i; row i starts ``offset`` doubles
    from it. None when the structs are not equally spaced (then no map is possible).
    The memory stays owned by the C++ object: keep it alive as long as the map.
    """
    n = len(views)
    addresses = [_address(v) for v in views]
    stride = addresses[1] - addresses[0] if n > 1 else 8 * width
    if stride <= 0 or stride % 8 or any(b - a != stride for a, b in
                                        zip(addresses, addresses[1:], strict=False)):
        return None
    start = addresses[0] + 8 * offset
    length = stride * (n - 1) + 8 * width
    flat = np.frombuffer((ctypes.c_char * length).from_address(start), dtype=np.float64)
    rows = np.lib.stride_tricks.as_strided(flat, shape=(n, width), strides=(stride, 8),
                                           writeable=False)
    return rows


def result_map(model: pin.GeometryModel, data: pin.GeometryData, robot) -> np.ndarray | None:
    """A live read-only (pairs, 7) map [min_distance, Coal normal, nearest point 1] of
    ``data``'s distance results, or None (no pairs, or a layout that does not check).

    The layout is checked on a scratch GeometryData (so that ``data``'s results are
    untouched): after a query of every pair at the placements of a fresh ``robot.model``
    data (every joint frame at the origin), the scratch map must equal Coal's accessors
    bit for bit.
    """
    if not len(model.collisionPairs):
        return None
    scratch = pin.GeometryData(model)
    scratch.setActiveCollisionPairs(model, np.ones((model.ngeoms, model.ngeoms), bool), True)
    pin.updateGeometryPlacements(robot.model, robot.model.createData(), model, scratch)
    pin.computeDistances(model, scratch)
    results = list(scratch.distanceResults)
    check = _struct_rows([r.normal for r in results], -1, 7)
    expected = np.array([[r.min_distance, *r.normal, *r.getNearestPoint1()]
                         for r in results])
    if check is None or not np.array_equal(check, expected):
        return None
    return _struct_rows([r.normal for r in data.distanceResults], -1, 7)


def placement_map(data: pin.GeometryData, count: int) -> np.ndarray | None:
    """A live read-only (count, 12) map [R (column-major), t] of the first ``count``
    world placements ``data.oMg`` (as ``updateGeometryPlacements`` last wrote them), or
    None when the layout does not equal the accessors value by value."""
    if count == 0:
        return None
    placements = list(data.oMg)[:count]
    rows = _struct_rows([M.rotation for M in placements], 0, 12)
    expected = np.array([np.concatenate([M.rotation.ravel(order="F"), M.translation])
                         for M in placements])
    return rows if rows is not None and np.array_equal(rows, expected) else None


class PairWorkspace:
    """Colliders 0..k-1 and obstacle geoms k..k+G-1; pair p = i * G + g (model + data)."""

    def __init__(self, colliders: RobotColliders, geoms: list[ObstacleGeom], tolerance: float):
        self.colliders = colliders
        self.n_colliders, self.n_geoms = len(colliders.names), len(geoms)
        model = pin.GeometryModel()
        for obj in colliders.geometry.geometryObjects:
            model.addGeometryObject(obj)
        for g in geoms:  # static: attached to the universe joint at their world placement
            model.addGeometryObject(pin.GeometryObject(g.name, 0, g.placement, g.shape))
        k = self.n_colliders
        for i in range(k):
            for g in range(self.n_geoms):
                model.addCollisionPair(pin.CollisionPair(i, k + g))
        for obj in model.geometryObjects:
            obj.geometry.computeLocalAABB()  # for GJK's bounding-volume start (_configure)
        self.model = model
        self.data = pin.GeometryData(model)
        for request in self.data.distanceRequests:
            _configure(request, tolerance)
        self._mask = np.zeros((model.ngeoms, model.ngeoms), dtype=bool)
        self._oMg = self.data.oMg.tolist()  # live references (see module docstring)
        robot = colliders.robot  # placements at the model's default data, to check the map
        pin.updateGeometryPlacements(robot.model, robot.model.createData(), model, self.data)
        self._placement_map = placement_map(self.data, k)  # the colliders' placements
        self.results = list(self.data.distanceResults)  # live references too
        self._geom_tf = [coal.Transform3s(g.placement.rotation, g.placement.translation)
                         for g in geoms]
        # Coal 3.0.3's sphere-cylinder routine gives a point inside a cylinder only its
        # radial depth (it ignores the caps) and GJK/EPA on a zero-size capsule sometimes
        # picks a cap that is farther; the true depth is the smaller, so for a CAP inside
        # a cylinder both run and the larger signed distance wins (see _epa_check).
        # The same holds for a sphere obstacle against a module cylinder: the sphere runs
        # again as a zero-length capsule of its radius.
        self._epa_request = _configure(coal.DistanceRequest(), tolerance)
        self._epa_result = coal.DistanceResult()
        self._spheres = []  # the zero-length capsules: the functors keep raw pointers
        self.epa = {}
        for i, obj in enumerate(colliders.geometry.geometryObjects):
            for g, geom in enumerate(geoms):
                robot_shape, shape = obj.geometry, geom.shape
                if isinstance(robot_shape, coal.Sphere) and geom.kind == "cylinder":
                    self._spheres.append(coal.Capsule(robot_shape.radius, 0.0))
                    self._spheres[-1].computeLocalAABB()
                    functor = coal.ComputeDistance(self._spheres[-1], shape)
                elif isinstance(robot_shape, coal.Cylinder) and geom.kind == "sphere":
                    self._spheres.append(coal.Capsule(shape.radius, 0.0))
                    self._spheres[-1].computeLocalAABB()
                    functor = coal.ComputeDistance(robot_shape, self._spheres[-1])
                else:
                    continue
                self.epa[i * self.n_geoms + g] = functor
        self._epa_pair = np.zeros(len(self.results), dtype=bool)
        self._epa_pair[list(self.epa)] = True
        self.no_epa = np.zeros(len(self.results), dtype=bool)
        self.pairs = np.zeros(len(self.results), dtype=np.int64)  # the broad phase's output:
        self.lower = np.zeros(len(self.results))  # candidate pairs, their distance bounds
        self.unbounded = np.full(len(self.results), -np.inf)
        self._rows = self._map_results()

    def _map_results(self) -> np.ndarray | None:
        """The (pairs, 7) map [min_distance, normal, nearest point 1] of every result."""
        return result_map(self.model, self.data, self.colliders.robot)

    def update(self, state) -> None:
        """World placements of the colliders at ``state`` (one C++ call)."""
        pin.updateGeometryPlacements(state.robot.model, state.data, self.model, self.data)

    def _placement_rows(self) -> np.ndarray:
        return np.array([np.concatenate([M.rotation.ravel(order="F"), M.translation])
                         for M in self._oMg[:self.n_colliders]])

    def placements(self) -> np.ndarray:
        """(k, 12) world placements of the colliders, rows [R (column-major), t]: a live
        read-only map that the next ``update`` overwrites (a fresh array if the memory
        layout could not be verified)."""
        return self._placement_map if self._placement_map is not None else self._placement_rows()

    def run(self) -> None:
        """Coal's narrow phase on the pairs marked in ``mask`` (one C++ call)."""
        self.data.setActiveCollisionPairs(self.model, self._mask, True)
        pin.computeDistances(self.model, self.data)

    @property
    def mask(self) -> np.ndarray:
        """The (ngeoms, ngeoms) bool matrix of active pairs (rows: colliders, columns
        from ``n_colliders``: obstacle geoms), written by the broad phase."""
        return self._mask

    def read(self, p: int) -> tuple[float, np.ndarray, np.ndarray]:
        """(d, point_robot, Coal normal robot -> obstacle, a copy) of pair p (for a
        sphere inside a cylinder, the better of Coal's two answers; see _epa_check)."""
        r = self.results[p]
        d = r.min_distance
        if d < 0.0 and p in self.epa:
            d, r = self._epa_check(p, d, r)
        return d, r.getNearestPoint1(), r.normal.copy()

    @property
    def result_rows(self) -> np.ndarray | None:
        """The live read-only (pairs, 7) map [d, Coal normal (robot -> obstacle), point 1]
        of every pair's result, or None (layout not verified: use :meth:`read_many`)."""
        return self._rows

    @property
    def epa_pairs(self) -> np.ndarray:
        """Per pair: a sphere against a cylinder (a CAP in an obstacle cylinder, a sphere
        obstacle in a module cylinder), whose depth :meth:`read` corrects when d < 0."""
        return self._epa_pair

    def read_many(self, pairs: np.ndarray) -> np.ndarray:
        """Rows [d, Coal normal (robot -> obstacle), point 1] (k, 7) of ``pairs``, one
        :meth:`read` per pair (the depth of a sphere inside a cylinder corrected)."""
        out = np.empty((len(pairs), 7))
        for k, p in enumerate(pairs.tolist()):
            d, point, normal = self.read(p)
            out[k, 0], out[k, 1:4], out[k, 4:7] = d, normal, point
        return out

    def _epa_check(self, p: int, d: float, r):
        i, g = divmod(p, self.n_geoms)
        alt = self._epa_result
        alt.clear()
        d_epa = self.epa[p](self._oMg[i], self._geom_tf[g], self._epa_request, alt)
        return (d_epa, alt) if d_epa > d else (d, r)
