"""What the entry-point checks do besides refusing (tests/test_*api_errors.py refuse): a
current table in any order, geometry names checked against the task's own robot, and a
refused reset that leaves the simulator as it was."""

from __future__ import annotations

import numpy as np
import pytest

from usm_qp.collision import World
from usm_qp.errors import ModelError, StateError
from usm_qp.paths import SCENES_DIR
from usm_qp.simulation import Simulator, table_current
from usm_qp.tasks.collision_avoidance import CollisionAvoidance, VelocityDamper

SCENE = SCENES_DIR / "single_cylinder.xml"


def test_a_current_table_in_any_order_is_the_sorted_one(rng):
    times = np.array([4.0, 0.0, 2.5, 1.0])
    velocities = rng.normal(size=(4, 3))
    shuffled, ordered = table_current(times, velocities), table_current(
        times[[1, 3, 2, 0]], velocities[[1, 3, 2, 0]])
    for t in (0.0, 0.3, 1.7, 2.5, 3.9, 10.0):
        expected = [np.interp(t, np.sort(times), velocities[np.argsort(times), k])
                    for k in range(3)]
        np.testing.assert_array_equal(shuffled(t), expected)
        np.testing.assert_array_equal(ordered(t), expected)


def test_a_geometry_is_checked_against_the_tasks_own_robot(robot):
    """A world serves any robot: a name is checked at construction against the robot the
    task is given, else at the first rows against the state's robot, never against the
    robot the world happened to be queried with last."""
    from usm_qp import Robot
    from usm_qp.paths import ROBOTS_DIR

    usm13 = Robot.from_mjcf(ROBOTS_DIR / "usm13.xml")
    world = World.from_mjcf(SCENE)
    world.colliders(robot)  # queried with Eely (modules 0..8) first
    task = CollisionAvoidance(world, "module_12")  # usm13's last module: accepted
    assert np.isfinite(task.rows(usm13.state(usm13.neutral())).info["distance"])
    with pytest.raises(ModelError, match="unknown robot geometry 'module_12'; valid: cap_e"):
        task.rows(robot.state(robot.neutral()))  # Eely has no module_12: its names listed
    assert CollisionAvoidance(world, "module_12", robot=usm13).geometry == "module_12"
    with pytest.raises(ModelError, match="unknown robot geometry 'module_12'.*module_8$"):
        CollisionAvoidance(world, "module_12", robot=robot)
    with pytest.raises(ModelError, match="unknown robot geometry 'module_99'"):
        VelocityDamper(world, ["cap_e", "module_99"], robot=usm13)
    assert VelocityDamper(world, ["cap_e", "module_3"], robot=robot).geometries == (
        "cap_e", "module_3")


def test_a_refused_reset_leaves_the_simulator_as_it_was(robot, rng):
    sim = Simulator(robot)
    q = robot.random_configuration(rng)
    sim.reset(q, np.full(robot.nv, 0.1))
    sim.step(0.01, np.full(robot.n_thrusters, 5.0))
    before = (sim.time, sim.data.qpos.copy(), sim.data.qvel.copy(), sim.thrust.copy())
    bad = np.zeros(robot.nv)
    bad[3] = np.nan
    with pytest.raises(StateError, match="velocity"):
        sim.reset(robot.neutral(), bad)
    after = (sim.time, sim.data.qpos, sim.data.qvel, sim.thrust)
    for a, b in zip(before, after, strict=True):
        np.testing.assert_array_equal(a, b)
