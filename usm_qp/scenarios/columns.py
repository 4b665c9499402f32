"""Names and units of every column of a run's time series, and its CSV form.

The arrays of ``timeseries.npz`` are the :class:`~usm_qp.simulation.runner.RunLog`'s
fields and the scenario's extra series, exactly as logged (SI units, Pinocchio's
conventions: the base quaternion is x y z w, zeta = [v_b^b; w_b^b; qdot], thesis eq.
2.4). :func:`timeseries_columns` names each column: the base position and quaternion
components, the joints by ``robot.joint_names``, the thrusters by their sites, the
generalized-force components, the controller's timing parts, the CAP frames' positions
and distances. :func:`write_csv` writes every per-tick array as columns
``array.column [unit]`` of one CSV, each number with 17 significant digits, so the CSV
reads back to the npz's values exactly (:func:`read_csv`).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from usm_qp.control.controllers import TIMING_PARTS
from usm_qp.errors import ResultsError

Column = tuple[str, str]  # (name, unit); unit "" for a count, an index or a flag

BASE_POSE = [("base_x", "m"), ("base_y", "m"), ("base_z", "m"), ("base_qx", ""),
             ("base_qy", ""), ("base_qz", ""), ("base_qw", "")]
BASE_TWIST = [("u", "m/s"), ("v", "m/s"), ("w", "m/s"), ("p", "rad/s"), ("q", "rad/s"),
              ("r", "rad/s")]  # body-frame surge, sway, heave; roll, pitch, yaw rates
WRENCH = [("X", "N"), ("Y", "N"), ("Z", "N"), ("K", "N m"), ("M", "N m"), ("N", "N m")]
XYZ = ("x", "y", "z")
PER_RUN = ("wall_s", "callback_s", "thrust_lower", "thrust_upper")  # one value (per
# thruster) per run

_SERIES_UNITS = {"path_deviation": "m", "segment": "", "distance_whole_body": "m",
                 "self_distance": "m"}


def _series_columns(key: str, value: np.ndarray) -> list[Column]:
    """Columns of one extra series (path deviation, segment, CAP distance / position)."""
    if key.startswith("position_"):
        return [(axis, "m") for axis in XYZ]
    if key.startswith("distance_"):
        return [(key, "m")]
    if key in _SERIES_UNITS:
        return [(key, _SERIES_UNITS[key])]
    width = 1 if value.ndim <= 1 else value.shape[1]
    return [(key if width == 1 else str(i), "") for i in range(width)]


def _width(key: str, value) -> int:
    """Columns of an array: its second axis; a per-run vector's entries are its columns."""
    if np.ndim(value) == 0:
        return 1
    if np.ndim(value) == 1:
        return np.size(value) if key in PER_RUN else 1
    return np.shape(value)[1]


def timeseries_columns(robot, arrays: dict[str, np.ndarray]) -> dict[str, list[Column]]:
    """``{array: [(name, unit), ...]}`` for every array of a run (``robot``: the
    :class:`~usm_qp.kinematics.Robot` it ran; ``arrays``: the log's and the series')."""
    joints, thrusters = list(robot.joint_names), list(robot.thruster_names)
    known = {
        "t": [("t", "s")],
        "q": BASE_POSE + [(j, "rad") for j in joints],
        "zeta": BASE_TWIST + [(j, "rad/s") for j in joints],
        "V_r": BASE_TWIST,
        "tau_c": WRENCH,
        "thrust_cmd": [(n, "N") for n in thrusters],
        "thrust": [(n, "N") for n in thrusters],
        "wrench_error": [("wrench_error", "N, N m")],  # the norm of a wrench residual
        "saturated": [("saturated", "")],
        "timing": [(p, "s") for p in TIMING_PARTS],
        "contacts": [("contacts", "")],
        "wall_s": [("wall_s", "s")],
        "callback_s": [("callback_s", "s")],
        "thrust_lower": [(n, "N") for n in thrusters],
        "thrust_upper": [(n, "N") for n in thrusters],
    }
    columns = {}
    for key, value in arrays.items():
        columns[key] = known.get(key) or _series_columns(key, np.asarray(value))
        width = _width(key, value)
        if len(columns[key]) != width:
            raise ResultsError(f"time series {key!r}: {width} columns, but {len(columns[key])} "
                               "names (the robot is not the run's)")
    return columns


def per_tick(arrays: dict[str, np.ndarray]) -> list[str]:
    """The arrays with one row per control tick (all but the per-run constants)."""
    n = len(arrays["t"])
    return [k for k, v in arrays.items()
            if k not in PER_RUN and np.ndim(v) >= 1 and len(v) == n]


def header(key: str, name: str, unit: str, width: int) -> str:
    """A CSV column's title: ``array.name [unit]`` (``array [unit]`` for a 1-column one)."""
    title = key if width == 1 and name == key else f"{key}.{name}"
    return f"{title} [{unit}]" if unit else title


def write_csv(arrays: dict[str, np.ndarray], columns: dict[str, list[Column]],
              path: Path) -> Path:
    """Every per-tick array of ``arrays`` as columns of one CSV (17 significant digits:
    a float reads back bit for bit; flags as 0/1)."""
    keys = per_tick(arrays)
    titles, blocks = [], []
    for key in keys:
        value = np.asarray(arrays[key], dtype=float).reshape(len(arrays["t"]), -1)
        titles += [header(key, n, u, value.shape[1]) for n, u in columns[key]]
        blocks.append(value)
    with open(path, "w", newline="") as f:
        csv.writer(f).writerow(titles)
        np.savetxt(f, np.hstack(blocks), fmt="%.17g", delimiter=",")
    return path


def read_csv(path: Path, columns: dict[str, list[Column]], like: dict[str, np.ndarray]
             ) -> dict[str, np.ndarray]:
    """The per-tick arrays of a CSV by :func:`write_csv`, shaped and typed like ``like``
    (their npz arrays; a check that the two agree)."""
    with open(path, newline="") as f:
        titles = next(csv.reader(f))
        data = np.loadtxt(f, delimiter=",", ndmin=2)
    arrays, start = {}, 0
    for key in per_tick(like):
        width = len(columns[key])
        expected = [header(key, n, u, width) for n, u in columns[key]]
        if titles[start:start + width] != expected:
            raise ResultsError(f"{path}: columns {start}..{start + width - 1} are "
                               f"{titles[start:start + width]}, expected {expected}")
        block = data[:, start:start + width]
        arrays[key] = block.reshape(np.shape(like[key])).astype(np.asarray(like[key]).dtype)
        start += width
    return arrays
