"""Results folders: what a run writes, and reading one back (docs/results.md).

:func:`write_outputs` writes, atomically (:func:`~usm_qp.scenarios.folders.replacing_folder`):

* ``scenario.toml``: the resolved scenario (every default filled in, every override
  applied), its ``robot`` and ``[avoidance] scene`` pointing at the copies in ``model/``;
* ``model/``: the robot and scene MJCF files and what they include, so the folder
  replays and reruns anywhere (``metrics.json``'s ``provenance.model_file`` is the file
  MuJoCo loads as robot + scene);
* ``metrics.json``: the run's metrics and its ``provenance`` (:mod:`usm_qp.scenarios.provenance`);
* ``timeseries.npz``: every logged array exactly as logged, plus ``columns``, the names
  and units of every column as JSON (:mod:`usm_qp.scenarios.columns`); with
  ``formats=("npz", "csv")`` also ``timeseries.csv``;
* the PNG figures, and the ``extra_files`` handed over (the video of the run).

:func:`load_results` reads a folder back as a :class:`RunRecord`;
:func:`rerun_scenario` is the scenario that reproduces it.
"""

from __future__ import annotations

import json
import os
import shutil
import zipfile
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

import usm_qp
from usm_qp.errors import ConfigError, ModelError, ResultsError
from usm_qp.scenarios.columns import Column, timeseries_columns, write_csv
from usm_qp.scenarios.config import Scenario
from usm_qp.scenarios.folders import file_mode, replacing_folder
from usm_qp.scenarios.loading import load_scenario
from usm_qp.scenarios.model_files import collect_files, write_files
from usm_qp.scenarios.provenance import provenance
from usm_qp.scenarios.runner import ScenarioResult, load_robot
from usm_qp.scenarios.toml_writer import toml_text

SCENARIO_FILE, METRICS_FILE, NPZ_FILE, CSV_FILE = (
    "scenario.toml", "metrics.json", "timeseries.npz", "timeseries.csv")
MODEL_DIR = "model"
FORMATS = ("npz", "csv")


@dataclass(frozen=True)
class RunRecord:
    """A results folder read back: the resolved scenario, the logged arrays (``t``,
    ``q`` in Pinocchio's convention, ... exactly as logged), their columns' names and
    units, the metrics (with ``provenance``) and the MJCF that MuJoCo loads as the
    simulated robot + scene."""

    folder: Path
    scenario: Scenario
    arrays: dict[str, np.ndarray]
    columns: dict[str, list[Column]]
    metrics: dict
    model_path: Path

    @property
    def provenance(self) -> dict:
        """What produced the run (version, commit, libraries, machine, command line)."""
        return self.metrics["provenance"]


def scenario_toml(scenario: Scenario, robot: str, scene: str | None) -> str:
    """The resolved scenario as TOML (``source`` left out, unset optional keys left out),
    its robot and scene at the paths ``robot`` and ``scene`` (relative to the file)."""
    data = scenario.model_dump(exclude={"source"})
    data["robot"] = robot
    if scene is not None:
        data["avoidance"]["scene"] = scene
    return toml_text(data, f"Resolved scenario of this run, written by usm-qp "
                     f"{usm_qp.__version__}: every default filled in, every override "
                     "applied;\nrobot and scene are the copies in model/; an optional key "
                     "left out is unset.\nRerun: usm-qp run scenario.toml")


def _obstacle_only(scene: Path) -> bool:
    """A scene without joints or actuators is attached to the robot by the simulator
    (:func:`usm_qp.simulation.scene_model.simulation_model`)."""
    model = mujoco.MjModel.from_xml_path(str(scene))
    return model.njnt == 0 and model.nu == 0


def _attach_file(robot: Path, scene: Path) -> Path:
    """An MJCF beside the robot copy: the robot with the obstacle-only scene attached, as
    the simulator composes them (obstacles' names prefixed ``scene/``)."""
    from usm_qp.simulation.scene_model import SCENE_PREFIX

    path = robot.with_name("simulated_model.xml")
    relative = Path(os.path.relpath(scene, robot.parent)).as_posix()
    path.write_text(f"""<mujoco model="{robot.stem} + {scene.stem}">
  <include file="{robot.name}"/>
  <asset><model name="scene" file="{relative}"/></asset>
  <worldbody><frame><attach model="scene" prefix="{SCENE_PREFIX}"/></frame></worldbody>
</mujoco>
""")
    return path


