"""Render a run to MP4 with MuJoCo's offscreen renderer, streaming frames to the encoder.

:class:`VideoRecorder` is an on-tick callback of the closed loop (and of a replay): every
``1 / fps`` simulated seconds it renders the tick's state with the run's
:class:`~usm_qp.reports.decorations.Decorations` (the path, the goal, the CAP spheres and
their distance lines, as in the live viewer), writes the captions onto the frame with
Pillow and hands the frame to ffmpeg at once (``imageio_ffmpeg.write_frames``): no frame
is kept, so memory stays flat however long the run (docs/reliability.md). The camera
follows the robot's base, the body of the model's free joint.

Offscreen rendering uses ``MUJOCO_GL`` (``egl`` headless; see
:mod:`usm_qp.reports.display`). MP4 needs imageio-ffmpeg (the ``video`` extra, which
ships its own ffmpeg).

A video never ends a run: when the encoder fails (ffmpeg killed, the disk full) or the
finished file cannot be read back, the recorder drops the video, removes the partial
file and says why in one :class:`VideoWarning`; the run, and its results, go on.
"""

from __future__ import annotations

import contextlib
import copy
import ctypes
import functools
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import mujoco
import numpy as np

from usm_qp.checks import as_float, as_int
from usm_qp.errors import ModelError, ParameterError
from usm_qp.kinematics.mujoco_convert import q_from_qpos
from usm_qp.reports.decorations import Decorations
from usm_qp.reports.display import RenderingError

FPS = 10.0  # frames per simulated second of a run's video
CAMERA_DISTANCE = 9.0  # [m] from the tracked base
TIME_EPS = 1e-6  # [s] slack when a tick's time falls on a frame's
# Shadow map side [px]: MuJoCo's default 4096 is a 64 MB depth texture, 50 MB of resident
# memory in a software renderer; 1024 is still more texels than a 640 x 480 frame has.
SHADOW_SIZE = 1024
# x264 looks 10 frames ahead instead of 40: ffmpeg's resident memory 122 -> 89 MB at
# 640 x 480 (measured), files a few per cent larger.
ENCODER_PARAMS = ("-x264-params", "rc-lookahead=10")


def base_body(mj_model: mujoco.MjModel) -> int:
    """The body of the model's (first) free joint: the robot's root module, its base."""
    free = [j for j in range(mj_model.njnt)
            if mj_model.jnt_type[j] == int(mujoco.mjtJoint.mjJNT_FREE)]
    if not free:
        raise ModelError("cannot render: the model has no free joint (no robot base)")
    return int(mj_model.jnt_bodyid[free[0]])


