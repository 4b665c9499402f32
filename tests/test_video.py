"""Video rendering: frames come back from the file, with the path drawn into the scene."""

from __future__ import annotations

import numpy as np

from usm_qp.reports.video import render_video


def _frames(path):
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    return [np.frombuffer(f, dtype=np.uint8).reshape(h, w, 3) for f in reader]


def _red_pixels(frame):
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    return int(np.sum((r > 150) & (g < 80) & (b < 80)))


def test_video_frames_and_path_overlay(mj_model, tmp_path):
    qpos = np.tile(mj_model.qpos0, (6, 1))
    qpos[:, 3:7] = [0.0, 1.0, 0.0, 0.0]  # upright
    qpos[:, 0] = np.linspace(0.0, 1.0, 6)
    path = np.array([[-2.0, 0.5, 0.0], [2.0, 0.5, 0.0], [3.0, 2.0, -1.0]])
    with_path = render_video(mj_model, qpos, tmp_path / "a.mp4", waypoints=path,
                             width=320, height=240)
    without = render_video(mj_model, qpos, tmp_path / "b.mp4", width=320, height=240)
    assert with_path.suffix == ".mp4"
    frames_a, frames_b = _frames(with_path), _frames(without)
    assert len(frames_a) == len(frames_b) == 6
    assert _red_pixels(frames_a[0]) > 50 > _red_pixels(frames_b[0])
    assert not np.array_equal(frames_a[0], frames_a[-1])  # the robot moved


def test_run_with_video_writes_an_mp4_with_one_frame_per_tenth_second(tmp_path):
    from usm_qp.cli import main
    from usm_qp.paths import TASKS_DIR

    out = tmp_path / "out"
    assert main(["run", str(TASKS_DIR / "ca_single_tb.toml"), "--out", str(out), "--video",
                 "--set", "duration_s=1.0"]) == 0
    frames = _frames(out / "video.mp4")
    assert len(frames) == 10  # 1 s at 10 frames per second
    assert frames[0].shape == (480, 640, 3)


def test_camera_follows_the_base_of_any_robot(tmp_path):
    """The default camera tracks the body of the free joint (the base), so a robot far from
    the origin is still in the middle of the picture: the second robot (teal, base module
    2) placed 30 m away."""
    import mujoco

    from usm_qp import Robot
    from usm_qp.kinematics.mujoco_convert import qpos_from_q
    from usm_qp.paths import ROBOTS_DIR
    from usm_qp.reports.video import _base_body

    robot = Robot.from_mjcf(ROBOTS_DIR / "usm7.xml")
    model = mujoco.MjModel.from_xml_path(str(robot.path))
    assert _base_body(model) == model.site_bodyid[model.site(robot.roles["base"]).id]
    assert model.body(_base_body(model)).name == "module_2"
    q = robot.neutral()
    q[:3] = [30.0, -20.0, 5.0]
    out = render_video(model, np.tile(qpos_from_q(q), (2, 1)), tmp_path / "far.mp4",
                       width=320, height=240, distance=4.0)
    frame = _frames(out)[0].astype(int)
    r, g, b = frame[..., 0], frame[..., 1], frame[..., 2]
    hull = (g > 110) & (b > 110) & (r < 110)  # the teal modules
    assert hull.sum() > 300
    rows, cols = np.nonzero(hull)
    assert abs(rows.mean() - 120) < 40 and abs(cols.mean() - 160) < 50
