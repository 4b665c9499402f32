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

:class:`PathParams` names a path by these parameters (or lists its waypoints): the path
part of a scenario's ``[guidance]`` table.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import model_validator

from usm_qp.checks import as_bool, as_float, as_int, as_vector
from usm_qp.errors import GuidanceError
from usm_qp.params import F, Params

PathKind = Literal["waypoint_course", "spiral"]


def waypoint_course(depth: float = -10.0) -> np.ndarray:
    """Waypoints [m] of the section 5.3.2 scenario (world frame, z up)."""
    z = as_float(depth, "waypoint_course: depth", error=GuidanceError)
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
    x0, y0 = as_vector(start_xy, "docking_spiral: start_xy", 2, error=GuidanceError)
    r0 = float(np.hypot(x0, y0))
    if r0 <= 0:
        raise GuidanceError(f"docking_spiral: start_xy {list(start_xy)} must differ from the "
                            f"dock at the origin")
    extra_turns = as_int(extra_turns, "docking_spiral: extra_turns (a whole number)", ge=0,
                         error=GuidanceError)
    n_waypoints = as_int(n_waypoints, "docking_spiral: n_waypoints", ge=3, error=GuidanceError)
    z_start = as_float(z_start, "docking_spiral: z_start", error=GuidanceError)
    z_end = z_start if z_end is None else as_float(z_end, "docking_spiral: z_end",
                                                   error=GuidanceError)
    angle = float(np.arctan2(y0, x0))  # in (-pi, pi]
    if clockwise is None:
        clockwise = angle > 0
    clockwise = as_bool(clockwise, "docking_spiral: clockwise", error=GuidanceError)
    # total angle to sweep: travelling clockwise means phi decreases towards 0
    if clockwise:
        phi0 = (angle % (2 * np.pi)) + 2 * np.pi * extra_turns
    else:
        phi0 = -((-angle) % (2 * np.pi)) - 2 * np.pi * extra_turns
    r = np.linspace(r0, 0.0, n_waypoints)
    phi = phi0 * (r / r0) ** 2
    z = np.linspace(z_start, z_end, n_waypoints)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


class PathParams(Params):
    """A waypoint path: listed ``waypoints``, or a generated one: ``path =
    "waypoint_course"`` (thesis 5.3.2) or ``"spiral"`` (5.3.3: from ``spiral_start``
    into a dock at the origin facing +x, z from ``spiral_z``)."""

    error = GuidanceError

    path: PathKind | None = F(None, "generated path: waypoint_course or spiral; unset: "
                              "use waypoints")
    waypoints: tuple[tuple[float, float, float], ...] = F((), "rows [x, y, z] [m]")
    spiral_start: tuple[float, float] | None = F(None, "spiral start [x, y] [m]")
    spiral_z: tuple[float, float] | None = F(None, "[z_start, z_end] [m]; unset: planar at "
                                             "the start depth")
    spiral_waypoints: int = F(30, "waypoints sampled on the spiral [-]", ge=3, le=10_000)
    spiral_turns: int = F(0, "whole turns added to the spiral [-]", ge=0, le=100)
    course_depth: float = F(-10.0, "depth of waypoint_course [m]")

    @model_validator(mode="after")
    def _one_path(self) -> PathParams:
        if self.path is not None and self.waypoints:
            raise ValueError("waypoints: give either waypoints or a generated path, not both")
        if self.path == "spiral" and self.spiral_start is None:
            raise ValueError("spiral_start: path = spiral needs its start [x, y]")
        return self

    @property
    def given(self) -> bool:
        """Whether a path is named at all (waypoints or a generated one)."""
        return self.path is not None or bool(self.waypoints)

    def points(self, start_depth: float) -> np.ndarray:
        """The waypoints (N x 3) [m]; a planar spiral runs at ``start_depth`` [m]."""
        start_depth = as_float(start_depth, "PathParams.points: start_depth [m]",
                               error=GuidanceError)
        if self.path == "waypoint_course":
            return waypoint_course(self.course_depth)
        if self.path == "spiral":
            z = self.spiral_z or (start_depth, start_depth)
            return docking_spiral(self.spiral_start, n_waypoints=self.spiral_waypoints,
                                  extra_turns=self.spiral_turns, z_start=z[0], z_end=z[1])
        return np.array(self.waypoints, dtype=float).reshape(-1, 3)
