"""Deadlock detection and escape for the collision-avoidance controller (beyond the thesis).

The reactive CA controller of thesis fig. 4.10 can stall: the directional task tau_D pulls
the end effector towards the goal while the CA tasks (or velocity dampers) hold it off an
obstacle that lies in the way, and the two balance (the local minimum the thesis names as
future work, ch. 6). :class:`DeadlockMonitor` detects it: the end effector's distance to
the goal has not shrunk by ``progress`` [m] within ``window`` [s]. :class:`EscapePlanner`
then proposes a temporary sub-goal beside the blocking obstacle: candidate points on a
ring around the current end-effector position, perpendicular to the goal direction (left,
right, up, down and the diagonals), a little forward; each is scored by its clearance
(Coal distance to the nearest obstacle, along the straight segment to it) and by how close
it brings the robot to the goal, and a direction already tried is penalised so that
repeated deadlocks try another side. The controller steers tau_D to the sub-goal until it
is reached or ``timeout`` [s] has passed, then returns to the goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from usm_qp.checks import as_float
from usm_qp.collision import World
from usm_qp.errors import ControlError

_RING = 8  # candidate directions around the goal direction
_SAMPLES = (0.35, 0.7, 1.0)  # fractions of the segment to a candidate that are probed


@dataclass
class DeadlockMonitor:
    """No progress towards the goal for ``window`` [s] is a deadlock.

    Progress is a decrease of the end effector's distance to the goal by at least
    ``progress`` [m] below the last checkpoint; ``window = 0`` disables the monitor.
    """

    window: float = 8.0  # [s]
    progress: float = 0.25  # [m]
    checkpoint: float = field(default=np.inf, init=False)  # goal distance at last progress [m]
    since: float = field(default=0.0, init=False)  # time of the last progress [s]

    def __post_init__(self) -> None:
        self.window = as_float(self.window, "DeadlockMonitor: window [s]", ge=0.0,
                               error=ControlError)
        self.progress = as_float(self.progress, "DeadlockMonitor: progress [m]", gt=0.0,
                                 error=ControlError)

    def reset(self, distance: float, t: float) -> None:
        """Restart the window at distance [m], time t [s]."""
        self.checkpoint, self.since = distance, t

    def update(self, distance: float, t: float) -> bool:
        """Feed the distance to the goal [m] at time t [s]; True when deadlocked."""
        if distance < self.checkpoint - self.progress or not math.isfinite(self.checkpoint):
            self.reset(distance, t)
            return False
        if self.window > 0 and t - self.since > self.window:
            self.reset(distance, t)
            return True
        return False


@dataclass
class EscapePlanner:
    """Sub-goals around a blocking obstacle (ring of candidates, Coal clearance)."""

    world: object
    radius: float  # R_o [m]: a sub-goal must have at least this clearance
    distance: float = 1.5  # ring radius [m]
    forward: float = 0.5  # step along the goal direction [m]
    tried: dict = field(default_factory=dict, init=False)  # ring index -> times chosen

    def __post_init__(self) -> None:
        if not isinstance(self.world, World):
            raise ControlError(f"EscapePlanner: world must be a usm_qp.World, got "
                               f"{type(self.world).__name__}")
        for name, low in (("radius", 0.0), ("distance", 0.0), ("forward", None)):
            value = as_float(getattr(self, name), f"EscapePlanner: {name} [m]",
                             gt=low, error=ControlError)
            setattr(self, name, value)

    def clearance(self, point: np.ndarray) -> float:
        """Distance [m] from ``point`` to the nearest obstacle surface (Coal)."""
        return self.world.point_distance(point)[0]

    def candidates(self, p: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """(_RING, 3) points on a ring around ``p`` perpendicular to the goal direction."""
        g = goal - p
        g = g / max(np.linalg.norm(g), 1e-9)
        lateral = np.cross([0.0, 0.0, 1.0], g)
        if np.linalg.norm(lateral) < 1e-6:
            lateral = np.array([0.0, 1.0, 0.0])
        lateral /= np.linalg.norm(lateral)
        up = np.cross(g, lateral)
        theta = 2 * np.pi * np.arange(_RING) / _RING
        ring = np.cos(theta)[:, None] * lateral + np.sin(theta)[:, None] * up
        return p + self.distance * ring + self.forward * g

    def plan(self, p, goal) -> np.ndarray:
        """The best sub-goal [m] for the end effector at ``p`` blocked on its way to ``goal``."""
        p, goal = np.asarray(p, dtype=float), np.asarray(goal, dtype=float)
        points = self.candidates(p, goal)
        scores = np.empty(len(points))
        for k, c in enumerate(points):
            clear = min(self.clearance(p + s * (c - p)) for s in _SAMPLES)
            short = max(self.radius - clear, 0.0)  # clearance missing on the way [m]
            scores[k] = (np.linalg.norm(goal - c) + 10.0 * short
                         + 2.0 * self.distance * self.tried.get(k, 0))
        k = int(np.argmin(scores))
        self.tried[k] = self.tried.get(k, 0) + 1
        return points[k]
