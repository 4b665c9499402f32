"""The collision broad phase: exact segment distances, containing capsules, no lost pair.

The broad phase may only skip a pair whose distance is at least the influence distance;
each of its parts is checked against an independent computation: the segment-segment
distance against a box-constrained QP (qpsolvers), the bounding capsules against Coal's
witness points on the shapes, and the whole step against Coal on every pair.
"""

from __future__ import annotations

from fractions import Fraction

import coal
import numpy as np
import pytest
from qpsolvers import solve_qp

from usm_qp.collision import World
from usm_qp.collision.kernels import SLACK, segment_closest
from usm_qp.paths import SCENES_DIR

SHAPES = """<asset><mesh name="tet" vertex="0 0 0 1.2 0 0 0 0.8 0 0 0 0.6"/></asset>
<worldbody>
  <body name="obstacle_box" pos="3 1 0" euler="0.3 0.5 0.2">
    <geom type="box" size="0.4 0.2 0.9"/></body>
  <body name="obstacle_ball" pos="5 -1 0.5"><geom type="sphere" size="0.35"/></body>
  <body name="obstacle_pill" pos="7 0.5 -0.5" euler="1.2 0 0.4">
    <geom type="capsule" size="0.2 0.7"/></body>
  <body name="obstacle_egg" pos="9 -0.5 0" euler="0 0.7 0.3">
    <geom type="ellipsoid" size="0.3 0.6 0.4"/></body>
  <body name="obstacle_post" pos="11 0 0" euler="0.4 0 0">
    <geom type="cylinder" size="0.3 1.5"/></body>
  <body name="obstacle_rock" pos="13 0.5 0.3" euler="0.2 0.9 0">
    <geom type="mesh" mesh="tet"/></body>
  <body name="obstacle_pair" pos="15 0 0"><geom type="box" size="0.3 0.3 0.3"/>
    <geom type="cylinder" size="0.2 0.8" pos="0.8 0 0" zaxis="1 0 0"/></body>
</worldbody>"""


@pytest.fixture
def shapes_world(tmp_path) -> World:
    path = tmp_path / "shapes.xml"
    path.write_text(f"<mujoco>{SHAPES}</mujoco>")
    return World.from_mjcf(path)


def qp_segment_distance2(p, u, q, v) -> float:
    """min |p + s u - q - t v|^2 over the unit square, as a QP in (s, t) (daqp)."""
    A = np.column_stack([u, -v])
    r = p - q
    P = A.T @ A + 1e-12 * np.eye(2)
    x = solve_qp(P, A.T @ r, lb=np.zeros(2), ub=np.ones(2), solver="daqp")
    return float(np.sum((r + A @ x) ** 2))


def segment_distance2(P, a, i, Q, b, j) -> float:
    return segment_closest(P, a, i, Q, b, j)[2]


def exact_segment_distance2(p, u, q, v) -> Fraction:
    """min |r + s u - t v|^2 over the unit square in exact rational arithmetic: the
    smallest value over the KKT candidates (interior stationary point, and each edge
    with the other parameter at 0 or 1, clamped)."""
    p, u, q, v = ([Fraction(x) for x in w] for w in (p, u, q, v))
    r = [a - b for a, b in zip(p, q, strict=True)]

    def dot(x, y):
        return sum(a * b for a, b in zip(x, y, strict=True))

    def f(s, t):
        w = [r[k] + s * u[k] - t * v[k] for k in range(3)]
        return dot(w, w)

    def clamp(x):
        return min(max(x, Fraction(0)), Fraction(1))

    uu, vv, uv, ru, rv = dot(u, u), dot(v, v), dot(u, v), dot(r, u), dot(r, v)
    values = [f(Fraction(s), Fraction(t)) for s in (0, 1) for t in (0, 1)]
    for t in (Fraction(0), Fraction(1)):  # s free on the edges t = 0, 1
        if uu:
            values.append(f(clamp((t * uv - ru) / uu), t))
    for s in (Fraction(0), Fraction(1)):  # t free on the edges s = 0, 1
        if vv:
            values.append(f(s, clamp((rv + s * uv) / vv)))
    det = uu * vv - uv * uv
    if det:
        s = (uv * rv - ru * vv) / det
        t = (uu * rv - uv * ru) / det
        if 0 <= s <= 1 and 0 <= t <= 1:
            values.append(f(s, t))
    return min(values)


def random_segments(rng, n):
    """Seeded segments, with the special cases mixed in: points, parallel, collinear."""
    out = []
    for k in range(n):
        p, u, q, v = (rng.normal(size=3) for _ in range(4))
        case = k % 6
        if case == 1:
            u[:] = 0.0  # a point against a segment
        elif case == 2:
            u[:] = v[:] = 0.0  # two points
        elif case == 3:
            v = -0.7 * u  # parallel
        elif case == 4:
            q, v = p + 0.3 * u, 2.0 * u  # collinear, overlapping
        out.append((p, u, q, v))
    return out


