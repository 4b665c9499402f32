"""Results folders: the resolved scenario loads back equal, the time series reads back
exactly (npz and CSV), the model copy compiles to the simulated model wherever the
folder goes, a rerun reproduces the run, and bad folders are refused naming the file."""

from __future__ import annotations

import csv
import json
import shutil
import tomllib

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import usm_qp
from usm_qp.errors import ResultsError
from usm_qp.paths import DEFAULT_ROBOT, TASKS_DIR
from usm_qp.scenarios import (
    load_results,
    load_scenario,
    rerun_scenario,
    run_scenario,
    write_outputs,
)
from usm_qp.scenarios.catalog import shipped_scenarios
from usm_qp.scenarios.columns import BASE_POSE, BASE_TWIST, PER_RUN, read_csv
from usm_qp.scenarios.results import scenario_toml
from usm_qp.scenarios.toml_writer import toml_text
from usm_qp.simulation.scene_model import simulation_model

TIMING = {"realtime_factor", "controller_time_us", "peak_rss_mb", "provenance"}


def _dump(scenario) -> dict:
    data = scenario.model_dump(exclude={"source", "robot"})
    data["avoidance"].pop("scene")
    return data


@pytest.mark.parametrize("shipped", shipped_scenarios(), ids=lambda s: s.name)
def test_resolved_scenario_loads_back_equal(shipped, tmp_path):
    sets = ["duration_s=0.5", "control.reuse_tol_rad=0.01", "initial.position=[1, 2, -3]",
            'description="with \\"quotes\\", a back\\\\slash and \\u00e9"']
    scenario = load_scenario(shipped.path, sets=sets)
    scene = str(scenario.scene_path) if scenario.scene_path else None
    path = tmp_path / "scenario.toml"
    path.write_text(scenario_toml(scenario, str(scenario.robot_path), scene))
    loaded = load_scenario(path)
    assert _dump(loaded) == _dump(scenario)
    assert loaded.robot_path == scenario.robot_path and loaded.scene_path == scenario.scene_path
    assert loaded.duration_s == 0.5 and loaded.description.endswith("slash and \u00e9")
    assert loaded.model_dump(exclude={"source"}) == loaded.replace().model_dump(
        exclude={"source"})  # every default is written: nothing left to fill in


TOML_TEXT = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=30)
TOML_VALUE = st.recursive(
    st.booleans() | st.integers(-2**63, 2**63 - 1) | TOML_TEXT
    | st.floats(allow_nan=False, allow_infinity=False),
    lambda inner: st.lists(inner, max_size=4), max_leaves=12)
TOML_TABLE = st.recursive(st.dictionaries(TOML_TEXT, TOML_VALUE, max_size=4),
                          lambda inner: st.dictionaries(TOML_TEXT, inner, max_size=3),
                          max_leaves=8)


@settings(max_examples=300, derandomize=True, deadline=None)
@given(TOML_TABLE)
def test_toml_writer_round_trips_through_tomllib(table):
    """Any keys, control characters, quotes, backslashes, non-BMP characters, extreme
    floats and nested lists read back as written."""
    assert tomllib.loads(toml_text(table, "a comment\nover two lines")) == table


def test_toml_writer_leaves_none_out_and_refuses_what_toml_cannot_hold():
    assert tomllib.loads(toml_text({"a": None, "b": {"c": None, "d": 1}})) == {"b": {"d": 1}}
    with pytest.raises(ResultsError, match="x.y"):
        toml_text({"x": {"y": float("nan")}})
    with pytest.raises(ResultsError, match="object"):
        toml_text({"z": object()})


def _run(name: str, duration: float = 0.6):
    return run_scenario(load_scenario(TASKS_DIR / f"{name}.toml", sets=[f"duration_s={duration}"]))


@pytest.fixture(scope="module")
def ca_result():
    return _run("ca_single_tb")


@pytest.fixture(scope="module")
def ca_folder(ca_result, tmp_path_factory):
    out = tmp_path_factory.mktemp("results") / "ca"
    write_outputs(ca_result, out, formats=("npz", "csv"), command=["usm-qp", "run", "x y"])
    return out


def test_folder_contents(ca_folder):
    names = {p.name for p in ca_folder.iterdir()}
    assert names == {"scenario.toml", "metrics.json", "timeseries.npz", "timeseries.csv",
                     "model", "trajectory.png", "trajectory_3d.png", "velocities.png",
                     "thrust.png", "distances.png"}
    files = {p.relative_to(ca_folder / "model").as_posix()
             for p in (ca_folder / "model").rglob("*") if p.is_file()}
    assert files == {"eely.xml", "scenes/single_cylinder.xml",
                     "scenes/obstacles/single_cylinder.xml"}
    metrics = json.loads((ca_folder / "metrics.json").read_text())
    assert metrics["provenance"]["command"] == "usm-qp run 'x y'"
    assert metrics["provenance"]["model_file"] == "model/scenes/single_cylinder.xml"


