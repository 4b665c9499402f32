"""A scenario bundle carries every file a run reads: written into another folder after
the originals are gone, the scenario loads and MuJoCo compiles the same model as from
the originals (relative and absolute includes, a mesh found through the compiler's
meshdir)."""

from __future__ import annotations

import shutil

import mujoco
import numpy as np

from usm_qp.bench import bundle_scenario
from usm_qp.paths import DEFAULT_ROBOT, TASKS_DIR
from usm_qp.scenarios import load_scenario

ROCK = """v 0 0 0
v 0.6 0 0
v 0 0.6 0
v 0 0 0.6
f 1 3 2
f 1 2 4
f 1 4 3
f 2 3 4
"""


def _sources(root):
    """A scenario in case/, its robot in robots/ (included by absolute path from the
    scene), its scene in scenes/ with a mesh obstacle in meshes/ (via meshdir)."""
    for folder in ("case", "robots", "scenes", "meshes"):
        (root / folder).mkdir(parents=True)
    robot = root / "robots" / "my_usm.xml"
    shutil.copy(DEFAULT_ROBOT, robot)
    (root / "meshes" / "rock.obj").write_text(ROCK)
    (root / "scenes" / "field.xml").write_text(f"""<mujoco model="field">
  <compiler meshdir="../meshes"/>
  <include file="{robot}"/>
  <asset><mesh name="rock" file="rock.obj"/></asset>
  <worldbody>
    <body name="obstacle_rock" pos="5 0.5 0">
      <geom name="obstacle_rock_0" type="mesh" mesh="rock" contype="0" conaffinity="1"/>
    </body>
  </worldbody>
</mujoco>
""")
    text = (TASKS_DIR / "ca_single_tb.toml").read_text()
    text = text.replace('name = "ca_single_tb"', 'name = "rock"\nrobot = "../robots/my_usm.xml"')
    text = text.replace("../robots/scenes/single_cylinder.xml", "../scenes/field.xml")
    (root / "case" / "rock.toml").write_text(text)
    return root / "case" / "rock.toml"


def _compiled(path) -> dict:
    m = mujoco.MjModel.from_xml_path(str(path))
    return {"nbody": m.nbody, "nmesh": m.nmesh, "geom_pos": m.geom_pos.copy(),
            "mesh_vert": m.mesh_vert.copy(), "body_mass": m.body_mass.copy()}


def test_bundle_rebuilds_the_files_in_another_folder(tmp_path):
    source = tmp_path / "client"
    scenario = load_scenario(_sources(source))
    before = _compiled(scenario.scene_path)
    bundle = bundle_scenario(scenario)
    names = sorted(name for name, _, _ in bundle.files)
    assert names == ["case/rock.toml", "meshes/rock.obj", "robots/my_usm.xml",
                     "scenes/field.xml"]
    shutil.rmtree(source)  # only the bundle is left
    worker = tmp_path / "worker"
    entry = bundle.materialize(worker)
    rebuilt = load_scenario(entry, sets=bundle.path_sets)
    assert rebuilt.name == "rock"
    assert rebuilt.scene_path.is_relative_to(worker.resolve())
    assert rebuilt.robot_path.is_relative_to(worker.resolve())
    assert str(source) not in rebuilt.scene_path.read_text()  # the absolute include moved
    after = _compiled(rebuilt.scene_path)
    assert before["nbody"] == after["nbody"] and before["nmesh"] == after["nmesh"] == 1
    for key in ("geom_pos", "mesh_vert", "body_mass"):
        np.testing.assert_array_equal(before[key], after[key])


def test_shipped_scenarios_rebuild_elsewhere_as_the_same_models(tmp_path):
    names = ("ca_course", "ca_arbitrary", "ca_single_tb", "station_keeping")
    for k, name in enumerate(names):
        scenario = load_scenario(TASKS_DIR / f"{name}.toml")
        bundle = bundle_scenario(scenario)
        assert bundle.entry == f"tasks/{name}.toml"  # the package layout is kept
        assert not any(templated for _, _, templated in bundle.files)  # relative paths only
        rebuilt = load_scenario(bundle.materialize(tmp_path / str(k)), sets=bundle.path_sets)
        model = rebuilt.scene_path or rebuilt.robot_path
        assert model.is_relative_to((tmp_path / str(k)).resolve())
        before, after = _compiled(scenario.scene_path or scenario.robot_path), _compiled(model)
        assert before["nbody"] == after["nbody"]
        for key in ("geom_pos", "body_mass"):
            np.testing.assert_array_equal(before[key], after[key])
