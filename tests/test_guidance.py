"""WLOS guidance (thesis eq. 4.1-4.6) and the configuration guidance law (eq. 4.7-4.9)."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

from usm_qp.errors import GuidanceError
from usm_qp.guidance import (
    GuidanceParams,
    GuidanceWarning,
    LineOfSightGuidance,
    WaypointPath,
    desired_rotation,
    end_references,
    los_vector,
    switch_distance_bounds,
)


def test_desired_rotation_points_x_along_los_with_zero_roll(rng):
    for _ in range(50):
        v = rng.normal(size=3)
        R = desired_rotation(v)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R[:, 0], v / np.linalg.norm(v), atol=1e-12)
        assert abs(R[2, 1]) < 1e-12  # body y axis horizontal: zero roll
        assert R[2, 2] <= 1e-12  # body z axis points down (upright)


def test_desired_rotation_matches_thesis_figure_4_5():
    """phi = pi, psi = -pi/4, theta = pi/4 built from elemental rotations (eq. 4.4)."""
    R = (pin.utils.rotate("x", np.pi) @ pin.utils.rotate("z", -np.pi / 4)
         @ pin.utils.rotate("y", np.pi / 4))
    np.testing.assert_allclose(desired_rotation(3.0 * R[:, 0]), R, atol=1e-12)


def test_los_vector_is_cross_track_plus_lookahead(rng):
    a, n = rng.normal(size=3), rng.normal(size=3)
    n /= np.linalg.norm(n)
    p = rng.normal(size=3) * 5
    v = los_vector(p, a, n, 3.0)
    d = v - 3.0 * n
    assert d @ n == pytest.approx(0.0, abs=1e-12)
    # p + d lies on the line: its distance to a long segment through a is zero
    seg = WaypointPath(np.array([a - 100 * n, a + 100 * n]))
    assert seg.distance(p + d) == pytest.approx(0.0, abs=1e-9)
    assert np.linalg.norm(d) == pytest.approx(seg.distance(p), abs=1e-9)


def test_path_distance_matches_dense_sampling(rng):
    path = WaypointPath(rng.normal(size=(5, 3)) * 4)
    t = np.linspace(0, 1, 20001)[:, None]
    samples = np.vstack([a + t * (b - a) for a, b in zip(path.waypoints[:-1],
                                                         path.waypoints[1:], strict=True)])
    points = rng.normal(size=(30, 3)) * 4
    brute = np.array([np.linalg.norm(samples - p, axis=1).min() for p in points])
    np.testing.assert_allclose(path.distance(points), brute, atol=2e-3)


def test_bad_paths_are_rejected():
    with pytest.raises(GuidanceError, match="at least two"):
        WaypointPath(np.array([[0.0, 0, 0]]))
    with pytest.raises(GuidanceError, match="waypoints 1 and 2 are the same"):
        WaypointPath(np.array([[0.0, 0, 0], [1, 0, 0], [1, 0, 0]]))
    with pytest.raises(GuidanceError, match="lookahead"):
        GuidanceParams(lookahead=0.0, surge_speed=0.5)


def _fly(guidance: LineOfSightGuidance, p, R, dt=0.05, steps=4000):
    """A kinematic vehicle that moves at the reference body velocity (no dynamics)."""
    segments, deviation = [], []
    for _ in range(steps):
        out = guidance.update(p, R)
        segments.append(out.segment)
        deviation.append(guidance.path.distance(p))
        if out.finished:
            break
        p = p + R @ out.V_ref[:3] * dt
        R = R @ pin.exp3(out.V_ref[3:] * dt)
    return out, np.array(segments), np.array(deviation)


def test_wlos_converges_and_follows_a_reversal():
    wps = np.array([[0.0, 0, 0], [30, 0, 0], [30, 6, -3], [0, 6, -3]])  # includes a 180 deg turn
    g = LineOfSightGuidance(WaypointPath(wps), GuidanceParams(lookahead=3.0, surge_speed=1.0,
                                                              switch_distance=2.0))
    R0 = pin.utils.rotate("x", np.pi)
    out, segments, deviation = _fly(g, np.array([0.0, -4.0, 1.0]), R0)
    assert out.finished
    assert np.all(np.diff(segments) >= 0) and set(segments) == {0, 1, 2}
    assert deviation[-1] < 0.05  # converged onto the last straight
    assert deviation[len(deviation) // 6] < deviation[0]  # approaches from the initial offset


def test_configuration_references(rng):
    p_b = rng.normal(size=3)
    R_b = pin.utils.rotate("x", np.pi) @ pin.utils.rotate("z", 0.3)
    v = R_b @ np.array([1.0, 1.0, 0.0])  # LOS 45 deg to starboard in the base frame
    f0, r0 = end_references(p_b, R_b, v, 0.0, 1.5, 1.7)
    np.testing.assert_allclose(f0, p_b + R_b @ [1.5, 0, 0], atol=1e-12)
    np.testing.assert_allclose(r0, p_b + R_b @ [-1.7, 0, 0], atol=1e-12)
    f1, r1 = end_references(p_b, R_b, v, 1.0, 1.5, 1.7)
    np.testing.assert_allclose(f1 - p_b, 1.5 * v / np.linalg.norm(v), atol=1e-12)
    fh, rh = end_references(p_b, R_b, v, 0.5, 1.5, 1.7)
    front_b, rear_b = R_b.T @ (fh - p_b), R_b.T @ (rh - p_b)
    assert np.degrees(np.arctan2(front_b[1], front_b[0])) == pytest.approx(22.5)
    assert rear_b[1] > 0 and front_b[1] > 0  # both ends bend towards the path
    assert np.linalg.norm(rear_b) == pytest.approx(1.7)
    with pytest.raises(GuidanceError, match="curve_factor"):
        end_references(p_b, R_b, v, 1.5, 1.5, 1.7)


@pytest.mark.parametrize("start", [(20.0, -20.0), (-20.0, 20.0)])
def test_docking_spiral_properties(start):
    from usm_qp.guidance.library import docking_spiral

    w = docking_spiral(start, n_waypoints=40)
    np.testing.assert_allclose(w[0, :2], start)
    np.testing.assert_allclose(w[-1], 0.0, atol=1e-12)
    radius = np.linalg.norm(w[:, :2], axis=1)
    assert np.all(np.diff(radius) < 0)  # monotone approach
    last = w[-1] - w[-2]
    np.testing.assert_allclose(last / np.linalg.norm(last), [-1, 0, 0], atol=1e-2)
    WaypointPath(w)  # valid: no repeated waypoints
    w3 = docking_spiral(start, z_start=-170.0, z_end=-180.0)
    assert w3[0, 2] == -170.0 and w3[-1, 2] == -180.0


def test_waypoint_course_has_reversal_and_long_straights():
    from usm_qp.guidance.library import waypoint_course

    path = WaypointPath(waypoint_course())
    d = np.diff(path.waypoints, axis=0)
    u = d / np.linalg.norm(d, axis=1)[:, None]
    reversal = np.degrees(np.arccos(np.clip(np.sum(u[2:] * u[:-2], axis=1), -1, 1)))
    k = int(np.argmax(reversal))
    assert reversal[k] > 170.0  # heading reversed across one short connecting segment
    assert path.segment_lengths[k + 1] <= 10.0
    assert path.segment_lengths.max() >= 40.0
    assert np.ptp(path.waypoints[:, 2]) > 0  # 3D


@pytest.mark.parametrize("turns", [0, 1, 2])
def test_docking_spiral_whole_turns_keep_the_start(turns):
    from usm_qp.guidance.library import docking_spiral

    w = docking_spiral((20.0, -20.0), extra_turns=turns)
    np.testing.assert_allclose(w[0, :2], [20.0, -20.0], atol=1e-12)
    with pytest.raises(GuidanceError, match="whole number"):
        docking_spiral((20.0, -20.0), extra_turns=0.5)


def _tracked_segments(waypoints: np.ndarray, switch: np.ndarray, step: float = 0.005):
    """The switching rule re-implemented for a base moving exactly along the polyline,
    with switch distance ``switch[k]`` on segment k: the segments that are selected while
    the base is on them (plain numpy, no guidance object)."""
    lengths = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    k, tracked = 0, set()
    for j, (a, length) in enumerate(zip(waypoints[:-1], lengths, strict=True)):
        n = (waypoints[j + 1] - a) / length
        for c in np.arange(0.0, length, step):
            p = a + c * n
            while k < len(lengths) - 1:
                a_k = waypoints[k]
                n_k = (waypoints[k + 1] - a_k) / lengths[k]
                if (p - a_k) @ n_k < lengths[k] - switch[k]:
                    break
                k += 1
            if k == j:
                tracked.add(j)
    return tracked


def _random_path(rng) -> WaypointPath:
    steps = rng.normal(size=(4, 3)) * rng.uniform(0.3, 2.5, size=(4, 1))
    return WaypointPath(np.cumsum(np.vstack([np.zeros(3), steps]), axis=0))


def test_switch_distance_bound_is_where_the_rule_starts_skipping(rng):
    """switch_distance_bounds against an independent replay of the rule on random paths
    (turns sharper than 90 deg included): a switch distance below every bound tracks every
    segment, one at or above a bound skips a segment; the guidance's clamped switch
    distances track every segment whatever was asked."""
    below = above = 0
    for _ in range(60):
        path = _random_path(rng)
        bound = switch_distance_bounds(path).min()
        s = float(rng.uniform(0.0, 3.0))
        if abs(bound - s) < 0.05:  # too close to call at the replay's step
            continue
        skipped = set(range(path.n_segments)) - _tracked_segments(
            path.waypoints, np.full(path.n_segments, s))
        assert bool(skipped) == (s >= bound), (path.segment_lengths, s)
        below, above = below + (s < bound), above + (s >= bound)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            guidance = LineOfSightGuidance(path, GuidanceParams(switch_distance=s))
        assert bool(caught) == bool(guidance.clamped) and (s < bound or guidance.clamped)
        used = guidance.switch_distances
        assert np.all(used[list(guidance.clamped)] < s)  # clamped where listed, ...
        assert np.all(np.delete(used, list(guidance.clamped)) == s)  # ... nowhere else
        assert _tracked_segments(path.waypoints, used) == set(range(path.n_segments))
    assert below > 5 and above > 5  # both sides were exercised


def test_clamped_switch_distance_names_the_waypoints():
    path = WaypointPath(np.array([[0.0, 0, 0], [10, 0, 0], [10, 0.8, 0], [20, 0.8, 0]]))
    with pytest.warns(GuidanceWarning, match=r"waypoint 1 \[10.0, 0.0, 0.0\] to 2 "
                                             r"\[10.0, 0.8, 0.0\]: 0.720 m"):
        g = LineOfSightGuidance(path, GuidanceParams(switch_distance=1.0))
    assert g.clamped == (1,) and g.switch_distances[0] == g.switch_distances[2] == 1.0
    reversal = WaypointPath(np.array([[0.0, 0, 0], [10, 0, 0], [4, 1, 0], [4, 9, 0]]))
    bounds = switch_distance_bounds(reversal)  # 171 deg turn: 6.08 m / (1 + 0.986)
    assert bounds[1] == pytest.approx(np.sqrt(37) / (1 + 6 / np.sqrt(37)))
    # the last segment never switches: its length does not matter
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        LineOfSightGuidance(WaypointPath(np.array([[0.0, 0, 0], [10, 0, 0], [10, 0.5, 0]])),
                            GuidanceParams(switch_distance=1.0))


def test_clamped_guidance_flies_every_segment():
    """The kinematic vehicle on a path with segments shorter than the switch distance:
    every segment is still followed in turn."""
    wps = np.array([[0.0, 0, 0], [12, 0, 0], [12, 1.5, 0], [13.5, 1.5, -0.5], [30, 1.5, -0.5]])
    with pytest.warns(GuidanceWarning):
        g = LineOfSightGuidance(WaypointPath(wps), GuidanceParams(
            lookahead=1.5, surge_speed=0.5, switch_distance=2.0))
    out, segments, _ = _fly(g, np.array([0.0, 0.0, 0.0]), pin.utils.rotate("x", np.pi),
                            steps=20000)
    assert out.finished and set(segments) == set(range(4))
