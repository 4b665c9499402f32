"""The model a run simulates: a scene that includes the scenario's robot (checked to be that
robot), or an obstacle-only scene attached to any robot."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from usm_qp import DEFAULT_ROBOT, ModelError, Robot
from usm_qp.paths import ROBOTS_DIR, SCENES_DIR
from usm_qp.simulation import Simulator
from usm_qp.simulation.scene_model import SCENE_PREFIX, simulation_model

SCENES = ["single_cylinder", "arbitrary", "course"]


def _arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    return {k: getattr(model, k) for k in dir(model) if not k.startswith(("_", "name", "text"))
            and isinstance(getattr(model, k), np.ndarray)}


@pytest.fixture(scope="module")
def usm7():
    return Robot.from_mjcf(ROBOTS_DIR / "usm7.xml")


@pytest.mark.parametrize("scene", SCENES)
def test_obstacle_only_scene_composes_into_the_included_scene(robot, scene):
    """The Eely attached to obstacles/NAME.xml is, array for array, the model of NAME.xml
    (which includes the Eely and the same obstacles): the same physics either way."""
    composed = simulation_model(robot, SCENES_DIR / "obstacles" / f"{scene}.xml")
    included = simulation_model(robot, SCENES_DIR / f"{scene}.xml")
    a, b = _arrays(composed), _arrays(included)
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    obstacles = [composed.geom(i).name for i in range(composed.ngeom)
                 if composed.geom(i).name.startswith(SCENE_PREFIX)]
    assert obstacles and all(n.startswith(f"{SCENE_PREFIX}obstacle_") for n in obstacles)


def test_composition_keeps_each_files_own_conventions(tmp_path, usm7):
    """A scene written in degrees with its own options: its obstacles land where MuJoCo
    puts them when the scene is compiled alone, and the robot keeps its own options."""
    scene = tmp_path / "degrees.xml"
    scene.write_text("""<mujoco model="deg">
  <compiler angle="degree"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 -1"/>
  <worldbody>
    <geom name="obstacle_slab" type="box" size="1 2 0.1" pos="3 0 -2" euler="0 30 45"
          contype="0" conaffinity="1"/>
    <body name="obstacle_post" pos="6 1 0" euler="90 0 0">
      <geom name="obstacle_post_0" type="cylinder" size="0.3 2" contype="0" conaffinity="1"/>
    </body>
  </worldbody>
</mujoco>""")
    composed = simulation_model(usm7, scene)
    alone = mujoco.MjModel.from_xml_path(str(scene))
    robot_alone = mujoco.MjModel.from_xml_path(str(usm7.path))
    assert composed.nu == robot_alone.nu == 12 and composed.nq == usm7.nq
    assert composed.opt.integrator == robot_alone.opt.integrator
    np.testing.assert_array_equal(composed.opt.gravity, robot_alone.opt.gravity)
    d, da = mujoco.MjData(composed), mujoco.MjData(alone)
    mujoco.mj_kinematics(composed, d)
    mujoco.mj_kinematics(alone, da)
    for name in ("obstacle_slab", "obstacle_post_0"):
        g, ga = composed.geom(SCENE_PREFIX + name).id, alone.geom(name).id
        np.testing.assert_allclose(d.geom_xpos[g], da.geom_xpos[ga], atol=1e-12)
        np.testing.assert_allclose(d.geom_xmat[g], da.geom_xmat[ga], atol=1e-12)


def _modified_eely(tmp_path, old: str, new: str):
    robot_file = tmp_path / "eely_copy.xml"
    robot_file.write_text(DEFAULT_ROBOT.read_text().replace(old, new, 1))
    scene = tmp_path / "scene.xml"
    scene.write_text((SCENES_DIR / "single_cylinder.xml").read_text()
                     .replace("../eely.xml", str(robot_file))
                     .replace("obstacles/", str(SCENES_DIR / "obstacles") + "/"))
    return scene


@pytest.mark.parametrize("old, new, match", [
    ('size="0.085 0.052"', 'size="0.085 0.06"', "geom 'module_5' size"),
    ('ctrlrange="-40 40"', 'ctrlrange="-40 41"', "actuator #0 'thruster_1' ctrlrange"),
    ('<joint name="joint_5" class="servo" axis="0 0 1"/>',
     '<joint name="joint_5" class="servo" axis="0 1 0"/>', "joint 'joint_5' axis"),
    ('mass="10.0548"', 'mass="11"', "body 'module_4' mass"),
    ('<site name="thruster_3" class="thruster" pos="-0.085 -0.1 0"',
     '<site name="thruster_3" class="thruster" pos="-0.085 -0.2 0"', "site 'thruster_3' pos"),
])
def test_a_scene_with_another_robot_is_refused_before_the_run(tmp_path, robot, old, new, match):
    """Same names, other geometry: one line naming the element, from the Simulator."""
    scene = _modified_eely(tmp_path, old, new)
    with pytest.raises(ModelError, match=match) as info:
        Simulator(robot, model_path=scene)
    assert "\n" not in str(info.value) and "its robot is not the scenario's robot" in str(
        info.value)


def test_an_eely_scene_is_refused_for_the_second_robot(usm7):
    with pytest.raises(ModelError, match="single_cylinder.xml: its robot is not the scenario's "
                                         "robot usm7.xml"):
        Simulator(usm7, model_path=SCENES_DIR / "single_cylinder.xml")


def test_a_scene_with_a_second_robot_is_refused(tmp_path, robot):
    scene = tmp_path / "two.xml"
    scene.write_text(f"""<mujoco><include file="{DEFAULT_ROBOT}"/><worldbody>
  <body name="intruder" pos="5 0 0"><freejoint/><geom type="sphere" size="0.2"/></body>
</worldbody></mujoco>""")
    with pytest.raises(ModelError, match="the scene holds body 'intruder'"):
        simulation_model(robot, scene)


def test_shipped_scenes_and_missing_files(robot, usm7, tmp_path):
    for scene in SCENES:
        simulation_model(robot, SCENES_DIR / f"{scene}.xml")  # the Eely's own: accepted
        assert simulation_model(usm7, SCENES_DIR / "obstacles" / f"{scene}.xml").nu == 12
    with pytest.raises(ModelError, match="nope.xml: scene file not found"):
        simulation_model(robot, tmp_path / "nope.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><geom type='box'/></worldbody>")
    with pytest.raises(ModelError, match="bad.xml: MuJoCo cannot compile this scene"):
        simulation_model(robot, bad)


def test_the_cli_refuses_the_mismatch_before_simulating(tmp_path, capsys):
    """usm-qp run with usm7 as the robot and a scene that includes the Eely: exit 2, one
    line naming both files, no result folder."""
    from usm_qp.cli import main

    scenario = tmp_path / "mismatch.toml"
    scenario.write_text((ROBOTS_DIR.parent / "tasks" / "usm7_ca_single.toml").read_text()
                        .replace("../robots/usm7.xml", str(ROBOTS_DIR / "usm7.xml"))
                        .replace("../robots/scenes/obstacles/single_cylinder.xml",
                                 str(SCENES_DIR / "single_cylinder.xml")))
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "single_cylinder.xml: its robot is not the scenario's robot usm7.xml" in err
    assert not out.exists()
