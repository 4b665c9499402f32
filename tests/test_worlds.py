"""Seeded cluttered worlds: reproducible, obstacle-only (any robot is attached to them),
loadable by MuJoCo and Coal, and passable (every two obstacles at least the promised gap
apart, start and goal clear)."""

from __future__ import annotations

import itertools

import coal
import mujoco
import numpy as np
import pytest

from usm_qp import DEFAULT_ROBOT, Robot
from usm_qp.collision import World
from usm_qp.paths import ROBOTS_DIR
from usm_qp.scenarios.guided import obstacle_containing
from usm_qp.scenarios.worlds import FieldParams, obstacle_field, write_field
from usm_qp.simulation.scene_model import SCENE_PREFIX, simulation_model


def _coal(geom):
    return coal.Transform3s(geom.placement.rotation, geom.placement.translation)


@pytest.mark.parametrize("seed", range(6))
def test_world_is_reproducible_loadable_and_passable(tmp_path, seed):
    params = FieldParams()
    assert obstacle_field(seed) == obstacle_field(seed) != obstacle_field(seed + 100)
    path = write_field(tmp_path / "w.xml", seed)
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nu == model.njnt == 0 and "include" not in path.read_text()  # no robot
    for robot_file, nu in ((DEFAULT_ROBOT, 15), (ROBOTS_DIR / "usm7.xml", 12)):
        both = simulation_model(Robot.from_mjcf(robot_file), path)
        assert both.nu == nu and both.ngeom == model.ngeom + {15: 9, 12: 7}[nu]
        assert sum(both.geom(i).name.startswith(SCENE_PREFIX) for i in range(both.ngeom)) \
            == model.ngeom
    world = World.from_mjcf(path)
    assert 1 <= len(world.obstacles) <= params.n_obstacles
    request = coal.DistanceRequest()
    for a, b in itertools.combinations(world.obstacles, 2):
        result = coal.DistanceResult()
        d = coal.distance(a.geoms[0].shape, _coal(a.geoms[0]), b.geoms[0].shape,
                          _coal(b.geoms[0]), request, result)
        assert d >= params.gap - 1e-6, (a.name, b.name, d)
    start, goal = np.zeros(3), np.array([params.length, 0.0, 0.0])
    for point in (start, goal):
        assert obstacle_containing(world, point, margin=params.clear - params.size_max
                                   * np.sqrt(2) - 1e-6) is None