def test_segment_distance_matches_a_qp(rng):
    for p, u, q, v in random_segments(rng, 300):
        got = segment_distance2(np.concatenate([p, u])[None], 0, 0,
                                np.concatenate([q, v])[None], 0, 0)
        assert got == pytest.approx(qp_segment_distance2(p, u, q, v), abs=1e-9)


def test_segment_rounding_stays_within_the_broad_phase_slack(rng):
    """Nearly parallel segments (angles 1e-4 .. 1e-10 rad) against exact rationals: the
    computed distance never exceeds the exact one by SLACK (1 + |u| + |v|)."""
    worst = 0.0
    for k in range(200):
        u = rng.normal(size=3) * rng.uniform(0.1, 6.0)
        axis = np.cross(u, rng.normal(size=3))
        angle = 10.0 ** -rng.uniform(4, 10) if k % 4 else 0.3  # and some not parallel
        v = -(1 + rng.uniform(-0.5, 2)) * (u * np.cos(angle) + np.linalg.norm(u) * angle
                                           * axis / np.linalg.norm(axis))
        p, q = rng.normal(size=3), rng.normal(size=3)
        got = np.sqrt(segment_distance2(np.concatenate([p, u])[None], 0, 0,
                                        np.concatenate([q, v])[None], 0, 0))
        exact = np.sqrt(float(exact_segment_distance2(p, u, q, v)))
        excess = (got - exact) / (1.0 + np.linalg.norm(u) + np.linalg.norm(v))
        worst = max(worst, excess)
        if k % 4 == 0:  # not parallel: exact to rounding
            assert got == pytest.approx(exact, abs=1e-9 * (1 + exact))
    assert worst < SLACK / 10


def test_bounding_capsules_contain_their_shapes(shapes_world, rng):
    """Coal's witness points on each geom, seen from 200 directions, lie in its capsule."""
    probe = coal.Sphere(1e-6)
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    for geom in (g for o in shapes_world.obstacles for g in o.geoms):
        a, b, radius = geom.capsule[:3], geom.capsule[3:6], geom.capsule[6]
        tf = coal.Transform3s(geom.placement.rotation, geom.placement.translation)
        worst = -np.inf
        for direction in rng.normal(size=(200, 3)):
            x = geom.placement.translation + 5.0 * direction / np.linalg.norm(direction)
            result.clear()
            coal.distance(probe, coal.Transform3s(np.eye(3), x), geom.shape, tf, request, result)
            w = result.getNearestPoint2()
            gap = segment_distance2(np.concatenate([w, np.zeros(3)])[None], 0, 0,
                                    np.concatenate([a, b - a])[None], 0, 0)
            worst = max(worst, np.sqrt(gap) - radius)
        assert worst <= 1e-6, geom.name  # Coal's witness points are exact to ~1e-8
        if geom.kind in ("cylinder", "capsule", "sphere"):
            assert worst > -1e-3, geom.name  # and these capsules touch the shape


def every_pair(world: World, state) -> dict[tuple[int, int], float]:
    """(collider, obstacle) -> Coal distance, nearest geom, over every pair (no broad phase)."""
    rc = world.colliders(state.robot)
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    request.enable_signed_distance = True
    request.gjk_tolerance = request.epa_tolerance = world.tolerance
    out = {}
    for i, obj in enumerate(rc.geometry.geometryObjects):
        M = state.data.oMi[obj.parentJoint] * obj.placement  # the collider in the world
        tf = coal.Transform3s(M.rotation, M.translation)
        for o, obstacle in enumerate(world.obstacles):
            for geom in obstacle.geoms:
                result.clear()
                d = coal.distance(obj.geometry, tf, geom.shape,
                                  coal.Transform3s(geom.placement.rotation,
                                                   geom.placement.translation),
                                  request, result)
                out[i, o] = min(out.get((i, o), np.inf), d)
    return out


