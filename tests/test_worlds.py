"""Seeded cluttered worlds: reproducible, loadable by MuJoCo and Coal, and passable
(every two obstacles at least the promised gap apart, start and goal clear)."""

from __future__ import annotations

import itertools

import coal
import mujoco
import numpy as np
import pytest

from usm_qp.collision import World
from usm_qp.scenarios.guided import obstacle_containing
from usm_qp.scenarios.worlds import FieldParams, obstacle_field, write_field


def _coal(geom):
    return coal.Transform3s(geom.placement.rotation, geom.placement.translation)


@pytest.mark.parametrize("seed", range(6))
def test_world_is_reproducible_loadable_and_passable(tmp_path, seed):
    params = FieldParams()
    assert obstacle_field(seed) == obstacle_field(seed) != obstacle_field(seed + 100)
    path = write_field(tmp_path / "w.xml", seed)
    model = mujoco.MjModel.from_xml_path(str(path))  # robot included
    assert model.nu == 15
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
