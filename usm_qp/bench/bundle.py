"""A scenario as content: every file a run reads, carried to wherever the run happens.

A bench job may run on another machine (a Dask worker) that has usm-qp installed but
none of the client's files: not the user's scenario, robot and scene files, and not the
Monte-Carlo worlds that the client wrote to a temporary folder. :func:`bundle_scenario`
reads them all into a :class:`ScenarioBundle`: the scenario TOML, the robot MJCF, the
obstacle scene, and what those MJCF files reference (``<include file>``, mesh, height
field, skin and texture files), with their layout relative to a common folder kept, so
every relative reference resolves on the worker exactly as on the client (the
collection is :mod:`usm_qp.scenarios.model_files`'s).
:meth:`ScenarioBundle.materialize` writes them into the worker's own temporary folder.

References in the MJCF files that are absolute paths (a Monte-Carlo world includes the
robot by its absolute path) are rewritten to a placeholder that
:meth:`~ScenarioBundle.materialize` replaces with the worker's folder; the scenario's
``robot`` and ``[avoidance] scene`` keys are pointed at the bundle's copies by
``path_sets`` (``--set`` style overrides, applied after the job's own).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from usm_qp.errors import ConfigError, ParameterError
from usm_qp.scenarios.config import Scenario
from usm_qp.scenarios.model_files import collect_files, write_files


@dataclass(frozen=True)
class ScenarioBundle:
    """The files of one scenario, relative to a common root: ``entry`` is the TOML.

    ``files`` holds ``(relative path, content, templated)``
    (:func:`~usm_qp.scenarios.model_files.collect_files`); a templated file's placeholder
    becomes the materialisation folder. ``path_sets`` point the scenario's ``robot`` and
    ``[avoidance] scene`` at the bundle's copies.
    """

    entry: str
    files: tuple[tuple[str, bytes, bool], ...]
    path_sets: tuple[str, ...]

    @property
    def size(self) -> int:
        """Total size of the files [bytes]."""
        return sum(len(content) for _, content, _ in self.files)

    def materialize(self, folder: str | Path) -> Path:
        """Write every file under ``folder`` and return the scenario TOML's path there."""
        if not isinstance(folder, str | Path) or not str(folder) or Path(folder).is_file():
            raise ParameterError(f"ScenarioBundle.materialize: folder must be a folder path, "
                                 f"got {folder!r}")
        try:
            root = write_files(self.files, folder)
        except OSError as e:
            raise ParameterError(f"ScenarioBundle.materialize: cannot write the scenario's "
                                 f"files into folder {folder}: {e}") from e
        return root / self.entry


def bundle_scenario(scenario: Scenario) -> ScenarioBundle:
    """Every file a loaded scenario reads, as a :class:`ScenarioBundle`."""
    if not isinstance(scenario, Scenario) or not scenario.source:
        raise ConfigError(f"bundle_scenario: scenario must be a Scenario read from a file "
                          f"(load_scenario(path)), got {scenario!r:.80}")
    source = Path(scenario.source).resolve()
    models = [Path(scenario.robot_path)]
    if scenario.scene_path is not None:
        models.append(Path(scenario.scene_path))
    root, contents = collect_files(models, extra=[source])

    def relative(path: Path) -> str:
        return path.resolve().relative_to(root).as_posix()

    entry = relative(source)
    entry_dir = Path(entry).parent

    def toml_path(path: Path) -> str:
        return json.dumps(Path(os.path.relpath(relative(path), entry_dir)).as_posix())

    path_sets = [f"robot={toml_path(models[0])}"]
    if len(models) > 1:
        path_sets.append(f"avoidance.scene={toml_path(models[1])}")
    return ScenarioBundle(entry, contents, tuple(path_sets))
