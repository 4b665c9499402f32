"""3D waypoint line-of-sight guidance, WLOS (thesis section 4.1.1, eq. 4.1-4.6).

Waypoint switching rule: the guidance follows segment k until the base's along-track
position on it comes within ``switch_distance`` of the segment's end waypoint (a
"circle of acceptance" measured along the track, so a path that doubles back on itself
is never skipped), then moves to segment k+1; it never switches backwards. On the last
segment it keeps following the line past the final waypoint and reports ``finished``
once the along-track position passes it.

A switch distance at least as long as a segment (other than the last; after a turn
sharper than 90 deg, somewhat shorter already: :func:`switch_distance_bounds`) would move
the guidance past that segment before the base reaches it: the segment would never be
tracked. On every segment the switch distance is therefore at most 90 % of what the
segment allows (:func:`segment_switch_distances`); where that clamps the one given,
:class:`LineOfSightGuidance` warns (:class:`GuidanceWarning`) naming the waypoints and
lists the segments in ``clamped``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from usm_qp.checks import as_float
from usm_qp.errors import GuidanceError
from usm_qp.guidance.path import WaypointPath
from usm_qp.params import F, Params

UPRIGHT_ROLL = np.pi  # thesis 4.1.1: zero roll for a z-down body in a z-up world
_UPRIGHT_COS, _UPRIGHT_SIN = math.cos(UPRIGHT_ROLL), math.sin(UPRIGHT_ROLL)  # of R_x(pi)


class GuidanceParams(Params):
    """WLOS parameters (thesis eq. 4.1-4.6, table 5.1)."""

    error = GuidanceError

    lookahead: float = F(3.0, "look-ahead distance Delta [m]", gt=0.0)
    surge_speed: float = F(0.5, "constant surge reference u_r [m/s]", gt=0.0)
    switch_distance: float = F(1.0, "along-track acceptance before a waypoint [m]; clamped "
                               "on a segment too short for it", ge=0.0)
    attitude_gain: float = F(1.0, "gain on the attitude error log3(R~) [1/s]", gt=0.0)
    stop_at_end: bool = F(True, "end the run once the last waypoint is passed")


CLAMP_FRACTION = 0.9  # a clamped switch distance: this fraction of the segment's bound


class GuidanceWarning(UserWarning):
    """The guidance changed a parameter it was given (a clamped switch distance)."""


def _path(path, what: str) -> WaypointPath:
    """``path`` if it is a WaypointPath, else a GuidanceError naming ``what``."""
    if not isinstance(path, WaypointPath):
        raise GuidanceError(f"{what}: path must be a WaypointPath, got {type(path).__name__}")
    return path


def switch_distance_bounds(path: WaypointPath) -> np.ndarray:
    """Per segment k, the bound b_k [m] on one switch distance s for every segment: with
    s < b_k segment k is not skipped (inf for the last segment, which never switches).

    For a base on the path, segment k is followed only if L_k > s (1 + max(0,
    -cos theta_k)), theta_k the turn at its start waypoint (0 for the first segment):
    the guidance switches to it s before waypoint k, where the base's along-track
    position on it is -s cos theta_k, and leaves it at L_k - s. A turn sharper than
    90 deg thus needs a longer segment after it.
    """
    lengths = _path(path, "switch_distance_bounds").segment_lengths
    n = np.diff(path.waypoints, axis=0) / lengths[:, None]
    cos_turn = np.r_[1.0, np.sum(n[1:] * n[:-1], axis=1)]  # cos theta_k, k = 0..S-1
    bounds = lengths / (1.0 + np.maximum(0.0, -cos_turn))
    bounds[-1] = np.inf
    return bounds


def segment_switch_distances(path: WaypointPath, switch_distance: float
                             ) -> tuple[np.ndarray, tuple[int, ...]]:
    """The switch distance s_k used on each segment [m] and the segments where it is
    clamped: ``switch_distance``, at most CLAMP_FRACTION of the segment's bound b_k
    (:func:`switch_distance_bounds`) and, before a turn sharper than 90 deg, of the next
    segment's b_(k+1) too. Segment k is then followed for a while: it is entered with the
    base s_(k-1) |cos theta_k| along it (only for theta_k > 90 deg) and left at
    L_k - s_k, and s_k + s_(k-1) max(0, -cos theta_k) <= CLAMP_FRACTION L_k < L_k."""
    bounds = switch_distance_bounds(_path(path, "segment_switch_distances"))
    switch_distance = as_float(switch_distance, "segment_switch_distances: switch_distance",
                               ge=0.0, error=GuidanceError)
    n = np.diff(path.waypoints, axis=0) / path.segment_lengths[:, None]
    sharp_next = np.r_[np.sum(n[1:] * n[:-1], axis=1) < 0.0, False]  # theta_(k+1) > 90
    next_bound = np.where(sharp_next, np.r_[bounds[1:], np.inf], np.inf)
    limits = CLAMP_FRACTION * np.minimum(bounds, next_bound)
    clamped = tuple(int(k) for k in np.flatnonzero(switch_distance > limits))
    return np.minimum(switch_distance, limits), clamped


def _clamp_warning(path: WaypointPath, switch_distance: float, clamped, used) -> str:
    """The waypoints of the clamped segments, in words (the first three)."""
    w = np.round(path.waypoints, 3)
    parts = [f"waypoint {k} {w[k].tolist()} to {k + 1} {w[k + 1].tolist()}: "
             f"{used[k]:.3f} m" for k in clamped[:3]]
    more = f" and {len(clamped) - 3} more" if len(clamped) > 3 else ""
    return (f"switch_distance {switch_distance:g} m is too long for {len(clamped)} "
            f"segment(s), clamped to {CLAMP_FRACTION:.0%} of what each allows: "
            + "; ".join(parts) + more)


def los_vector(p_base: np.ndarray, a: np.ndarray, n: np.ndarray, lookahead: float) -> np.ndarray:
    """v_LOS = d + Delta n with d the shortest vector from the base to the line (eq. 4.1-4.2)."""
    return _cross_track(p_base, a, n) + lookahead * n


def _cross_track(p_base: np.ndarray, a: np.ndarray, n: np.ndarray) -> np.ndarray:
    """d of eq. 4.1: the shortest vector from the base to the line through a along n."""
    rel = a - p_base
    return rel - (rel @ n) * n


def desired_rotation(v_los: np.ndarray) -> np.ndarray:
    """R_d^I = R_x(pi) R_z(psi) R_y(theta): x axis along v_LOS, zero roll (eq. 4.4).

    After the roll of pi about the inertial x axis, psi is the angle of v_LOS projected
    onto the new xy plane, and theta the angle between the twice-rotated x axis and v_LOS.
    The product is written out (a tick's hot path), with R_x(pi)'s cos and sin as
    floating point has them (sin(pi) ~ 1e-16 picks the heading of a vertical v_LOS).
    """
    C, S = _UPRIGHT_COS, _UPRIGHT_SIN
    x, y, z = float(v_los[0]), float(v_los[1]), float(v_los[2])
    y, z = C * y + S * z, C * z - S * y  # v1 = R_x(pi)^T v_LOS
    psi = math.atan2(y, x)
    theta = math.atan2(-z, math.hypot(x, y))
    c, s, ct, st = math.cos(psi), math.sin(psi), math.cos(theta), math.sin(theta)
    return np.array([[c * ct, -s, c * st],  # R_x(pi) [R_z(psi) R_y(theta)], row by row
                     [C * s * ct + S * st, C * c, C * s * st - S * ct],
                     [S * s * ct - C * st, S * c, S * s * st + C * ct]])


@dataclass(frozen=True)
class GuidanceOutput:
    """One WLOS tick: body-frame base velocity reference V_r (eq. 4.6) and diagnostics."""

    V_ref: np.ndarray  # (6,) [u, v, w, p, q, r] in the base frame [m/s, rad/s]
    R_desired: np.ndarray  # R_d^I
    v_los: np.ndarray  # world frame [m]
    segment: int
    cross_track: float  # |d| [m]
    finished: bool


class LineOfSightGuidance:
    """WLOS guidance of the base frame along a waypoint path (thesis fig. 4.1, eq. 4.1-4.6).

    Reference rates come from the attitude error R~ = (R_b^I)^T R_d^I (eq. 4.5) as
    ``attitude_gain * log3(R~)``: to first order these are the Euler angles the thesis
    extracts from R~ (unit gain), but they stay well defined for large errors. Keyword
    fields (``lookahead=2.0``) are applied to ``params`` (or to the defaults).
    """

    def __init__(self, path: WaypointPath, params: GuidanceParams | None = None, **fields):
        if not isinstance(path, WaypointPath):
            raise GuidanceError(f"LineOfSightGuidance: path must be a WaypointPath, got "
                                f"{type(path).__name__}")
        if params is not None and not isinstance(params, GuidanceParams):
            raise GuidanceError(f"LineOfSightGuidance: params must be a GuidanceParams, got "
                                f"{type(params).__name__}")
        if params is None:
            params = GuidanceParams(**fields)
        self.params = params.replace(**fields) if fields else params
        self.path = path
        s = self.params.switch_distance
        self.switch_distances, self.clamped = segment_switch_distances(path, s)
        # (a, n, length) per segment: the path is frozen, so once, not every tick
        self._segments = [path.segment(k) for k in range(path.n_segments)]
        if self.clamped:
            warnings.warn(_clamp_warning(path, s, self.clamped, self.switch_distances),
                          GuidanceWarning, stacklevel=2)
        self.segment = 0

    def reset(self) -> None:
        """Back to the first segment."""
        self.segment = 0

    def _advance(self, p_base: np.ndarray) -> float:
        """Switch segments per the module rule; return the along-track position [m]."""
        while True:
            a, n, length = self._segments[self.segment]
            along = float((p_base - a) @ n)
            last = self.segment == len(self._segments) - 1
            if last or along < length - self.switch_distances[self.segment]:
                return along
            self.segment += 1

    def update(self, p_base: np.ndarray, R_base: np.ndarray) -> GuidanceOutput:
        """Guidance for the base at position p_base (world) with orientation R_b^I."""
        p_base = np.asarray(p_base, dtype=float)
        along = self._advance(p_base)
        a, n, length = self._segments[self.segment]
        d = _cross_track(p_base, a, n)  # los_vector's d, kept for |d|
        v = d + self.params.lookahead * n
        R_d = desired_rotation(v)
        V_ref = np.empty(6)
        V_ref[:3] = (self.params.surge_speed, 0.0, 0.0)
        V_ref[3:] = self.params.attitude_gain * pin.log3(R_base.T @ R_d)
        last = self.segment == len(self._segments) - 1
        cross = math.sqrt(d @ d)  # |d| (np.linalg.norm's sqrt(d . d), without its overhead)
        return GuidanceOutput(V_ref, R_d, v, self.segment, cross, last and along >= length)
