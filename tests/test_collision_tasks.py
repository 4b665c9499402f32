"""Collision-avoidance tasks: thesis activation rules (eq. 4.19-4.20, fig. 4.12), damper."""

from __future__ import annotations

import numpy as np
import pytest

from usm_qp import ModelError, TaskError
from usm_qp.collision import World
from usm_qp.errors import StateError
from usm_qp.paths import SCENES_DIR
from usm_qp.tasks.base import TaskKind
from usm_qp.tasks.collision_avoidance import (
    CollisionAvoidance,
    VelocityDamper,
    collision_avoidance_tasks,
    directional_task,
)

CAP_OFFSET = {"cap_e": 1.525, "cap_b": 0.0, "cap_r": -1.775}  # x from the base, straight
OBSTACLE_X, RADIUS = 6.0, 0.5  # single_cylinder.xml: upright, r 0.5, at (6, 0)


@pytest.fixture(scope="module")
def world():
    return World.from_mjcf(SCENES_DIR / "single_cylinder.xml")


def straight_state(robot, x_e: float, y: float):
    """The straight upright robot with its end-effector CAP at (x_e, y, 0)."""
    q = robot.neutral()
    q[:3] = [x_e - CAP_OFFSET["cap_e"], y, 0.0]
    return robot.state(q)


def test_fig_4_12_activation_sequence(robot, world):
    """Three CAPs pass the cylinder at 1 m from its axis (sigma_min 0.5 < R_o = 1).

    Each CA task switches on when sigma < R_o (eq. 4.19) and off once sigma >= R_o with the
    obstacle behind (eq. 4.20); the active sets run {} {e} {e,b} {b} {b,r} {r} {} as in
    thesis fig. 4.12 (t1..t4), at the instants the closed forms give.
    """
    y, R_o, goal = 1.0, 1.0, np.array([30.0, 1.0, 0.0])
    tasks = collision_avoidance_tasks(world, radius=R_o, gain=1.0, goal=goal)
    D = directional_task(robot, "cap_e", goal)
    half = np.sqrt((R_o + RADIUS) ** 2 - y**2)  # |x - x_o| where sigma = R_o
    switches, sets = {t.geometry: [] for t in tasks}, []
    step = 0.01
    for x_e in np.arange(3.0, 13.0, step):
        state = straight_state(robot, x_e, y)
        active = []
        for task in tasks:
            rows = task.rows(state)
            assert rows.dim == (1 if task.active else 0)
            if rows.info["switched"]:
                switches[task.geometry].append(x_e)
            if task.active:
                active.append(task.geometry[-1])
        assert D.rows(state).dim == 1  # the directional task is always in the active set
        if not sets or sets[-1] != active:
            sets.append(active)
    assert sets == [[], ["e"], ["e", "b"], ["b"], ["b", "r"], ["r"], []]
    for cap, xs in switches.items():
        x_cap_on = OBSTACLE_X - half  # eq. 4.19: sigma < R_o
        x_cap_off = OBSTACLE_X + half  # eq. 4.20: sigma >= R_o and passed
        shift = CAP_OFFSET["cap_e"] - CAP_OFFSET[cap]
        assert xs[0] == pytest.approx(x_cap_on + shift, abs=step)
        assert xs[1] == pytest.approx(x_cap_off + shift, abs=step)
        assert len(xs) == 2


def test_stays_active_while_the_obstacle_is_in_the_way(robot, world):
    """Fig. 4.12 t3: sigma is back above R_o but v_n^T v_d < 0, so the task stays active."""
    goal = np.array([30.0, 1.8, 0.0])
    task = CollisionAvoidance(world, "cap_e", radius=1.0, gain=2.0, goal=goal)
    task.rows(straight_state(robot, 5.4, 1.0))  # sigma = 0.66 < R_o: on
    assert task.active
    rows = task.rows(straight_state(robot, 5.6, 1.8))  # sigma = 1.34 >= R_o, obstacle ahead
    assert rows.info["distance"] > 1.0 and task.active and rows.dim == 1
    assert rows.lower[0] == pytest.approx(2.0 * (1.0 - rows.info["distance"]))
    assert task.rows(straight_state(robot, 5.99, 1.8)).dim == 1
    assert task.rows(straight_state(robot, 6.01, 1.8)).dim == 0  # passed: off (eq. 4.20)
    assert task.rows(straight_state(robot, 6.01, 1.8)).dim == 0  # idempotent