def copy_model(scenario: Scenario, folder: Path) -> tuple[Path, Path | None, Path]:
    """Copy the scenario's robot and scene files (and what they include) into
    ``folder/model``; returns the robot copy, the scene copy and the MJCF of robot + scene."""
    sources = [scenario.robot_path, *([scenario.scene_path] if scenario.scene_path else [])]
    root, files = collect_files(sources)
    model_dir = write_files(files, folder / MODEL_DIR, relative=True)
    robot, *scene = [model_dir / Path(p).resolve().relative_to(root) for p in sources]
    scene = scene[0] if scene else None
    try:
        if scene is None:
            simulated = robot
        elif _obstacle_only(scene):
            simulated = _attach_file(robot, scene)
        else:
            simulated = scene
        mujoco.MjModel.from_xml_path(str(simulated))
    except ValueError as e:  # MuJoCo's XML and compile errors
        raise ResultsError(f"{scenario.robot_path}: the copy of the run's model does not "
                           f"compile ({e}); a file it reads was not found") from e
    return robot, scene, simulated


def _check_arguments(result, formats, extra_files, command) -> tuple[str, ...]:
    if not isinstance(result, ScenarioResult):
        raise ResultsError(f"write_outputs: result must be a ScenarioResult (run_scenario), "
                           f"got {type(result).__name__}")
    if isinstance(formats, str) or not isinstance(formats, list | tuple) or not formats \
            or not all(isinstance(f, str) and f in FORMATS for f in formats):
        raise ResultsError(f"write_outputs: formats must name some of {', '.join(FORMATS)}, "
                           f"got {formats!r}")
    if extra_files is not None and not isinstance(extra_files, dict):
        raise ResultsError(f"write_outputs: extra_files must map file names to paths, got "
                           f"{extra_files!r}")
    for name, path in (extra_files or {}).items():
        if not isinstance(name, str) or Path(name).name != name or name.startswith("."):
            raise ResultsError(f"write_outputs: extra file name {name!r} must be a plain "
                               "file name")
        if not isinstance(path, str | Path) or not Path(path).is_file():
            raise ResultsError(f"{path}: extra file {name!r} not found")
    if command is not None and not isinstance(command, str) and not (
            isinstance(command, list | tuple) and all(isinstance(a, str) for a in command)):
        raise ResultsError(f"write_outputs: command must be a command line (a string or a "
                           f"list of strings), got {command!r}")
    return tuple(formats)


def _write_timeseries(result, tmp: Path, formats: tuple[str, ...]) -> None:
    arrays = {**result.log.arrays(), **result.series}
    columns = result.columns or timeseries_columns(load_robot(result.scenario), arrays)
    np.savez_compressed(tmp / NPZ_FILE, **arrays, columns=np.array(json.dumps(columns)))
    if "csv" in formats:
        write_csv(arrays, columns, tmp / CSV_FILE)


def write_outputs(result, out: str | Path, *, formats=("npz",), extra_files=None,
                  command=None) -> Path:
    """Write a run's results folder ``out`` atomically (see the module docstring).

    ``formats``: the time series' formats (``"npz"`` always; ``"csv"`` adds
    timeseries.csv); ``extra_files``: ``{name: path}`` of files made during the run
    (``{"video.mp4": path}``), moved into the folder; ``command``: the command line to
    record (default ``sys.argv``). Returns ``out``.
    """
    from usm_qp.scenarios.plots import write_plots

    formats = _check_arguments(result, formats, extra_files, command)
    out = _folder(out, "write_outputs")
    with replacing_folder(out) as tmp:
        tmp, scenario = tmp.resolve(), result.scenario
        robot, scene, simulated = copy_model(scenario, tmp)
        (tmp / SCENARIO_FILE).write_text(scenario_toml(
            scenario, robot.relative_to(tmp).as_posix(),
            scene.relative_to(tmp).as_posix() if scene else None))
        _write_timeseries(result, tmp, formats)
        origin = {"scenario": scenario.source or None, "robot": str(scenario.robot_path),
                  "scene": str(scenario.scene_path) if scenario.scene_path else None}
        record = provenance(command) | {"model_file": simulated.relative_to(tmp).as_posix(),
                                        "source_files": origin}
        (tmp / METRICS_FILE).write_text(json.dumps({**result.metrics, "provenance": record},
                                                   indent=2) + "\n")
        write_plots(result.log, tmp, result.series, result.context)
        for name, path in (extra_files or {}).items():
            shutil.move(str(path), tmp / name)
            (tmp / name).chmod(file_mode())  # a temporary file may have come as 0600
    return out


