"""Play a finished run back from its results folder: no controller, no physics.

:func:`replay` feeds the logged states, row by row, to the same on-tick callbacks a live
run uses (:class:`~usm_qp.reports.viewer.LiveViewer`,
:class:`~usm_qp.reports.video.VideoRecorder`, anything following
:class:`~usm_qp.simulation.runner.Tick`). Each replayed tick's ``sim`` is a
:class:`Playback`: the folder's MuJoCo model (robot and scene, as simulated) and an
``MjData`` whose ``qpos`` is the logged configuration in MuJoCo's order
(:func:`~usm_qp.kinematics.mujoco_convert.qpos_from_q`, an exact permutation, so the
numbers are the logged ones bit for bit) and ``qvel`` the logged velocity. ``output``
and ``controller`` are None. Tick k shows the state at ``t[k]``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from usm_qp.errors import ResultsError
from usm_qp.kinematics.mujoco_convert import qpos_from_q, qvel_from_zeta
from usm_qp.simulation.runner import OnTick, Tick, callback_name, tick_callbacks


class Playback:
    """The ``sim`` of a replayed tick: ``model`` and ``data`` (the logged state), read by
    the callbacks as they read a live Simulator's."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self.data = mujoco.MjData(model)

    def show(self, q: np.ndarray, zeta: np.ndarray | None, t: float) -> None:
        """Put the logged configuration (Pinocchio order) and velocity into ``data``."""
        self.data.qpos[:] = qpos_from_q(q)
        self.data.qvel[:] = 0.0 if zeta is None else qvel_from_zeta(q, zeta)
        self.data.time = t


@dataclass(frozen=True)
class Replayed:
    """What a replay played: ``ticks`` rows up to ``t_end`` [s]; ``stopped_by`` names
    the callback that ended it early (None: the whole log)."""

    ticks: int
    t_end: float
    stopped_by: str | None = None


def load_model(path: Path) -> mujoco.MjModel:
    """The MuJoCo model of a results folder (a ResultsError when it cannot be loaded)."""
    if not isinstance(path, str | os.PathLike):
        raise ResultsError(f"load_model: path must be a file path, got {path!r}")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as e:
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise ResultsError(f"{path}: MuJoCo cannot load the run's model ({first})") from e


def _series(arrays, model: mujoco.MjModel, where: str) -> tuple[np.ndarray, ...]:
    t = np.asarray(arrays.get("t", ()), dtype=float)
    q = np.asarray(arrays.get("q", ()), dtype=float)
    zeta = arrays.get("zeta")
    if t.ndim != 1 or not len(t) or q.shape != (len(t), model.nq):
        raise ResultsError(f"{where}: the time series does not fit the model (t: "
                           f"{t.shape}, q: {q.shape}, model nq = {model.nq})")
    if zeta is not None and np.shape(zeta) != (len(t), model.nv):
        zeta = None
    return t, q, zeta


def replay(record, on_tick: OnTick | Sequence[OnTick], model: mujoco.MjModel | None = None,
           ) -> Replayed:
    """Play ``record`` (a loaded results folder: ``.arrays`` with ``t``, ``q``, ``zeta``
    and ``.model_path``) through ``on_tick``, a callable or a sequence of callables; a
    callback returning True ends the replay at that tick. ``model``: the MuJoCo model to
    use instead of the folder's."""
    callbacks = tick_callbacks(on_tick, "replay")
    if not (hasattr(record, "arrays") and hasattr(record, "model_path")):
        raise ResultsError(f"replay: record must be a loaded results folder "
                           f"(load_results(folder)), got {type(record).__name__}")
    if model is not None and not isinstance(model, mujoco.MjModel):
        raise ResultsError(f"replay: model must be a mujoco.MjModel or None (the folder's), "
                           f"got {type(model).__name__}")
    model = model if model is not None else load_model(record.model_path)
    t, q, zeta = _series(record.arrays, model, str(getattr(record, "folder", "results")))
    playback = Playback(model)
    for k in range(len(t)):
        playback.show(q[k], None if zeta is None else zeta[k], float(t[k]))
        tick = Tick(k, float(t[k]), playback, None, None)
        stop = [f for f in callbacks if f(tick)]
        if stop:
            return Replayed(k + 1, float(t[k]), callback_name(stop[0]))
    return Replayed(len(t), float(t[-1]))
