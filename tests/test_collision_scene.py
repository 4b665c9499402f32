"""Scene files: the shipped obstacle scenes, their MuJoCo loading, and bad input."""

from __future__ import annotations

import itertools
from pathlib import Path

import mujoco
import numpy as np
import pytest

from usm_qp import ModelError
from usm_qp.collision import World, load_obstacles
from usm_qp.errors import StateError
from usm_qp.paths import SCENES_DIR


def write(tmp_path, body: str, asset: str = "") -> str:
    path = tmp_path / "scene.xml"
    path.write_text(f"<mujoco><asset>{asset}</asset><worldbody>{body}</worldbody></mujoco>")
    return path


@pytest.mark.parametrize("scene, obstacles, geoms", [
    ("single_cylinder", 1, 1), ("arbitrary", 1, 3), ("course", 8, 8),
])
def test_shipped_scenes(scene, obstacles, geoms):
    world = World.from_mjcf(SCENES_DIR / f"{scene}.xml")
    assert len(world.obstacles) == obstacles
    assert sum(len(o.geoms) for o in world.obstacles) == geoms
    assert all(o.name.startswith("obstacle_") for o in world.obstacles)


def test_course_matches_the_thesis_description():
    """5 vertical + 3 horizontal cylinders of 1 m diameter (thesis 5.4.2)."""
    geoms = [o.geoms[0] for o in load_obstacles(SCENES_DIR / "course.xml")]
    assert all(g.kind == "cylinder" and g.shape.radius == 0.5 for g in geoms)
    axis_z = [abs(g.placement.rotation[2, 2]) for g in geoms]
    vertical = [g for g, a in zip(geoms, axis_z, strict=True) if a > 0.99]
    horizontal = [g for g, a in zip(geoms, axis_z, strict=True) if a < 0.01]
    assert (len(vertical), len(horizontal)) == (5, 3)
    xy = np.array([g.placement.translation[:2] for g in vertical])
    centre = xy[0]
    gaps = np.linalg.norm(xy[1:] - centre, axis=1) - 1.0  # surface to surface
    assert np.all((gaps > 0.17) & (gaps <= 1.0))  # the robot (0.17 m) fits, within 1 m
    heights = [g.placement.translation[2] for g in horizontal]
    assert max(heights) - min(heights) <= 2.0 and len(set(heights)) == 3
    for a, b in itertools.combinations(vertical, 2):
        assert np.linalg.norm(a.placement.translation - b.placement.translation) > 1.0


@pytest.mark.parametrize("scene", ["single_cylinder", "arbitrary", "course"])
def test_mujoco_loads_robot_and_scene_together(scene):
    model = mujoco.MjModel.from_xml_path(str(SCENES_DIR / f"{scene}.xml"))
    assert model.nu == 15  # the robot's 7 thrusters + 8 servos came along
    names = [model.geom(i).name for i in range(model.ngeom)]
    for i, name in enumerate(names):
        if name.startswith("module_"):
            assert (model.geom_contype[i], model.geom_conaffinity[i]) == (1, 0)
        else:
            assert name.startswith("obstacle_")
            assert (model.geom_contype[i], model.geom_conaffinity[i]) == (0, 1)
            assert model.geom_group[i] == 2


@pytest.mark.parametrize("geom, kind", [
    ('<geom name="obstacle_floor" type="plane" size="5 5 0.1"/>', "plane"),
    ('<body name="obstacle_ground"><geom name="g" type="hfield" hfield="h"/></body>', "hfield"),
])
def test_unsupported_geom_type_names_geom_and_file(tmp_path, geom, kind):
    asset = '<hfield name="h" nrow="2" ncol="2" size="1 1 0.1 0.1"/>'
    path = write(tmp_path, geom, asset)
    with pytest.raises(ModelError, match=rf"scene\.xml.*'(obstacle_floor|g)'.*'{kind}'"):
        World.from_mjcf(path)


