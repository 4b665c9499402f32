"""Watch a run live in MuJoCo's passive viewer, as an on-tick callback of the closed loop.

:class:`LiveViewer` opens ``mujoco.viewer.launch_passive`` on a model of its own (the
robot in its scene, as simulated). At every tick it waits until wall time has caught up
with simulated time divided by ``speed`` (1: real time) and, when a window refresh is
due (at most ``REFRESH_HZ`` per wall second: drawing into the window waits for the
viewer's render thread, and a display shows no more), copies the simulator's ``qpos``
/ ``qvel`` into its own ``MjData``, draws the run's
:class:`~usm_qp.reports.decorations.Decorations` into the viewer's ``user_scn`` with
the same captions as the video (updated at most ``TEXT_HZ`` per second), and syncs the
window. The viewer never touches the simulator's data: a mouse perturbation or a change
in the viewer's panels acts on the copy only.

Closing the window makes the callback return True, which ends the run cleanly at that
tick (the results so far are written). :meth:`LiveViewer.close` closes the window and
waits for the viewer's thread to finish: a viewer left to the interpreter's exit
crashes the process (a segmentation fault, measured with MuJoCo 4.1 under Xvfb).
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import mujoco
import numpy as np

from usm_qp.checks import as_bool, as_float
from usm_qp.errors import ParameterError
from usm_qp.kinematics.mujoco_convert import q_from_qpos
from usm_qp.reports.decorations import Decorations
from usm_qp.reports.display import RenderingError, check_display
from usm_qp.reports.video import base_body
from usm_qp.simulation.runner import Tick

CAMERA_DISTANCE = 9.0  # [m] from the tracked base
REFRESH_HZ = 30.0  # most window updates per wall second (a display shows no more)
TEXT_HZ = 4.0  # most caption updates per wall second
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
        speed = as_float(speed, "LiveViewer: speed", gt=0.0)
        show_ui = as_bool(show_ui, "LiveViewer: show_ui")
        if decorations is not None and not isinstance(decorations, Decorations):
            raise ParameterError(f"LiveViewer: decorations must be a Decorations or None, "
                                 f"got {type(decorations).__name__}")
        own_model = copy_model(model)  # checks the model before any window opens
        check_display()
        import mujoco.viewer

        self.model = own_model
        self.data = mujoco.MjData(self.model)
        self.decorations, self.speed = decorations, speed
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
        self._shown_at: float | None = None  # wall time of the last refresh
        self._texts_at = -np.inf  # wall time of the last caption update

    def __call__(self, tick: Tick) -> bool:
        """Show the tick (when a refresh is due); True (stop the run) once the window
        has been closed."""
        if not self.handle.is_running():
            self.closed_at = tick.t
            return True
        if self._shown_at is None or time.perf_counter() - self._shown_at >= 1.0 / REFRESH_HZ:
            self.show(tick)
            self._shown_at = time.perf_counter()  # after it: a slow display refreshes less
        self._pace(tick.t)
        return False

    def show(self, tick: Tick, texts: bool = False) -> None:
        """Copy the tick's state into the viewer's data, draw the decorations into its
        ``user_scn`` and sync the window; the captions too when ``texts`` or when their
        update is due."""
        q = copy_state(tick, self.model, self.data)
        overlay = None if self.decorations is None else self.decorations.measure(q, tick.t)
        with self.handle.lock():  # the render thread holds it while drawing a frame
            self.handle.user_scn.ngeom = 0
            if overlay is not None:
                self.decorations.draw(self.handle.user_scn, overlay)
        now = time.perf_counter()
        if overlay is not None and (texts or now - self._texts_at >= 1.0 / TEXT_HZ):
            self.handle.set_texts((None, None, "\n".join(overlay.lines), None))  # waits for
            self._texts_at = now  # a frame to be drawn, hence the lower rate
        self.handle.sync()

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

    if not isinstance(model, mujoco.MjModel):
        raise ParameterError(f"viewer: the model must be a mujoco.MjModel, got "
                             f"{type(model).__name__}")
    return copy.deepcopy(model)


def grab_screen(path: Path, display: str | None = None) -> Path:
    """Save the X display's screen (``DISPLAY`` by default) as the PNG ``path``, with the
    ffmpeg that imageio-ffmpeg ships (``x11grab``): the screenshot of a live viewer,
    e.g. under Xvfb."""
    import os
    import subprocess

    try:
        import imageio_ffmpeg
    except ImportError:
        raise RenderingError("a screenshot needs imageio-ffmpeg: pip install "
                             "'usm-qp[video]'") from None
    if not isinstance(path, str | os.PathLike) or (display is not None
                                                   and not isinstance(display, str)):
        raise ParameterError(f"grab_screen: path must be a file path and display a name "
                             f"such as ':99' or None, got {path!r}, {display!r}")
    display = display or os.environ.get("DISPLAY")
    if not display:
        raise RenderingError("a screenshot needs an X display (DISPLAY is not set)")
    command = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-f", "x11grab",
               "-draw_mouse", "0", "-i", display, "-frames:v", "1", str(path)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=60)
    if done.returncode != 0:
        raise RenderingError(f"screenshot of {display} failed: {done.stderr.strip()[:200]}")
    return Path(path)