def test_arrays_read_back_exactly_with_names_and_units(ca_result, ca_folder, robot):
    record = load_results(ca_folder)
    logged = {**ca_result.log.arrays(), **ca_result.series}
    assert set(record.arrays) == set(logged)
    for key, value in logged.items():
        assert record.arrays[key].dtype == np.asarray(value).dtype, key
        np.testing.assert_array_equal(record.arrays[key], value, err_msg=key)
    columns = record.columns
    assert columns["q"] == BASE_POSE + [(j, "rad") for j in robot.joint_names]
    assert columns["zeta"] == BASE_TWIST + [(j, "rad/s") for j in robot.joint_names]
    assert [n for n, _ in columns["thrust"]] == robot.thruster_names
    assert columns["position_cap_e"] == [("x", "m"), ("y", "m"), ("z", "m")]
    for key, value in logged.items():  # a name for every column
        width = np.size(value) if key in PER_RUN else (np.shape(value) + (1,))[1]
        assert len(columns[key]) == width, key


def test_csv_columns_equal_the_npz_columns(ca_folder):
    record = load_results(ca_folder)
    with open(ca_folder / "timeseries.csv", newline="") as f:  # read independently
        table = list(csv.reader(f))
    titles, body = table[0], np.array(table[1:], dtype=float)
    assert len(body) == len(record.arrays["t"])
    column = 0
    for key, value in record.arrays.items():
        if key in PER_RUN:
            continue
        block = np.asarray(value, dtype=float).reshape(len(body), -1)
        for j, (name, unit) in enumerate(record.columns[key]):
            assert titles[column].split(" [")[0] in (key, f"{key}.{name}")
            assert titles[column].endswith(f"[{unit}]") if unit else "[" not in titles[column]
            np.testing.assert_array_equal(body[:, column], block[:, j], err_msg=titles[column])
            column += 1
    assert column == len(titles)
    back = read_csv(ca_folder / "timeseries.csv", record.columns, record.arrays)
    for key, value in back.items():
        np.testing.assert_array_equal(value, record.arrays[key], err_msg=key)
        assert value.dtype == record.arrays[key].dtype


def _numbers(model: mujoco.MjModel) -> dict:
    return {"nq": model.nq, "nu": model.nu, "geom_pos": model.geom_pos,
            "geom_size": model.geom_size, "body_mass": model.body_mass,
            "jnt_range": model.jnt_range, "actuator_ctrlrange": model.actuator_ctrlrange,
            "names": [model.geom(i).name for i in range(model.ngeom)]}


def _same_model(a: mujoco.MjModel, b: mujoco.MjModel) -> None:
    left, right = _numbers(a), _numbers(b)
    for key in left:
        np.testing.assert_array_equal(left[key], right[key], err_msg=key)


def test_a_moved_folder_replays_and_reruns_the_same_run(ca_result, ca_folder, tmp_path):
    moved = tmp_path / "elsewhere" / "run"
    shutil.copytree(ca_folder, moved)
    record = load_results(moved)
    assert record.model_path.is_relative_to(moved)
    scenario = ca_result.scenario
    _same_model(mujoco.MjModel.from_xml_path(str(record.model_path)),
                simulation_model(scenario.robot_path, scenario.scene_path))
    rerun = rerun_scenario(moved)
    assert rerun.robot_path.is_relative_to(moved) and rerun.scene_path.is_relative_to(moved)
    assert _dump(rerun) == _dump(scenario) == _dump(record.scenario)
    again = run_scenario(rerun)
    np.testing.assert_array_equal(again.log.q, record.arrays["q"])
    first = {k: v for k, v in record.metrics.items() if k not in TIMING}
    second = {k: v for k, v in again.metrics.items() if k not in TIMING}
    assert json.dumps(first, sort_keys=True) == json.dumps(second, sort_keys=True)


def test_obstacle_only_scene_gets_a_model_of_robot_plus_scene(tmp_path):
    result = _run("usm7_ca_single", 0.2)
    record = load_results(write_outputs(result, tmp_path / "usm7"))
    assert record.model_path.name == "simulated_model.xml"
    scenario = result.scenario
    _same_model(mujoco.MjModel.from_xml_path(str(record.model_path)),
                simulation_model(scenario.robot_path, scenario.scene_path))
    assert record.columns["q"][7:] == [(j, "rad") for j in
                                       usm_qp.Robot.from_mjcf(scenario.robot_path).joint_names]