def test_scene_without_obstacles(tmp_path):
    path = write(tmp_path, '<body name="rock"><geom type="sphere" size="1"/></body>')
    with pytest.raises(ModelError, match=r"scene\.xml: no obstacles"):
        World.from_mjcf(path)


def test_missing_and_malformed_scene(tmp_path):
    with pytest.raises(ModelError, match="not found"):
        World.from_mjcf(tmp_path / "nope.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ModelError, match="bad.xml: MuJoCo cannot compile"):
        World.from_mjcf(bad)


def test_moving_obstacle_is_refused(tmp_path):
    path = write(tmp_path, '<body name="obstacle_fish"><freejoint/>'
                           '<geom type="sphere" size="0.3"/></body>')
    with pytest.raises(ModelError, match="'obstacle_fish' moves"):
        World.from_mjcf(path)


def test_unknown_robot_geometry_lists_valid_names(robot):
    world = World.from_mjcf(SCENES_DIR / "single_cylinder.xml")
    with pytest.raises(ModelError, match="unknown robot geometry 'cap_x'.*cap_e.*module_8"):
        world.distance(robot.state(robot.neutral()), "cap_x")


@pytest.mark.parametrize("influence", [0.0, -1.0, float("nan"), "far", None])
def test_bad_influence_distance_is_refused(robot, influence):
    world = World.from_mjcf(SCENES_DIR / "single_cylinder.xml")
    with pytest.raises(ModelError, match="influence distance must be"):
        world.distances(robot.state(robot.neutral()), influence=influence)


def test_bad_calls_raise_the_projects_errors_naming_the_argument(robot):
    """Every public World call: a UsmQpError subclass whose message names the call and
    the argument (StateError for per-call data, ModelError for the model)."""
    world = World.from_mjcf(SCENES_DIR / "single_cylinder.xml")
    state = robot.state(robot.neutral())
    cases = [
        (StateError, "World.distance: state must be a KinematicState",
         lambda: world.distance(robot.neutral(), "cap_e")),
        (StateError, "World.distances: state must be a KinematicState",
         lambda: world.distances(None)),
        (ModelError, "names must be a list of robot geometries",
         lambda: world.distances(state, "cap_e")),
        (ModelError, "World.colliders: robot must be a usm_qp.Robot",
         lambda: world.colliders("eely")),
        (StateError, "collider_idx must be indices below 12",
         lambda: world.jacobian_rows(state, [12], np.zeros((1, 3)), np.zeros((1, 3)))),
        (StateError, "jacobian_rows: points must be 1 x 3",
         lambda: world.jacobian_rows(state, [0], np.zeros((2, 3)), np.zeros((1, 3)))),
        (StateError, "jacobian_rows: normals contains NaN",
         lambda: world.jacobian_rows(state, [0], np.zeros((1, 3)), np.full((1, 3), np.nan))),
        (StateError, "point_distance: point must have 3 numbers",
         lambda: world.point_distance([1.0, 2.0])),
        (StateError, "distance_jacobian: result must be a Distance",
         lambda: world.distance_jacobian(state, 0.5)),
        (ModelError, "World: tolerance must be > 0",
         lambda: World(world.obstacles, tolerance=0.0)),
        (ModelError, "World: tolerance must be a number",
         lambda: World(world.obstacles, tolerance="tight")),
        (ModelError, "World: obstacles must be a list of Obstacle",
         lambda: World(["obstacle_cylinder"])),
    ]
    for error, match, call in cases:
        with pytest.raises(error, match=match):
            call()


def test_benchmark_runs_headless(capsys):
    """benchmarks/collision.py, in a few calls (the numbers are in docs/collision.md)."""
    import importlib.util

    PROJECT_ROOT = Path(__file__).resolve().parents[1]

    spec = importlib.util.spec_from_file_location(
        "collision_benchmark", PROJECT_ROOT / "benchmarks" / "collision.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(["--repeat", "3", "--configurations", "2"])
    assert "median" in capsys.readouterr().out
