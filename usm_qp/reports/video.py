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
"""

from __future__ import annotations

import contextlib
import copy
import ctypes
import functools
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import mujoco
import numpy as np

from usm_qp.checks import as_float, as_int
from usm_qp.errors import ModelError, ParameterError
from usm_qp.kinematics.mujoco_convert import q_from_qpos
from usm_qp.reports.decorations import Decorations, add_path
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
                                 f"{os.environ.get('MUJOCO_GL', 'unset')}): {e}") from e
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


class VideoRecorder:
    """On-tick callback writing a frame every ``1 / fps`` simulated seconds (from the
    first tick on) to the MP4 ``path``, streamed (module docstring). :meth:`close` (or
    :meth:`finish`, which the closed loop calls when it ends) finishes the file;
    :meth:`abort` removes it."""

    name = "video"

    def __init__(self, mj_model: mujoco.MjModel, path: Path,
                 decorations: Decorations | None = None, *, fps: float = FPS,
                 width: int = 640, height: int = 480, distance: float = CAMERA_DISTANCE):
        _check_size(fps, width, height)
        self.path, self.fps, self.decorations = Path(path), float(fps), decorations
        self.frames, self._t0, self._closed = 0, None, False
        self.renderer = FrameRenderer(mj_model, width, height, distance=distance)
        try:
            self.writer = open_encoder(self.path, self.fps, (width, height))
        except BaseException:
            self.renderer.close()
            raise

    def __call__(self, tick) -> None:
        """Render and stream the tick's state when a frame is due (never stops a run)."""
        if self._t0 is None:
            self._t0 = tick.t
        elif tick.t < self._t0 + self.frames / self.fps - TIME_EPS:
            return
        qpos = tick.sim.data.qpos
        draw, lines = None, ()
        if self.decorations is not None:
            overlay = self.decorations.measure(q_from_qpos(qpos), tick.t)
            draw, lines = functools.partial(self.decorations.draw, overlay=overlay), overlay.lines
        self.writer.send(self.renderer.render(qpos, draw, lines))
        self.frames += 1

    def finish(self) -> None:
        """End of the run: finish the file and free the renderer (called by the closed
        loop, so that the memory is free before the run's metrics are computed)."""
        self.close()

    def close(self) -> Path:
        """Finish the video file (once); returns its path."""
        if not self._closed:
            self._closed = True
            self.renderer.close()
            self.writer.close()
        return self.path

    def abort(self) -> None:
        """Stop without a video: close the encoder and remove the (partial) file."""
        try:
            self.close()
        finally:
            self.path.unlink(missing_ok=True)


def render_video(mj_model: mujoco.MjModel, qpos: np.ndarray, path: Path, *, fps: float = 20.0,
                 width: int = 640, height: int = 480, waypoints: np.ndarray | None = None,
                 captions: Sequence[Sequence[str]] | None = None,
                 track_body: str | None = None, distance: float = CAMERA_DISTANCE) -> Path:
    """Render the states ``qpos`` (F x nq, MuJoCo order) to the MP4 ``path``, one frame
    each, streamed; ``waypoints`` (W x 3) drawn as the path, ``captions[k]`` written on
    frame k. The camera follows ``track_body``, by default the robot's base."""
    _check_size(fps, width, height)
    renderer = FrameRenderer(mj_model, width, height, track_body=track_body,
                             distance=distance)
    draw = None if waypoints is None else \
        functools.partial(add_path, waypoints=np.asarray(waypoints, dtype=float))
    try:
        writer = open_encoder(Path(path), fps, (width, height))
        for k, qp in enumerate(np.asarray(qpos)):
            writer.send(renderer.render(qp, draw, captions[k] if captions is not None else ()))
        writer.close()
    finally:
        renderer.close()
    return Path(path)