def test_absolute_include_and_mesh_survive_a_move(tmp_path):
    """A scene that includes the robot by absolute path and reads a mesh through its
    compiler's meshdir compiles from the folder after the originals are gone."""
    source = tmp_path / "src"
    (source / "meshes").mkdir(parents=True)
    (source / "scenes").mkdir()
    robot = source / "robot.xml"
    shutil.copy(DEFAULT_ROBOT, robot)
    (source / "meshes" / "rock.obj").write_text(
        "v 0 0 0\nv 0.6 0 0\nv 0 0.6 0\nv 0 0 0.6\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    (source / "scenes" / "field.xml").write_text(f"""<mujoco model="field">
  <compiler meshdir="../meshes"/>
  <include file="{robot}"/>
  <asset><mesh name="rock" file="rock.obj"/></asset>
  <worldbody><body name="obstacle_rock" pos="5 0.5 0">
    <geom name="obstacle_rock_0" type="mesh" mesh="rock" contype="0" conaffinity="1"/>
  </body></worldbody>
</mujoco>
""")
    scenario = load_scenario(TASKS_DIR / "ca_single_tb.toml", sets=[
        f'robot="{robot}"', f'avoidance.scene="{source / "scenes" / "field.xml"}"',
        "duration_s=0.1"])
    expected = _numbers(simulation_model(scenario.robot_path, scenario.scene_path))
    out = write_outputs(run_scenario(scenario), tmp_path / "out")
    shutil.rmtree(source)
    moved = tmp_path / "moved"
    out.rename(moved)
    record = load_results(moved)
    assert str(source) not in record.model_path.read_text()
    model = mujoco.MjModel.from_xml_path(str(record.model_path))
    assert model.nmesh == 1
    for key, value in _numbers(model).items():
        np.testing.assert_array_equal(value, expected[key], err_msg=key)


def _broken(folder, tmp_path, name: str, damage) -> str:
    copy = tmp_path / name
    shutil.copytree(folder, copy)
    damage(copy)
    with pytest.raises(ResultsError) as caught:
        load_results(copy)
    return str(caught.value)


def _truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _version(folder, version):
    metrics = json.loads((folder / "metrics.json").read_text())
    metrics["provenance"]["usm_qp_version"] = version
    (folder / "metrics.json").write_text(json.dumps(metrics))


@pytest.mark.parametrize(("case", "damage", "named"), [
    ("no_metrics", lambda f: (f / "metrics.json").unlink(), "metrics.json"),
    ("bad_json", lambda f: (f / "metrics.json").write_text("{not json"), "metrics.json"),
    ("other_version", lambda f: _version(f, "0.0.1"), "usm-qp 0.0.1"),
    ("no_provenance", lambda f: (f / "metrics.json").write_text("{}"), "provenance"),
    ("truncated_npz", lambda f: _truncate(f / "timeseries.npz"), "timeseries.npz"),
    ("garbage_npz", lambda f: (f / "timeseries.npz").write_bytes(b"PK\x03\x04junk"),
     "timeseries.npz"),
    ("no_npz", lambda f: (f / "timeseries.npz").unlink(), "timeseries.npz"),
    ("no_scenario", lambda f: (f / "scenario.toml").unlink(), "scenario.toml"),
    ("bad_scenario", lambda f: (f / "scenario.toml").write_text("duration_s = 'x'"),
     "scenario.toml"),
    ("no_model", lambda f: shutil.rmtree(f / "model"), "model"),
])
def test_bad_folders_are_refused_naming_the_file(ca_folder, tmp_path, case, damage, named):
    assert named in _broken(ca_folder, tmp_path, case, damage)


def test_npz_without_q_is_refused(ca_folder, tmp_path):
    def drop_q(folder):
        with np.load(folder / "timeseries.npz") as npz:
            kept = {k: npz[k] for k in npz.files if k != "q"}
        np.savez(folder / "timeseries.npz", **kept)
    assert "'q'" in _broken(ca_folder, tmp_path, "no_q", drop_q)


def test_missing_folder_and_bad_arguments(ca_result, tmp_path):
    with pytest.raises(ResultsError, match="no such results folder"):
        load_results(tmp_path / "nowhere")
    with pytest.raises(ResultsError, match="no such results folder"):
        rerun_scenario(tmp_path / "nowhere")
    out = tmp_path / "out"
    for kwargs, message in (({"formats": ("npz", "xls")}, "formats"),
                            ({"formats": "csv"}, "formats"),
                            ({"extra_files": {"../video.mp4": __file__}}, "plain file name"),
                            ({"extra_files": {"video.mp4": tmp_path / "none.mp4"}},
                             "none.mp4"),
                            ({"command": 7}, "command")):
        with pytest.raises(ResultsError, match=message):
            write_outputs(ca_result, out, **kwargs)
    with pytest.raises(ResultsError, match="ScenarioResult"):
        write_outputs("result", out)
    with pytest.raises(ResultsError, match="load_results"):
        load_results(None)
    (tmp_path / "file").write_text("keep me")
    with pytest.raises(ResultsError, match="not a folder"):
        write_outputs(ca_result, tmp_path / "file")
    assert (tmp_path / "file").read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]  # nothing half-written
