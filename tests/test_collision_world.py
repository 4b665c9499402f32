"""Coal distances of usm_qp.collision.World against closed forms and finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from usm_qp.collision import World
from usm_qp.paths import SCENES_DIR

CAP_E = np.array([1.525, 0.0, 0.0])  # cap_e from the base, upright straight robot [m]
MODULE_8 = (1.155, 1.525)  # x range of module 8's segment from the base [m]
R_MODULE = 0.085


def obstacle_scene(tmp_path, body: str, name: str = "scene") -> World:
    """An obstacle-only scene (no robot include: World needs only the obstacles)."""
    path = tmp_path / f"{name}.xml"
    path.write_text(f'<mujoco><compiler angle="radian"/><worldbody>{body}</worldbody></mujoco>')
    return World.from_mjcf(path)


def state_with_base(robot, base):
    q = robot.neutral()
    q[:3] = base
    return robot.state(q)


@pytest.fixture
def cylinder(tmp_path):  # r 0.5, half-height 1, upright, at the origin
    return obstacle_scene(tmp_path, '<body name="obstacle_c"><geom type="cylinder" '
                                    'size="0.5 1"/></body>')


@pytest.fixture
def box(tmp_path):  # half sizes 0.5 1 1.5, at (10, 0, 0)
    return obstacle_scene(tmp_path, '<body name="obstacle_b" pos="10 0 0"><geom type="box" '
                                    'size="0.5 1 1.5"/></body>')


@pytest.mark.parametrize("p, d", [
    ((2.0, 0.3, 0.2), np.hypot(2.0, 0.3) - 0.5),  # side
    ((0.2, 0.1, 1.7), 0.7),  # cap
    ((1.0, 0.0, 1.5), np.hypot(0.5, 0.5)),  # rim
    ((0.5, 0.0, 0.0), 0.0),  # on the surface
    ((0.1, 0.2, 0.3), -(0.5 - np.hypot(0.1, 0.2))),  # inside, nearest the side
    ((0.1, 0.0, 0.9), -0.1),  # inside, nearest the cap
])
def test_point_to_cylinder(robot, cylinder, p, d):
    result = cylinder.distance(state_with_base(robot, np.array(p) - CAP_E), "cap_e")
    assert result.distance == pytest.approx(d, abs=1e-9)
    assert result.obstacle == "obstacle_c"
    assert np.linalg.norm(result.normal) == pytest.approx(1.0)
    np.testing.assert_allclose(result.point_robot, p, atol=1e-12)
    np.testing.assert_allclose(result.point_robot,
                               result.point_obstacle + result.distance * result.normal, atol=1e-9)


@pytest.mark.parametrize("offset, d", [
    ((1.2, 0.3, 0.4), 0.7),  # face
    ((0.8, 1.4, 0.0), 0.5),  # edge
    ((1.0, 2.0, 2.0), np.sqrt(1.5)),  # corner
    ((0.3, 0.2, 0.1), -0.2),  # inside
])
def test_point_to_box(robot, box, offset, d):
    p = np.array([10.0, 0, 0]) + offset
    result = box.distance(state_with_base(robot, p - CAP_E), "cap_e")
    assert result.distance == pytest.approx(d, abs=1e-9)


@pytest.mark.parametrize("tip, y0, z0", [(-2.0, 0.0, 0.0), (-1.0, 0.3, 0.5), (-0.55, 0.0, 0.2)])
def test_capsule_to_cylinder(robot, cylinder, tip, y0, z0):
    """Module 8's capsule lies along world x with its front end at (tip, y0, z0)."""
    base = np.array([tip - MODULE_8[1], y0, z0])
    result = cylinder.distance(state_with_base(robot, base), "module_8")
    assert result.distance == pytest.approx(np.hypot(tip, y0) - 0.5 - R_MODULE, abs=1e-9)


def test_capsule_into_cylinder_penetration(robot, cylinder):
    """Penetration capsule/cylinder comes from EPA on a curved support: ~1e-8, not 1e-9."""
    base = np.array([-0.45 - MODULE_8[1], 0.0, 0.0])
    result = cylinder.distance(state_with_base(robot, base), "module_8")
    assert result.distance == pytest.approx(0.45 - 0.5 - R_MODULE, abs=1e-8)


@pytest.mark.parametrize("height", [0.5, 0.05, -0.04])  # gap between segment and top face
def test_capsule_to_box(robot, box, height):
    base = np.array([10.0 - 1.34, 0.2, 1.5 + height])
    result = box.distance(state_with_base(robot, base), "module_8")
    assert result.distance == pytest.approx(height - R_MODULE, abs=1e-9)
    np.testing.assert_allclose(result.normal, [0, 0, 1], atol=1e-9)


