"""Render a run to MP4 (or GIF) with MuJoCo's offscreen renderer (``MUJOCO_GL=egl``).

The path is drawn as red line segments in the 3D scene, obstacles are the scene's own
geoms, and per-frame text (e.g. CAP distances) is written onto each frame with Pillow.
MP4 needs the ``video`` extra (imageio-ffmpeg, which ships its own ffmpeg); without it a
GIF is written instead and the caller is told.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from usm_qp.errors import UsmQpError

PATH_RGBA = np.array([0.9, 0.1, 0.1, 1.0], dtype=np.float32)
PATH_WIDTH = 3.0  # [px]


def _add_path(scene, waypoints: np.ndarray) -> None:
    import mujoco

    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        if scene.ngeom >= scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3),
                            np.eye(3).ravel(), PATH_RGBA)
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, PATH_WIDTH, a, b)
        scene.ngeom += 1


def _annotate(frame: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    for i, line in enumerate(lines):
        draw.text((8, 8 + 14 * i), line, fill=(255, 255, 255))
    return np.asarray(image)


def _writer(path: Path, fps: float, size: tuple[int, int]):
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    return imageio_ffmpeg.write_frames(str(path), size=size, fps=fps, quality=7,
                                       macro_block_size=8, ffmpeg_log_level="error")


def render_video(mj_model, qpos: np.ndarray, path: Path, *, fps: float = 20.0,
                 width: int = 640, height: int = 480, waypoints: np.ndarray | None = None,
                 captions: Sequence[Sequence[str]] | None = None,
                 track_body: str = "module_4", distance: float = 9.0) -> Path:
    """Render frames of ``qpos`` (F x nq, MuJoCo order) to ``path`` (.mp4, or .gif fallback).

    Returns the path written (the suffix says which format was used).
    """
    import mujoco

    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        renderer = mujoco.Renderer(mj_model, height, width)
    except Exception as e:  # no GL context: say so in one line
        raise UsmQpError(f"cannot render video (MUJOCO_GL={os.environ['MUJOCO_GL']}): {e}") from e
    data = mujoco.MjData(mj_model)
    headlight = mj_model.vis.headlight
    saved = (headlight.ambient.copy(), headlight.diffuse.copy())
    headlight.ambient[:], headlight.diffuse[:] = 0.45, 0.7  # brighter than MuJoCo's default
    camera = mujoco.MjvCamera()  # a free camera re-aimed at the tracked body every frame
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    body = mj_model.body(track_body).id
    camera.distance, camera.elevation, camera.azimuth = distance, -35.0, 120.0
    frames = []
    for k, qp in enumerate(np.asarray(qpos)):
        data.qpos[:] = qp
        mujoco.mj_kinematics(mj_model, data)
        camera.lookat[:] = data.xpos[body]
        renderer.update_scene(data, camera)
        if waypoints is not None:
            _add_path(renderer.scene, np.asarray(waypoints, dtype=float))
        frame = renderer.render()
        if captions is not None:
            frame = _annotate(frame, captions[k])
        frames.append(frame)
    renderer.close()
    headlight.ambient[:], headlight.diffuse[:] = saved
    path = Path(path)
    writer = None
    if path.suffix != ".gif":
        writer = _writer(path.with_suffix(".mp4"), fps, (width, height))
    if writer is not None:
        writer.send(None)
        for frame in frames:
            writer.send(np.ascontiguousarray(frame))
        writer.close()
        return path.with_suffix(".mp4")
    from PIL import Image

    gif = path.with_suffix(".gif")
    images = [Image.fromarray(f) for f in frames]
    images[0].save(gif, save_all=True, append_images=images[1:], duration=int(1000 / fps),
                   loop=0)
    return gif
