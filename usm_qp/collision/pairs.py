"""The per-robot workspace: one Pinocchio GeometryModel of colliders + obstacles.

Every (robot collider, obstacle geom) pair is a Pinocchio collision pair, so one
``pin.computeDistances`` call runs Coal's narrow phase for all the pairs the broad phase
activated (``GeometryData.setActiveCollisionPairs`` from a numpy mask), in C++.
Placements, centres and results are read through live references (eigenpy returns
internal references; ``updateGeometryPlacements`` / ``computeDistances`` refresh them in
place), so a tick costs no Python call per collider beyond reading each active result.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from usm_qp.collision.robot_geometry import RobotColliders
from usm_qp.collision.scene import ObstacleGeom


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
        self.model = model
        self.data = pin.GeometryData(model)
        for request in self.data.distanceRequests:
            request.enable_signed_distance = True
            request.gjk_tolerance = tolerance
            request.epa_tolerance = tolerance
        self._mask = np.zeros((model.ngeoms, model.ngeoms), dtype=bool)
        self._oMg = self.data.oMg.tolist()  # live references (see module docstring)
        self._centres = [M.translation for M in self._oMg[:k]]
        self.results = list(self.data.distanceResults)  # live references too
        self._normals = [r.normal for r in self.results]  # views, refreshed in place
        self._geom_tf = [coal.Transform3s(g.placement.rotation, g.placement.translation)
                         for g in geoms]
        # Coal 3.0.3's sphere-cylinder routine gives a point inside a cylinder only its
        # radial depth (it ignores the caps) and GJK/EPA on a zero-size capsule sometimes
        # picks a cap that is farther; the true depth is the smaller, so for a CAP inside
        # a cylinder both run and the larger signed distance wins (see _epa_check).
        self._point = coal.Capsule(0.0, 0.0)  # the functors keep raw pointers to it
        self._epa_request = self.data.distanceRequests[0]
        self._epa_result = coal.DistanceResult()
        self.epa = {
            i * self.n_geoms + g: coal.ComputeDistance(self._point, geom.shape)
            for i, obj in enumerate(colliders.geometry.geometryObjects)
            if isinstance(obj.geometry, coal.Sphere)
            for g, geom in enumerate(geoms) if geom.kind == "cylinder"
        }

    def update(self, state) -> None:
        """World placements of the colliders at ``state`` (one C++ call)."""
        pin.updateGeometryPlacements(state.robot.model, state.data, self.model, self.data)

    def centres(self, idx) -> np.ndarray:
        """(k, 3) world positions of the colliders' placement origins [m]."""
        c = self._centres
        return np.array(c if len(idx) == self.n_colliders else [c[i] for i in idx])

    def compute(self, near: np.ndarray, idx) -> list[int]:
        """Coal distances of the pairs marked in ``near`` (len(idx), G); their indices."""
        k = self.n_colliders
        if len(idx) == k:
            self._mask[:k, k:] = near
        else:
            self._mask[:k, k:] = False
            self._mask[np.asarray(idx)[:, None], k + np.arange(self.n_geoms)] = near
        self.data.setActiveCollisionPairs(self.model, self._mask, True)
        pin.computeDistances(self.model, self.data)
        if len(idx) == k:  # row-major flat index i * G + g is the pair index
            return np.flatnonzero(near).tolist()
        rows, cols = np.nonzero(near)
        return (np.asarray(idx)[rows] * self.n_geoms + cols).tolist()

    def read(self, p: int) -> tuple[float, np.ndarray, np.ndarray]:
        """(d, point_robot, Coal normal robot -> obstacle, a copy) of pair p."""
        r = self.results[p]
        d = r.min_distance
        if d < 0.0 and p in self.epa:
            d, r = self._epa_check(p, d, r)
        return d, r.getNearestPoint1(), r.normal.copy()

    def read_many(self, pairs: list[int], below: float):
        """The pairs with d < ``below``: (pairs, d (k,), points (k, 3), Coal normals (k, 3))."""
        results = self.results
        d = [results[p].min_distance for p in pairs]
        keep = [k for k, dk in enumerate(d) if dk < below]
        if keep and min(d) < 0.0 and any(d[k] < 0.0 and pairs[k] in self.epa for k in keep):
            # rare: a CAP inside a cylinder
            rows = [self.read(pairs[k]) for k in keep]
            kept = [pairs[k] for k in keep]
            sel = [k for k, r in enumerate(rows) if r[0] < below]
            return ([kept[k] for k in sel], np.array([rows[k][0] for k in sel]),
                    np.array([rows[k][1] for k in sel]).reshape(-1, 3),
                    np.array([rows[k][2] for k in sel]).reshape(-1, 3))
        kept = [pairs[k] for k in keep]
        return (kept, np.array([d[k] for k in keep]),
                np.array([results[p].getNearestPoint1() for p in kept]).reshape(-1, 3),
                np.array([self._normals[p] for p in kept]).reshape(-1, 3))

    def _epa_check(self, p: int, d: float, r):
        i, g = divmod(p, self.n_geoms)
        alt = self._epa_result
        alt.clear()
        d_epa = self.epa[p](self._oMg[i], self._geom_tf[g], self._epa_request, alt)
        return (d_epa, alt) if d_epa > d else (d, r)