def test_active_row_is_the_position_norm_clik(robot, world, rng):
    task = CollisionAvoidance(world, "cap_e", radius=1.0, gain=0.7)
    state = straight_state(robot, 5.2, 0.4)
    rows = task.rows(state)
    assert rows.kind is TaskKind.EQUALITY and rows.dim == 1
    r = world.distance(state, "cap_e")
    np.testing.assert_allclose(rows.J[0], r.normal @ state.point_jacobian("cap_e", r.point_robot))
    assert rows.target[0] == pytest.approx(0.7 * (1.0 - r.distance))


def test_velocity_damper_rows(robot, world):
    damper = VelocityDamper(world, influence=1.0, safety=0.2, gain=0.5)
    state = straight_state(robot, 5.3, 0.0)
    rows = damper.rows(state)
    D = rows.info["distances"]
    assert rows.kind is TaskKind.INEQUALITY and rows.dim == len(D) > 0
    assert set(D.geometries) >= {"cap_e", "module_8"}
    np.testing.assert_allclose(rows.J, -D.J)
    np.testing.assert_allclose(rows.upper, 0.5 * (D.distance - 0.2) / 0.8)
    assert np.all(np.isneginf(rows.lower))
    far = damper.rows(straight_state(robot, 0.0, 0.0))
    assert far.dim == 0 and far.J.shape == (0, robot.nv)
    caps = VelocityDamper(world, ["cap_e"], influence=1.0).rows(state)
    assert caps.info["distances"].geometries == ("cap_e",)


@pytest.mark.parametrize("kwargs, match", [
    ({"influence": 0.5, "safety": 0.5}, "must be below"),
    ({"safety": -0.1}, "safety distance"),
    ({"gain": 0.0}, "gain xi"),
    ({"influence": float("nan")}, "NaN"),
])
def test_velocity_damper_checks_its_numbers(world, kwargs, match):
    with pytest.raises(TaskError, match=match):
        VelocityDamper(world, **kwargs)


def test_ca_task_checks_its_numbers(robot, world):
    with pytest.raises(TaskError, match="radius"):
        CollisionAvoidance(world, "cap_e", radius=0.0)
    with pytest.raises(TaskError, match="gain"):
        CollisionAvoidance(world, "cap_e", gain=-1.0)
    with pytest.raises(TaskError, match="goal"):
        CollisionAvoidance(world, "cap_e", goal=[1.0, 2.0])
    with pytest.raises(StateError, match="state must be a KinematicState"):
        CollisionAvoidance(world, "cap_e").rows(None)
    with pytest.raises(ModelError, match="unknown robot geometry"):
        CollisionAvoidance(world, "nose").rows(robot.state(robot.neutral()))


def test_a_gain_changed_to_nan_after_construction_is_refused(robot):
    world = World.from_mjcf(SCENES_DIR / "single_cylinder.xml")
    q = robot.neutral()
    q[:3] = [4.0, 0.3, 0.0]
    state = robot.state(q)
    damper = VelocityDamper(world, influence=3.0)
    ca = CollisionAvoidance(world, "cap_e", radius=3.0)
    assert damper.rows(state).dim > 0 and ca.rows(state).dim == 1  # both have rows here
    damper.gain, ca.gain = float("nan"), np.array([np.nan])
    with pytest.raises(TaskError, match="damper bounds not finite"):
        damper.rows(state)
    with pytest.raises(TaskError, match="desired rate not finite"):
        ca.rows(state)