def return_freed_memory() -> None:
    """Ask glibc to give freed heap memory back to the system (``malloc_trim``; a no-op
    elsewhere). Measured with Mesa's software rasteriser: a closed 640 x 480 renderer's
    context leaves ~35 MB of freed but resident heap that the plots written after the
    run would otherwise sit on top of."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL("libc.so.6").malloc_trim(0)


def _first_line(error: BaseException) -> str:
    """The first line of an error's message (imageio-ffmpeg appends the whole command)."""
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def annotate(frame: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    """The frame with ``lines`` written at its top left, white."""
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    for i, line in enumerate(lines):
        draw.text((8, 8 + 14 * i), line, fill=(255, 255, 255))
    return np.asarray(image)


def open_encoder(path: Path, fps: float, size: tuple[int, int]):
    """A started imageio-ffmpeg frame writer for ``path`` (H.264 MP4), RGB frames of
    ``size`` = (width, height)."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise RenderingError("video needs imageio-ffmpeg: pip install 'usm-qp[video]'") from None
    writer = imageio_ffmpeg.write_frames(str(path), size=size, fps=fps, quality=7,
                                         macro_block_size=8, ffmpeg_log_level="error",
                                         output_params=list(ENCODER_PARAMS))
    writer.send(None)  # start ffmpeg
    return writer


def _check_size(fps: float, width: int, height: int) -> None:
    as_float(fps, "video fps", gt=0.0, le=1000.0)
    for what, v in (("width", width), ("height", height)):
        v = as_int(v, f"video {what}", ge=16, lt=4097)
        if v % 8:
            raise ParameterError(f"video {what} must be a multiple of 8 pixels (the "
                                 f"encoder's blocks), got {v}")


class FrameRenderer:
    """Offscreen frames of a model's states, the camera following ``track_body`` (default
    the base). Works on its own copy of the model (brighter headlight, a shadow map of
    ``SHADOW_SIZE``)."""

    def __init__(self, mj_model: mujoco.MjModel, width: int = 640, height: int = 480, *,
                 track_body: str | None = None, distance: float = CAMERA_DISTANCE):
        _check_size(1.0, width, height)
        if not isinstance(mj_model, mujoco.MjModel):
            raise ParameterError(f"video: the model must be a mujoco.MjModel, got "
                                 f"{type(mj_model).__name__}")
        if track_body is not None and (not isinstance(track_body, str) or not track_body):
            raise ParameterError(f"video: track_body must be a body name or None, got "
                                 f"{track_body!r}")
        distance = as_float(distance, "video: camera distance [m]", gt=0.0)
        self.model = copy.deepcopy(mj_model)
        try:
            self.body = base_body(self.model) if track_body is None else \
                self.model.body(track_body).id
        except KeyError:
            raise ModelError(f"video: no body {track_body!r} to track") from None
        vis = self.model.vis
        vis.global_.offwidth = max(vis.global_.offwidth, width)
        vis.global_.offheight = max(vis.global_.offheight, height)
        vis.headlight.ambient[:], vis.headlight.diffuse[:] = 0.45, 0.7  # brighter
        vis.quality.shadowsize = min(vis.quality.shadowsize, SHADOW_SIZE)
        try:
            self.renderer = mujoco.Renderer(self.model, height, width)
        except Exception as e:  # no GL context: say so in one line
            raise RenderingError(f"cannot render video (MUJOCO_GL="
                                 f"{os.environ.get('MUJOCO_GL', 'unset')}): {_first_line(e)}; "
                                 "without a usable display, set MUJOCO_GL=egl") from e
        self.data = mujoco.MjData(self.model)
        self.camera = mujoco.MjvCamera()  # a free camera re-aimed at the body every frame
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance, self.camera.elevation, self.camera.azimuth = distance, -35.0, 120.0

    def render(self, qpos: np.ndarray, draw: Callable[[mujoco.MjvScene], None] | None = None,
               lines: Sequence[str] = ()) -> np.ndarray:
        """The RGB frame (height x width x 3) of ``qpos`` (MuJoCo order); ``draw`` adds
        geoms to the scene, ``lines`` are written on the frame."""
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        self.camera.lookat[:] = self.data.xpos[self.body]
        self.renderer.update_scene(self.data, self.camera)
        if draw is not None:
            draw(self.renderer.scene)
        frame = self.renderer.render()
        return np.ascontiguousarray(annotate(frame, lines) if lines else frame)

    def close(self) -> None:
        """Free the GL context, and hand the memory it freed back to the system."""
        self.renderer.close()
        return_freed_memory()


class VideoWarning(UserWarning):
    """A video was dropped (its encoder failed, or it has no frames); the run goes on."""


def check_readable(path: Path) -> None:
    """Raise OSError unless ffmpeg reads ``path`` back as a video (its index, the moov
    atom, is written last, so a file whose encoder died lacks it)."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    try:
        next(reader)  # the header: size, fps, duration
    finally:
        reader.close()