def _folder(folder, what: str) -> Path:
    """``folder`` as a Path; ResultsError naming ``what`` unless it is a path."""
    if not isinstance(folder, str | Path) or not str(folder):
        raise ResultsError(f"{what}: folder must be a results folder's path, got {folder!r}")
    return Path(folder)


def _metrics(folder: Path) -> dict:
    """metrics.json of a results folder of this usm-qp version."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ResultsError(f"{folder}: no such results folder")
    path = folder / METRICS_FILE
    try:
        metrics = json.loads(path.read_text())
    except FileNotFoundError:
        raise ResultsError(f"{path}: missing: {folder} is not a results folder") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ResultsError(f"{path}: unreadable or corrupt ({e})") from e
    written = metrics.get("provenance", {}).get("usm_qp_version") if isinstance(
        metrics, dict) and isinstance(metrics.get("provenance"), dict) else None
    if written is None:
        raise ResultsError(f"{path}: no provenance: not written by usm-qp "
                           f"{usm_qp.__version__}")
    if written != usm_qp.__version__:
        raise ResultsError(f"{folder}: written by usm-qp {written}, this is usm-qp "
                           f"{usm_qp.__version__}; run {folder / SCENARIO_FILE} again with "
                           "this version")
    return metrics


def rerun_scenario(folder: str | Path) -> Scenario:
    """The scenario that reproduces the run in ``folder``: its resolved TOML, robot and
    scene read from the folder's copies (ResultsError for a folder of another version or
    a scenario file that does not load)."""
    folder = _folder(folder, "rerun_scenario")
    _metrics(folder)
    path = folder / SCENARIO_FILE
    if not path.is_file():
        raise ResultsError(f"{path}: missing: the folder has no resolved scenario")
    try:
        return load_scenario(path)
    except (ConfigError, ModelError) as e:
        raise ResultsError(f"results folder {folder}: {e}") from e


def _read_npz(path: Path) -> tuple[dict[str, np.ndarray], dict[str, list[Column]]]:
    if not path.is_file():
        raise ResultsError(f"{path}: missing: the folder has no time series")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {key: npz[key] for key in npz.files}
        columns = {k: [tuple(c) for c in v]
                   for k, v in json.loads(str(arrays.pop("columns"))).items()}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as e:
        raise ResultsError(f"{path}: unreadable or corrupt ({type(e).__name__}: {e})") from e
    for key in ("t", "q"):
        if key not in arrays:
            raise ResultsError(f"{path}: no {key!r} array")
    t, q = arrays["t"], arrays["q"]
    if t.ndim != 1 or q.ndim != 2 or len(q) != len(t) or q.shape[1] != len(columns.get("q", ())):
        raise ResultsError(f"{path}: t {t.shape} and q {q.shape} do not make a time series "
                           f"of {len(columns.get('q', ()))} coordinates")
    return arrays, columns


def load_results(folder: str | Path) -> RunRecord:
    """A results folder written by :func:`write_outputs` as a :class:`RunRecord`;
    ResultsError naming the file for a missing folder, a missing or corrupt file, or a
    folder of another usm-qp version."""
    folder = _folder(folder, "load_results")
    metrics = _metrics(folder)
    scenario = rerun_scenario(folder)
    arrays, columns = _read_npz(folder / NPZ_FILE)
    model = folder / str(metrics["provenance"].get("model_file", ""))
    if not model.is_file():
        raise ResultsError(f"{model}: missing: the model the run simulated")
    return RunRecord(folder, scenario, arrays, columns, metrics, model)