def test_cap_at_cylinder_centre_is_defined(robot, cylinder):
    """On the axis, Coal's sphere-cylinder normal is zero and EPA is ~2e-3 off: defined."""
    result = cylinder.distance(state_with_base(robot, -CAP_E), "cap_e")
    assert result.distance == pytest.approx(-0.5, abs=5e-3)
    assert np.all(np.isfinite(result.normal))
    assert np.linalg.norm(result.normal) == pytest.approx(1.0)


@pytest.mark.parametrize("shape", ['type="sphere" size="0.5"', 'type="box" size="0.5 0.5 0.5"'])
def test_cap_at_obstacle_centre_falls_back_to_a_unit_normal(robot, tmp_path, shape):
    """Coal's normal is zero at a symmetric centre: the World uses +z, never NaN."""
    world = obstacle_scene(tmp_path, f'<body name="obstacle_s" pos="1 2 3"><geom {shape}/></body>')
    result = world.distance(state_with_base(robot, np.array([1.0, 2, 3]) - CAP_E), "cap_e")
    assert result.distance == pytest.approx(-0.5, abs=1e-9)
    assert np.all(np.isfinite(result.normal)) and np.linalg.norm(result.normal) == 1.0
    np.testing.assert_allclose(result.point_robot,
                               result.point_obstacle + result.distance * result.normal,
                               atol=1e-9)


def test_compound_obstacle_takes_the_nearest_part(robot, tmp_path):
    world = obstacle_scene(tmp_path, '<body name="obstacle_x"><geom type="box" size="1 1 1"/>'
                           '<geom type="sphere" size="0.5" pos="4 0 0"/></body>')
    result = world.distance(state_with_base(robot, np.array([3.0, 0, 0]) - CAP_E), "cap_e")
    assert result.obstacle == "obstacle_x"
    assert result.distance == pytest.approx(0.5, abs=1e-9)  # the sphere, not the box (2.0)


@pytest.mark.parametrize("shape", ['type="ellipsoid" size="0.3 0.4 0.5"',
                                   'type="capsule" size="0.3 0.6"', 'type="mesh" mesh="tet"'])
def test_other_shapes(robot, tmp_path, shape):
    asset = '<asset><mesh name="tet" vertex="0 0 0 1 0 0 0 1 0 0 0 1"/></asset>'
    path = tmp_path / "s.xml"
    path.write_text(f'<mujoco>{asset}<worldbody><body name="obstacle_s">'
                    f'<geom {shape}/></body></worldbody></mujoco>')
    world = World.from_mjcf(path)
    result = world.distance(state_with_base(robot, np.array([0, 0, 3.0]) - CAP_E), "cap_e")
    top = {"ellipsoid": 0.5, "capsule": 0.9, "mesh": 1.0}[shape.split('"')[1]]
    # MuJoCo re-centres a mesh at its centre of mass but keeps its vertices in place
    assert result.distance == pytest.approx(3.0 - top, abs=1e-8)


def random_zeta(robot, rng):
    zeta = rng.normal(size=robot.nv)
    return zeta / np.linalg.norm(zeta)


@pytest.mark.parametrize("scene, low, high", [
    ("course", [4.0, -1.5, -1.0], [10.0, 1.5, 1.0]),
    ("arbitrary", [4.0, -1.2, -1.0], [8.0, 1.2, 1.0]),  # compound: boxes + a cylinder
])
def test_distance_jacobian_matches_finite_differences(robot, rng, scene, low, high):
    """d_dot = n^T J_p zeta against central differences along random zeta (pin.integrate)."""
    world = World.from_mjcf(SCENES_DIR / f"{scene}.xml")
    h = 1e-5
    checked = 0
    for _ in range(8):
        q = robot.random_configuration(rng, margin=0.1)
        q[:3] = rng.uniform(low, high)
        state = robot.state(q)
        D = world.distances(state, influence=0.8)
        zeta = random_zeta(robot, rng)
        plus = robot.state(pin.integrate(robot.model, q, h * zeta))
        minus = robot.state(pin.integrate(robot.model, q, -h * zeta))
        for k in range(len(D)):
            g, o = D.geometries[k], D.obstacles[k]
            dp = [r for r in world.distances(plus, [g], influence=5.0) if r.obstacle == o]
            dm = [r for r in world.distances(minus, [g], influence=5.0) if r.obstacle == o]
            fd = (dp[0].distance - dm[0].distance) / (2 * h)
            assert D.J[k] @ zeta == pytest.approx(fd, abs=2e-4), (g, o)
            checked += 1
    assert checked >= 10


