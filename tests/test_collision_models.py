"""Cross-checks of the collision model: MuJoCo agreement, a numpy reference, modules."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from usm_qp.collision import World
from usm_qp.kinematics.mujoco_convert import qpos_from_q
from usm_qp.paths import SCENES_DIR
from usm_qp.tasks.collision_avoidance import CollisionAvoidance


def test_module_colliders_sit_where_mujoco_puts_the_module_geoms(robot, mj_model, rng):
    """Capsule centres and axes (Coal, via Pinocchio) = MuJoCo's geom_xpos / geom_xmat z."""
    world = World.from_mjcf(SCENES_DIR / "single_cylinder.xml")
    rc = world.colliders(robot)
    data = mujoco.MjData(mj_model)
    for _ in range(5):
        q = robot.random_configuration(rng)
        data.qpos[:] = qpos_from_q(q)
        mujoco.mj_kinematics(mj_model, data)
        world.distances(robot.state(q), influence=0.1)  # refreshes the placements
        for i, name in enumerate(rc.names):
            if not name.startswith("module_"):
                continue
            M = world._pairs._oMg[i]
            g = mj_model.geom(name).id
            np.testing.assert_allclose(M.translation, data.geom_xpos[g], atol=1e-12)
            np.testing.assert_allclose(M.rotation[:, 2], data.geom_xmat[g].reshape(3, 3)[:, 2],
                                       atol=1e-12)


def box_signed_distance(p: np.ndarray, half: np.ndarray) -> float:
    """Plain-numpy reference: signed distance of a point to an axis-aligned box."""
    excess = np.abs(p) - half
    outside = np.linalg.norm(np.maximum(excess, 0.0))
    return outside if outside > 0 else float(excess.max())


@pytest.fixture(scope="module")
def box_world(tmp_path_factory):
    path = tmp_path_factory.mktemp("box") / "box.xml"
    path.write_text('<mujoco><worldbody><body name="obstacle_box">'
                    '<geom type="box" size="0.4 0.7 1.1"/></body></worldbody></mujoco>')
    return World.from_mjcf(path)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3))
def test_point_to_box_matches_numpy_reference(robot, box_world, p):
    p = np.array(p)
    q = robot.neutral()
    q[:3] = p - [1.525, 0.0, 0.0]  # cap_e at p
    result = box_world.distance(robot.state(q), "cap_e")
    assert result.distance == pytest.approx(box_signed_distance(p, np.array([0.4, 0.7, 1.1])),
                                            abs=1e-9)


def test_ca_task_on_a_module(robot):
    """Whole-body thesis CA: the task works for a module, with its witness point."""
    world = World.from_mjcf(SCENES_DIR / "arbitrary.xml")
    task = CollisionAvoidance(world, "module_6", radius=1.0, gain=1.0, goal=[12.0, 0, 0])
    q = robot.neutral()
    q[:3] = [4.2, -0.2, 0.1]
    state = robot.state(q)
    rows = task.rows(state)
    r = world.distance(state, "module_6")
    assert rows.dim == 1 and rows.info["distance"] == r.distance < 1.0
    assert rows.info["obstacle"] == "obstacle_arbitrary"
    np.testing.assert_allclose(rows.J[0], world.distance_jacobian(state, r), atol=1e-12)
    zeta = np.random.default_rng(7).normal(size=robot.nv)
    h = 1e-5
    d = [world.distance(robot.state(pin.integrate(robot.model, q, s * h * zeta)),
                        "module_6").distance for s in (1, -1)]
    assert rows.J[0] @ zeta == pytest.approx((d[0] - d[1]) / (2 * h), abs=1e-4)