@pytest.mark.parametrize("scene, low, high, module_shape", [
    ("course", [3.0, -1.0, -0.8], [13.0, 1.0, 0.8], "capsule"),
    ("course", [3.0, -1.0, -0.8], [13.0, 1.0, 0.8], "cylinder"),
    ("single_cylinder", [2.0, -1.5, -1.0], [6.0, 1.5, 1.0], "capsule"),
    ("arbitrary", [3.0, -1.5, -1.0], [8.0, 1.5, 1.0], "capsule"),
    ("shapes", [2.0, -1.5, -1.0], [16.0, 1.5, 1.0], "capsule"),
])
def test_broad_phase_loses_no_pair_within_the_influence_distance(robot, rng, shapes_world,
                                                                 scene, low, high,
                                                                 module_shape):
    world = shapes_world if scene == "shapes" else World.from_mjcf(SCENES_DIR / f"{scene}.xml")
    world = World(world.obstacles, module_shape=module_shape)
    n_pairs = len(world.colliders(robot).names) * sum(len(o.geoms) for o in world.obstacles)
    skipped = checked = 0
    while checked < 10:
        q = robot.random_configuration(rng, margin=0.3)
        q[:3] = rng.uniform(low, high)
        state = robot.state(q)
        truth = every_pair(world, state)
        if min(truth.values()) < 0.01:
            continue  # penetration depths have their own tests (test_collision_world.py)
        checked += 1
        for influence in (0.3, 1.0):
            D = world.distances(state, influence=influence)
            got = {(int(i), int(o)): d for i, o, d in
                   zip(D.collider_index, D.obstacle_index, D.distance, strict=True)}
            near = {key: d for key, d in truth.items() if d < influence - 1e-8}
            assert near.keys() <= got.keys()
            for key, d in got.items():
                assert d == pytest.approx(truth[key], abs=1e-8)
            skipped += n_pairs - len(world.candidates(state, influence=influence))
    assert skipped > 0  # the broad phase did skip pairs


def test_capsule_bound_skips_a_point_off_a_cylinder_corner(robot, tmp_path):
    """A CAP 0.55 m from an upright cylinder, diagonally: 0.34 m from its bounding box,
    so the sphere-box test keeps it for d_i = 0.5; the capsule bound (exact here) skips it."""
    path = tmp_path / "post.xml"
    path.write_text('<mujoco><worldbody><body name="obstacle_post"><geom type="cylinder" '
                    'size="0.5 3"/></body></worldbody></mujoco>')
    world = World.from_mjcf(path)
    q = robot.neutral()
    cap_e = np.array([1.525, 0.0, 0.0])  # cap_e from the base, straight robot
    q[:3] = np.array([1.05, 1.05, 0.0]) / np.sqrt(2) - cap_e
    state = robot.state(q)
    assert world.distance(state, "cap_e").distance == pytest.approx(0.55, abs=1e-9)
    assert len(world.candidates(state, ["cap_e"], influence=0.5)) == 0
    assert len(world.candidates(state, ["cap_e"], influence=0.56)) == 1


def segment_to_line(p, u, c, axis) -> float:
    """Distance from the segment p + s u (s in [0, 1]) to the line c + t axis (unit)."""
    P = np.eye(3) - np.outer(axis, axis)  # onto the plane normal to the line
    a, b = P @ (p - c), P @ u
    s = np.clip(-(a @ b) / (b @ b), 0.0, 1.0) if b @ b > 0 else 0.0
    return float(np.linalg.norm(a + s * b))


def test_module_depths_in_long_cylinders_match_the_closed_form(robot, rng):
    """Modules in and beside the course's 6 m cylinders (the robot within |z| < 1.3 m of
    their middles, so every contact is on the side): d = dist(module axis, cylinder
    axis) - r_module - R, penetrating or not. Coal's EPA alone gets ~5 % of the
    penetrating pairs wrong (a face that is not the nearest, up to -1.8e308 m)."""
    world = World.from_mjcf(SCENES_DIR / "course.xml")
    rc = world.colliders(robot)
    geoms = [g for o in world.obstacles for g in o.geoms]
    checked = penetrating = 0
    for _ in range(150):
        q = robot.random_configuration(rng, margin=0.3)
        q[:3] = rng.uniform([3.0, -1.0, -0.8], [13.0, 1.0, 0.8])
        state = robot.state(q)
        D = world.distances(state, influence=1.0)
        for i, o, d in zip(D.collider_index.tolist(), D.obstacle_index.tolist(),
                           D.distance.tolist(), strict=True):
            obj = rc.geometry.geometryObjects[i]
            if not isinstance(obj.geometry, coal.Capsule):
                continue
            M = state.data.oMi[obj.parentJoint] * obj.placement
            h, r = obj.geometry.halfLength, obj.geometry.radius
            z = M.rotation[:, 2]
            geom = geoms[o]
            axis = geom.placement.rotation[:, 2]
            expected = segment_to_line(M.translation - h * z, 2 * h * z,
                                       geom.placement.translation, axis) - r - 0.5
            assert d == pytest.approx(expected, abs=1e-6), (rc.names[i], geom.name)
            checked += 1
            penetrating += d < 0
    assert checked > 500 and penetrating > 100


def test_a_name_given_twice_counts_once(robot):
    world = World.from_mjcf(SCENES_DIR / "course.xml")
    q = robot.neutral()
    q[:3] = [4.0, 0.0, 0.0]
    state = robot.state(q)
    names = list(world.colliders(robot).names)
    once = world.distances(state, names[::-1], influence=np.inf)
    twice = world.distances(state, names[::-1] * 3, influence=np.inf)
    np.testing.assert_array_equal(once.F[:, :2], twice.F[:, :2])  # the same pairs
    np.testing.assert_allclose(once.distance, twice.distance, atol=1e-9)
    assert len(once) == len(names) * len(world.obstacles)
