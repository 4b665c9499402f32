"""What the entry-point checks do besides refusing (tests/test_*api_errors.py refuse): a
current table in any order, geometry names checked as early as the world allows, and a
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


def test_a_geometry_is_checked_at_construction_once_the_world_knows_the_robot(robot):
    fresh = World.from_mjcf(SCENE)  # knows no robot yet: checked at the first query
    task = CollisionAvoidance(fresh, "fin")
    with pytest.raises(ModelError, match="unknown robot geometry 'fin'; valid: cap_e"):
        task.rows(robot.state(robot.neutral()))
    known = World.from_mjcf(SCENE)
    known.colliders(robot)  # what a controller does before building its tasks
    with pytest.raises(ModelError, match="unknown robot geometry 'fin'"):
        CollisionAvoidance(known, "fin")
    with pytest.raises(ModelError, match="unknown robot geometry 'module_99'"):
        VelocityDamper(known, ["cap_e", "module_99"])
    assert VelocityDamper(known, ["cap_e", "module_3"]).geometries == ("cap_e", "module_3")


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