def test_cap_jacobian_matches_robot_point_jacobian(robot, rng):
    world = World.from_mjcf(SCENES_DIR / "single_cylinder.xml")
    q = robot.random_configuration(rng)
    q[:3] = [4.0, 0.3, 0.2]
    state = robot.state(q)
    for cap in ("cap_e", "cap_b", "cap_r"):
        r = world.distance(state, cap)
        expected = r.normal @ state.point_jacobian(cap, r.point_robot)
        np.testing.assert_allclose(world.distance_jacobian(state, r), expected, atol=1e-12)
        np.testing.assert_allclose(r.J, expected, atol=1e-12)  # the row distance() returns


def test_batched_matches_single_queries_and_skips_far_pairs(robot, rng):
    world = World.from_mjcf(SCENES_DIR / "course.xml")
    q = robot.neutral()
    q[:3] = [4.0, 0.0, 0.0]
    state = robot.state(q)
    influence = 0.6
    D = world.distances(state, influence=influence)
    assert len(D) > 0 and np.all(D.distance < influence)
    names = world.colliders(robot).names
    for name in names:
        nearest = world.distance(state, name)
        mine = [D.item(k) for k in range(len(D)) if D.geometries[k] == name]
        if nearest.distance < influence:
            assert min(r.distance for r in mine) == pytest.approx(nearest.distance, abs=1e-9)
        else:
            assert not mine
    far = world.distances(state, influence=1e-3)
    assert len(far) <= len(D)


def test_cylinder_module_shape(robot, cylinder, tmp_path):
    world = obstacle_scene(tmp_path, '<body name="obstacle_c"><geom type="cylinder" '
                                     'size="0.5 1"/></body>', "cyl")
    world = World(world.obstacles, module_shape="cylinder")
    base = np.array([-1.0 - MODULE_8[1], 0.0, 0.0])
    result = world.distance(state_with_base(robot, base), "module_8")
    assert result.distance == pytest.approx(0.5, abs=1e-9)  # flat end face, no cap radius


def test_per_object_reads_give_the_rows_of_the_memory_maps(robot, rng):
    """Without the verified memory maps (placements, Coal results), the per-object reads
    give the same rows: the fallback a different Pinocchio/Coal layout would take."""
    mapped = World.from_mjcf(SCENES_DIR / "course.xml")
    plain = World.from_mjcf(SCENES_DIR / "course.xml")
    plain.colliders(robot)
    plain._pairs._placement_map = plain._pairs._rows = None  # as if the checks had failed
    rows = 0
    for _ in range(10):
        q = robot.random_configuration(rng, margin=0.3)
        q[:3] = rng.uniform([3.0, -1.0, -0.8], [13.0, 1.0, 0.8])
        state = robot.state(q)
        a, b = mapped.distances(state), plain.distances(state)
        np.testing.assert_array_equal(a.F[:, :2], b.F[:, :2])
        np.testing.assert_allclose(a.distance, b.distance, atol=1e-8)
        rows += len(a)
    assert rows > 50


def test_sphere_inside_a_module_cylinder_takes_the_end_face(robot, tmp_path):
    """Coal's sphere-cylinder routine counts only the radial depth (-(r + R) = -0.385
    here); a sphere centred on module_8's axis 2 cm inside its front face needs only
    0.02 + R to get out through that face."""
    R = 0.3
    x = MODULE_8[1] - 0.02
    world = obstacle_scene(tmp_path, f'<body name="obstacle_s" pos="{x} 0 0">'
                                     f'<geom type="sphere" size="{R}"/></body>', "ball")
    world = World(world.obstacles, module_shape="cylinder")
    result = world.distance(state_with_base(robot, np.zeros(3)), "module_8")
    assert result.distance == pytest.approx(-(0.02 + R), abs=1e-6)


def test_the_same_placements_give_the_same_rows_whatever_came_before(robot, rng):
    """Each query starts GJK afresh (Pinocchio's cached guesses are off): a state's rows
    are bitwise the same after any other queries."""
    world = World.from_mjcf(SCENES_DIR / "course.xml")
    states = []
    for _ in range(6):
        q = robot.random_configuration(rng, margin=0.3)
        q[:3] = rng.uniform([3.0, -1.0, -0.8], [13.0, 1.0, 0.8])
        states.append(robot.state(q))
    first = [world.distances(s).F.copy() for s in states]
    for s, F in zip(states[::-1], first[::-1], strict=True):
        np.testing.assert_array_equal(world.distances(s).F, F)