class VideoRecorder:
    """On-tick callback writing a frame every ``1 / fps`` simulated seconds (from the
    first tick on) to the MP4 ``path``, streamed (module docstring). :meth:`close` (or
    :meth:`finish`, which the closed loop calls when it ends) finishes the file;
    :meth:`abort` removes it. ``shown_as``: the file's name in messages (default
    ``path``; the command line writes to a temporary file that it then moves).

    A failing encoder drops the video (module docstring): :attr:`dropped` says why, and
    :meth:`close` returns None."""

    name = "video"

    def __init__(self, mj_model: mujoco.MjModel, path: Path,
                 decorations: Decorations | None = None, *, fps: float = FPS,
                 width: int = 640, height: int = 480, distance: float = CAMERA_DISTANCE,
                 shown_as: str | os.PathLike | None = None):
        _check_size(fps, width, height)
        if not isinstance(path, str | os.PathLike):
            raise ParameterError(f"video: path must be a file path (str or os.PathLike), "
                                 f"got {type(path).__name__}")
        if decorations is not None and not isinstance(decorations, Decorations):
            raise ParameterError(f"video: decorations must be a Decorations or None, got "
                                 f"{type(decorations).__name__}")
        self.path, self.fps, self.decorations = Path(path), float(fps), decorations
        if not self.path.parent.is_dir() or self.path.is_dir():
            raise ParameterError(f"video: path {self.path}: " + (
                "is a folder" if self.path.is_dir() else "its folder does not exist"))
        self.shown_as = str(self.path if shown_as is None else shown_as)
        self.frames, self._t0, self._closed = 0, None, False
        self.dropped: str | None = None  # why the video was dropped (None: it was not)
        self.renderer = FrameRenderer(mj_model, width, height, distance=distance)
        try:
            self.writer = open_encoder(self.path, self.fps, (width, height))
        except BaseException:
            self.renderer.close()
            raise

    def __call__(self, tick) -> None:
        """Render and stream the tick's state when a frame is due (never stops a run)."""
        if self._closed:
            return
        if self._t0 is None:
            self._t0 = tick.t
        elif tick.t < self._t0 + self.frames / self.fps - TIME_EPS:
            return
        qpos = tick.sim.data.qpos
        draw, lines = None, ()
        if self.decorations is not None:
            overlay = self.decorations.measure(q_from_qpos(qpos), tick.t)
            draw, lines = functools.partial(self.decorations.draw, overlay=overlay), overlay.lines
        frame = self.renderer.render(qpos, draw, lines)
        try:
            self.writer.send(frame)
        except (OSError, StopIteration) as e:  # ffmpeg gone: its pipe is broken
            self.renderer.close()
            self._drop(f"the encoder (ffmpeg) stopped at frame {self.frames + 1} "
                       f"(t = {tick.t:.2f} s): {_first_line(e)}")
            return
        self.frames += 1

    def finish(self) -> None:
        """End of the run: finish the file and free the renderer (called by the closed
        loop, so that the memory is free before the run's metrics are computed)."""
        self.close()

    def close(self) -> Path | None:
        """Finish the video file (once) and check that it reads back; returns its path,
        or None when the video was dropped."""
        if not self._closed:
            self._closed = True
            self.renderer.close()
            try:
                self.writer.close()
                if not self.frames:
                    raise OSError("no frame was rendered")
                check_readable(self.path)
            except OSError as e:
                self._drop(f"the encoder (ffmpeg) did not finish the file: {_first_line(e)}")
        return None if self.dropped else self.path

    def _drop(self, why: str) -> None:
        """Give the video up (the renderer already closed): close the encoder, remove
        the partial file, say why in one warning."""
        self._closed, self.dropped = True, why
        with contextlib.suppress(Exception):
            self.writer.close()
        self.path.unlink(missing_ok=True)
        warnings.warn(f"video {self.shown_as}: {why}; no video is written, the run goes on",
                      VideoWarning, stacklevel=2)

    def abort(self) -> None:
        """Stop without a video: close the encoder and remove the (partial) file."""
        self._closed = True
        try:
            self.renderer.close()
            with contextlib.suppress(Exception):
                self.writer.close()
        finally:
            self.path.unlink(missing_ok=True)
