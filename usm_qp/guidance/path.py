"""Waypoint paths: straight segments between consecutive waypoints (thesis 4.1.1, fig. 4.2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usm_qp.errors import ConfigError

MIN_SEGMENT_LENGTH = 1e-6  # [m]; shorter segments are repeated waypoints


@dataclass(frozen=True)
class WaypointPath:
    """A polyline through waypoints (N x 3, world frame [m]); N >= 2, no repeats."""

    waypoints: np.ndarray

    def __post_init__(self) -> None:
        w = np.asarray(self.waypoints, dtype=float)
        if w.ndim != 2 or w.shape[1] != 3:
            raise ConfigError(f"waypoints must be a list of [x, y, z] points, got shape {w.shape}")
        if len(w) < 2:
            raise ConfigError(f"a path needs at least two waypoints, got {len(w)}")
        if not np.all(np.isfinite(w)):
            raise ConfigError("waypoints contain NaN or inf")
        lengths = np.linalg.norm(np.diff(w, axis=0), axis=1)
        repeated = np.flatnonzero(lengths < MIN_SEGMENT_LENGTH)
        if repeated.size:
            i = int(repeated[0])
            raise ConfigError(f"waypoints {i} and {i + 1} are the same point {w[i].tolist()}")
        w.setflags(write=False)
        object.__setattr__(self, "waypoints", w)

    @property
    def n_segments(self) -> int:
        return len(self.waypoints) - 1

    @property
    def segment_lengths(self) -> np.ndarray:
        return np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1)

    @property
    def length(self) -> float:
        """Total path length [m]."""
        return float(self.segment_lengths.sum())

    def segment(self, k: int) -> tuple[np.ndarray, np.ndarray, float]:
        """Start point a, unit direction n and length of segment k (the line l = a + c n)."""
        a, b = self.waypoints[k], self.waypoints[k + 1]
        length = float(np.linalg.norm(b - a))
        return a, (b - a) / length, length

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Shortest distance [m] from each point (M x 3, or one point) to the polyline."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        a = self.waypoints[:-1]  # (S, 3)
        d = np.diff(self.waypoints, axis=0)
        rel = p[:, None, :] - a[None, :, :]  # (M, S, 3)
        t = np.clip(np.einsum("msk,sk->ms", rel, d) / np.einsum("sk,sk->s", d, d), 0.0, 1.0)
        closest = a[None] + t[..., None] * d[None]
        dist = np.linalg.norm(p[:, None, :] - closest, axis=2).min(axis=1)
        return dist if np.ndim(points) > 1 else dist[0]
