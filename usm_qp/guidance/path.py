"""Waypoint paths: straight segments between consecutive waypoints (thesis 4.1.1, fig. 4.2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usm_qp.checks import as_matrix, as_vector
from usm_qp.errors import GuidanceError

MIN_SEGMENT_LENGTH = 1e-6  # [m]; shorter segments are repeated waypoints


@dataclass(frozen=True)
class WaypointPath:
    """A polyline through waypoints (N x 3, world frame [m]); N >= 2, no repeats.

    Bad waypoints (not N x 3, NaN/inf, fewer than two, a repeated point) raise
    :class:`~usm_qp.errors.GuidanceError` naming them.
    """

    waypoints: np.ndarray

    def __post_init__(self) -> None:
        w = as_matrix(self.waypoints, "waypoints", (None, 3), error=GuidanceError)
        if len(w) < 2:
            raise GuidanceError(f"a path needs at least two waypoints, got {len(w)}")
        lengths = np.linalg.norm(np.diff(w, axis=0), axis=1)
        repeated = np.flatnonzero(lengths < MIN_SEGMENT_LENGTH)
        if repeated.size:
            i = int(repeated[0])
            raise GuidanceError(f"waypoints {i} and {i + 1} are the same point {w[i].tolist()}")
        w.setflags(write=False)
        object.__setattr__(self, "waypoints", w)

    @property
    def n_segments(self) -> int:
        """Number of straight segments (waypoints - 1)."""
        return len(self.waypoints) - 1

    @property
    def segment_lengths(self) -> np.ndarray:
        """Length of each segment [m]."""
        return np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1)

    @property
    def length(self) -> float:
        """Total path length [m]."""
        return float(self.segment_lengths.sum())

    def segment(self, k: int) -> tuple[np.ndarray, np.ndarray, float]:
        """Start point a, unit direction n and length of segment k (the line l = a + c n)."""
        if not (isinstance(k, int | np.integer) and not isinstance(k, bool)
                and 0 <= k < len(self.waypoints) - 1):
            raise GuidanceError(f"segment: k must be an integer in 0..{self.n_segments - 1}, "
                                f"got {k!r}")
        a, b = self.waypoints[k], self.waypoints[k + 1]
        length = float(np.linalg.norm(b - a))
        return a, (b - a) / length, length

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Shortest distance [m] from each point (M x 3, or one point) to the polyline."""
        try:
            one = np.ndim(points) <= 1  # one point (or something that is no matrix)
        except ValueError:  # a ragged nest: as_matrix says so
            one = False
        p = as_vector(points, "distance: points (one point)", 3, error=GuidanceError)[None] \
            if one else as_matrix(points, "distance: points", (None, 3), error=GuidanceError)
        a = self.waypoints[:-1]  # (S, 3)
        d = np.diff(self.waypoints, axis=0)
        rel = p[:, None, :] - a[None, :, :]  # (M, S, 3)
        t = np.clip(np.einsum("msk,sk->ms", rel, d) / np.einsum("sk,sk->s", d, d), 0.0, 1.0)
        closest = a[None] + t[..., None] * d[None]
        dist = np.linalg.norm(p[:, None, :] - closest, axis=2).min(axis=1)
        return dist[0] if one else dist
