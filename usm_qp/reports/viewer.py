"""Watch a run live in MuJoCo's passive viewer, as an on-tick callback of the closed loop.

:class:`LiveViewer` opens ``mujoco.viewer.launch_passive`` on a model of its own (the
robot in its scene, as simulated) and, at every tick, copies the simulator's ``qpos`` /
``qvel`` into its own ``MjData``, draws the run's :class:`~usm_qp.reports.decorations.
Decorations` into the viewer's ``user_scn`` with the same captions as the video, syncs
the window and waits until wall time catches up with simulated time divided by
``speed`` (1: real time). The viewer never touches the simulator's data: a mouse
perturbation or a change in the viewer's panels acts on the copy only.

Closing the window makes the callback return True, which ends the run cleanly at that
tick (the results so far are written). :meth:`LiveViewer.close` closes the window and
waits for the viewer's thread to finish: a viewer left to the interpreter's exit
crashes the process (measured with MuJoCo 3.x and 4.1 under Xvfb).
"""

from __future__ import annotations

import threading
import time

import mujoco
import numpy as np

from usm_qp.kinematics.mujoco_convert import q_from_qpos
from usm_qp.reports.decorations import Decorations
from usm_qp.reports.display import RenderingError, check_display
from usm_qp.reports.video import base_body
from usm_qp.simulation.runner import Tick

CAMERA_DISTANCE = 9.0  # [m] from the tracked base
CLOSE_TIMEOUT_S = 10.0


def copy_state(tick: Tick, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Copy the tick's MuJoCo state into ``data`` (of ``model``), run forward kinematics
    and return the configuration in Pinocchio order."""
    source = tick.sim.data
    data.qpos[:] = source.qpos
    data.qvel[:] = source.qvel
    data.time = tick.t
    mujoco.mj_forward(model, data)
    return q_from_qpos(data.qpos)


class LiveViewer:
    """On-tick callback showing the run in the passive viewer (module docstring).

    ``model``: the MuJoCo model to show (the simulated robot and scene; copied);
    ``speed``: simulated seconds per wall second (2: twice as fast as real time);
    ``show_ui``: MuJoCo's side panels. Raises :class:`RenderingError` when no window can
    open here (before anything is simulated).
    """

    name = "viewer"

    def __init__(self, model: mujoco.MjModel, decorations: Decorations | None = None, *,
                 speed: float = 1.0, show_ui: bool = False):
        if not (isinstance(speed, int | float) and 0 < speed < float("inf")):
            raise RenderingError(f"viewer speed must be a finite number > 0, got {speed!r}")
        check_display()
        import mujoco.viewer

        self.model = copy_model(model)
        self.data = mujoco.MjData(self.model)
        self.decorations, self.speed = decorations, float(speed)
        self.closed_at: float | None = None  # simulated time the window was closed at
        before = set(threading.enumerate())
        self.handle = mujoco.viewer.launch_passive(self.model, self.data,
                                                   show_left_ui=show_ui, show_right_ui=show_ui)
        self._threads = [t for t in threading.enumerate() if t not in before]
        cam = self.handle.cam
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = base_body(self.model)
        cam.distance, cam.elevation, cam.azimuth = CAMERA_DISTANCE, -35.0, 120.0
        self._clock: tuple[float, float] | None = None  # (wall, simulated) at the start

    def __call__(self, tick: Tick) -> bool:
        """Show the tick; True (stop the run) once the window has been closed."""
        if not self.handle.is_running():
            self.closed_at = tick.t
            return True
        q = copy_state(tick, self.model, self.data)
        overlay = None if self.decorations is None else self.decorations.measure(q, tick.t)
        with self.handle.lock():
            self.handle.user_scn.ngeom = 0
            if overlay is not None:
                self.decorations.draw(self.handle.user_scn, overlay)
        if overlay is not None:
            self.handle.set_texts((None, None, "\n".join(overlay.lines), None))
        self.handle.sync()
        self._pace(tick.t)
        return False

    def _pace(self, t: float) -> None:
        """Sleep until the wall clock is at ``t / speed`` since the first tick."""
        now = time.perf_counter()
        if self._clock is None:
            self._clock = (now, t)
            return
        ahead = self._clock[0] + (t - self._clock[1]) / self.speed - now
        if ahead > 0:
            time.sleep(ahead)

    def close(self) -> None:
        """Close the window and wait for the viewer's thread (idempotent)."""
        self.handle.close()
        for thread in self._threads:
            thread.join(CLOSE_TIMEOUT_S)

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def copy_model(model: mujoco.MjModel) -> mujoco.MjModel:
    """An independent copy of a MuJoCo model (the viewer's panels may change options)."""
    import copy

    return copy.deepcopy(model)
