"""Paths of the thesis' chapter-5 scenarios, generated from a few parameters.

* :func:`waypoint_course` - the 3D path of section 5.3.2: long straights, wide turns,
  narrow turns and a 180 deg reversal (the thesis gives the path only as a figure; this
  one has the same ingredients).
* :func:`docking_spiral` - a planar or 3D spiral into a dock at the origin facing +x
  (section 5.3.3). The thesis samples the planner of its reference [28]; ours is the
  polar curve phi(r) = phi_0 (r / r_0)^2 around the dock, which (i) shrinks the radius
  monotonically, (ii) reaches the dock along the +x axis, moving in -x, into the dock's
  opening, and (iii) has zero curvature there (y ~ x^3 near the origin). Waypoints are
  sampled evenly in radius, as in the thesis.
"""

from __future__ import annotations

import numpy as np

from usm_qp.errors import ConfigError


def waypoint_course(depth: float = -10.0) -> np.ndarray:
    """Waypoints [m] of the section 5.3.2 scenario (world frame, z up)."""
    z = depth
    return np.array([
        [0.0, 0.0, z],
        [40.0, 0.0, z],  # long straight
        [65.0, 12.0, z - 4.0],  # wide turn, diving
        [80.0, 40.0, z - 4.0],  # wide turn
        [80.0, 60.0, z - 2.0],  # long straight
        [70.0, 68.0, z - 2.0],  # narrow turn
        [62.0, 60.0, z],  # narrow turn
        [62.0, 40.0, z],  # straight
        [54.0, 40.0, z + 2.0],  # 180 deg reversal, 8 m wide
        [54.0, 80.0, z + 2.0],  # long straight back
    ])


def docking_spiral(start_xy: tuple[float, float], *, extra_turns: int = 0,
                   clockwise: bool | None = None, n_waypoints: int = 30,
                   z_start: float = 0.0, z_end: float | None = None) -> np.ndarray:
    """Waypoints of a spiral from ``start_xy`` into a dock at the origin facing +x.

    ``clockwise`` picks the direction of travel around the dock (default: the shorter
    way to the +x axis); ``extra_turns`` adds whole turns (a fraction would move the start
    off ``start_xy``); z runs linearly from
    ``z_start`` to ``z_end`` (default: planar at ``z_start``), which gives the 3D spiral.
    """
    x0, y0 = map(float, start_xy)
    r0 = float(np.hypot(x0, y0))
    if r0 <= 0 or not np.isfinite(r0):
        raise ConfigError(f"spiral start {start_xy} must differ from the dock at the origin")
    if extra_turns != int(extra_turns) or extra_turns < 0:
        raise ConfigError(f"extra_turns must be a whole number >= 0, got {extra_turns}")
    if n_waypoints < 3:
        raise ConfigError(f"a spiral needs at least 3 waypoints, got {n_waypoints}")
    angle = float(np.arctan2(y0, x0))  # in (-pi, pi]
    if clockwise is None:
        clockwise = angle > 0
    # total angle to sweep: travelling clockwise means phi decreases towards 0
    if clockwise:
        phi0 = (angle % (2 * np.pi)) + 2 * np.pi * extra_turns
    else:
        phi0 = -((-angle) % (2 * np.pi)) - 2 * np.pi * extra_turns
    r = np.linspace(r0, 0.0, n_waypoints)
    phi = phi0 * (r / r0) ** 2
    z_end = z_start if z_end is None else z_end
    z = np.linspace(z_start, z_end, n_waypoints)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])
