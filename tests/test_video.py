"""Video rendering: frames come back from the file, with the path, the CAP spheres and the
distance lines drawn into the scene; frames stream to the encoder, none is kept."""

from __future__ import annotations

import numpy as np
import pytest

from usm_qp.paths import TASKS_DIR
from usm_qp.reports.video import VideoRecorder


def _frames(path):
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    return [np.frombuffer(f, dtype=np.uint8).reshape(h, w, 3) for f in reader]


def _record(model, qpos, path, decorations=None, **kwargs):
    """The states ``qpos`` (F x nq, MuJoCo order) through a VideoRecorder, a tenth of a
    second apart (one frame each at its 10 frames per second); the finished file."""
    recorder = VideoRecorder(model, path, decorations, **kwargs)
    for tick in _ticks(model, qpos, 0.1):
        recorder(tick)
    return recorder.close()


def _red_pixels(frame):
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    return int(np.sum((r > 150) & (g < 80) & (b < 80)))


def test_video_frames_and_path_overlay(mj_model, robot, tmp_path):
    from usm_qp.reports.decorations import Decorations

    qpos = np.tile(mj_model.qpos0, (6, 1))
    qpos[:, 3:7] = [0.0, 1.0, 0.0, 0.0]  # upright
    qpos[:, 0] = np.linspace(0.0, 1.0, 6)
    path = np.array([[-2.0, 0.5, 0.0], [2.0, 0.5, 0.0], [3.0, 2.0, -1.0]])
    with_path = _record(mj_model, qpos, tmp_path / "a.mp4",
                        Decorations(robot, waypoints=path), width=320, height=240)
    without = _record(mj_model, qpos, tmp_path / "b.mp4", width=320, height=240)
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
    from usm_qp.reports.video import base_body

    robot = Robot.from_mjcf(ROBOTS_DIR / "usm7.xml")
    model = mujoco.MjModel.from_xml_path(str(robot.path))
    assert base_body(model) == model.site_bodyid[model.site(robot.roles["base"]).id]
    assert model.body(base_body(model)).name == "module_2"
    q = robot.neutral()
    q[:3] = [30.0, -20.0, 5.0]
    out = _record(model, np.tile(qpos_from_q(q), (2, 1)), tmp_path / "far.mp4",
                  width=320, height=240, distance=4.0)
    frame = _frames(out)[0].astype(int)
    r, g, b = frame[..., 0], frame[..., 1], frame[..., 2]
    hull = (g > 110) & (b > 110) & (r < 110)  # the teal modules
    assert hull.sum() > 300
    rows, cols = np.nonzero(hull)
    assert abs(rows.mean() - 120) < 40 and abs(cols.mean() - 160) < 50


def _blue(frame):
    r, b = frame[..., 0].astype(int), frame[..., 2].astype(int)
    return int(np.sum((b > r + 40) & (b > 70)))  # the translucent CAP spheres


def _ticks(model, qpos, dt):
    """Replayed ticks of the states ``qpos`` (F x nq, MuJoCo order), ``dt`` apart."""
    from usm_qp.kinematics.mujoco_convert import q_from_qpos
    from usm_qp.reports.replay import Playback
    from usm_qp.simulation.runner import Tick

    playback = Playback(model)
    for k, qp in enumerate(qpos):
        playback.show(q_from_qpos(qp), None, k * dt)
        yield Tick(k, k * dt, playback, None, None)


@pytest.fixture(scope="module")
def ca_scene():
    """ca_single_tb's model, decorations and a few logged states near the cylinder."""
    from usm_qp.kinematics.mujoco_convert import qpos_from_q
    from usm_qp.reports.decorations import Decorations
    from usm_qp.scenarios import load_scenario, run_scenario
    from usm_qp.scenarios.runner import load_robot
    from usm_qp.simulation.scene_model import simulation_model

    scenario = load_scenario(TASKS_DIR / "ca_single_tb.toml", sets=["duration_s=0.3"])
    robot = load_robot(scenario)
    log = run_scenario(scenario, robot).log
    model = simulation_model(scenario.robot_path, scenario.scene_path)
    return model, Decorations.for_scenario(scenario, robot), np.array(
        [qpos_from_q(q) for q in log.q]), log


def test_video_of_a_run_draws_the_cap_spheres_and_distance_lines(ca_scene, tmp_path):
    """The same states with and without the decorations: the blue CAP spheres (R_o) are
    there only with them; the captions give each CAP's Coal distance."""
    model, decorations, qpos, _ = ca_scene
    plain = VideoRecorder(model, tmp_path / "plain.mp4", width=320, height=240)
    decorated = VideoRecorder(model, tmp_path / "deco.mp4", decorations, width=320,
                              height=240)
    for tick in _ticks(model, qpos[:3], 0.1):
        plain(tick)
        decorated(tick)
    plain.close(), decorated.close()
    frames_plain, frames_deco = _frames(tmp_path / "plain.mp4"), _frames(tmp_path / "deco.mp4")
    assert len(frames_plain) == len(frames_deco) == 3
    assert _blue(frames_deco[0]) > 1000 > 10 * _blue(frames_plain[0])


def test_overlay_distances_are_the_logged_ones(ca_scene):
    """What the viewer and the video draw for a state: the line from each CAP ends on the
    obstacle at the Coal distance the run's metrics were computed from."""
    from usm_qp.kinematics.mujoco_convert import q_from_qpos
    from usm_qp.scenarios.guided_metrics import avoidance_series

    model, decorations, qpos, log = ca_scene
    series = avoidance_series(decorations.robot, decorations.world, log)
    for k in (0, len(qpos) - 1):
        overlay = decorations.measure(q_from_qpos(qpos[k]), log.t[k])
        for cap in ("cap_e", "cap_b", "cap_r"):
            d = overlay.distances[cap]
            assert d.distance == series[f"distance_{cap}"][k]
            np.testing.assert_allclose(overlay.caps[cap], series[f"position_{cap}"][k])
            assert np.linalg.norm(d.point_robot - d.point_obstacle) == pytest.approx(
                d.distance, abs=1e-9)
            assert f"d({cap}) = {d.distance:.2f} m" in overlay.lines


def test_frames_stream_to_the_encoder_and_are_not_kept(ca_scene, tmp_path):
    """60 frames of 640 x 480 (55 MB of pixels) through the recorder: the traced Python /
    numpy memory peaks below 10 MB, so no frame outlives its encoding."""
    import tracemalloc

    model, decorations, qpos, _ = ca_scene
    recorder = VideoRecorder(model, tmp_path / "long.mp4", decorations)
    ticks = list(_ticks(model, np.repeat(qpos[:30], 2, axis=0), 0.1))
    tracemalloc.start()
    try:
        for tick in ticks:
            recorder(tick)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    recorder.close()
    assert recorder.frames == 60 and len(_frames(tmp_path / "long.mp4")) == 60
    assert peak < 10e6, peak


@pytest.mark.parametrize(("dt", "fps", "frames"), [(0.01, 10, 10), (0.05, 10, 10),
                                                   (0.01, 4, 4), (0.2, 10, 5)])
def test_one_frame_per_period_of_simulated_time(mj_model, tmp_path, dt, fps, frames):
    """Frames follow simulated time, whatever the control rate (at most one per tick)."""
    qpos = np.tile(mj_model.qpos0, (int(round(1.0 / dt)), 1))
    qpos[:, 3:7] = [0.0, 1.0, 0.0, 0.0]
    recorder = VideoRecorder(mj_model, tmp_path / "v.mp4", fps=fps, width=160, height=120)
    for tick in _ticks(mj_model, qpos, dt):
        recorder(tick)
    recorder.close()
    assert len(_frames(tmp_path / "v.mp4")) == recorder.frames == frames


def test_aborted_video_leaves_no_file(mj_model, tmp_path):
    recorder = VideoRecorder(mj_model, tmp_path / "v.mp4", width=160, height=120)
    recorder.abort()
    assert not (tmp_path / "v.mp4").exists()


def test_video_without_its_encoder_says_what_to_install(mj_model, tmp_path, monkeypatch):
    import sys

    from usm_qp.reports.display import RenderingError

    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    with pytest.raises(RenderingError, match=r"pip install 'usm-qp\[video\]'"):
        VideoRecorder(mj_model, tmp_path / "v.mp4")


@pytest.mark.parametrize(("kwargs", "what"), [({"width": 100}, "width"),
                                              ({"height": 0}, "height"),
                                              ({"fps": float("nan")}, "fps")])
def test_bad_video_size_or_rate(mj_model, tmp_path, kwargs, what):
    from usm_qp.errors import ParameterError

    with pytest.raises(ParameterError, match=what):
        VideoRecorder(mj_model, tmp_path / "v.mp4", **kwargs)


def test_video_path_in_a_missing_folder_or_a_folder(mj_model, tmp_path):
    """Refused when built (ffmpeg would only fail at the first frame), nothing created."""
    from usm_qp.errors import ParameterError

    with pytest.raises(ParameterError, match=r"none/v\.mp4: its folder does not exist"):
        VideoRecorder(mj_model, tmp_path / "none" / "v.mp4")
    with pytest.raises(ParameterError, match="is a folder"):
        VideoRecorder(mj_model, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_video_is_finished_when_the_run_ends(tmp_path):
    """The closed loop calls the recorder's finish(): the file is complete (and the
    renderer freed) before the run's metrics are computed, without a close()."""
    from usm_qp.scenarios import load_scenario, run_scenario
    from usm_qp.simulation.scene_model import simulation_model

    scenario = load_scenario(TASKS_DIR / "surge.toml", sets=["duration_s=0.5"])
    recorder = VideoRecorder(simulation_model(scenario.robot_path), tmp_path / "v.mp4",
                             width=160, height=120)
    run_scenario(scenario, on_tick=recorder)
    assert len(_frames(tmp_path / "v.mp4")) == 5
    assert recorder.close() == tmp_path / "v.mp4"  # idempotent


def _encoder_of(path_part: str) -> int:
    """The pid of this process's ffmpeg child writing a file whose path has
    ``path_part`` (read from /proc)."""
    import os
    from pathlib import Path

    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            stat = (proc / "stat").read_text()
            cmdline = (proc / "cmdline").read_bytes()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == os.getpid() and \
                b"ffmpeg" in cmdline and path_part.encode() in cmdline:
            return int(proc.name)
    raise AssertionError(f"no ffmpeg child writes {path_part}")


def _kill(pid: int) -> None:
    """SIGKILL ``pid`` and wait until it is gone (a zombie: its pipe closed)."""
    import os
    import signal
    import time
    from pathlib import Path

    os.kill(pid, signal.SIGKILL)
    deadline = time.monotonic() + 10.0
    while Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":
        assert time.monotonic() < deadline
        time.sleep(0.01)


linux_only = pytest.mark.skipif(not __import__("sys").platform.startswith("linux"),
                                reason="finds the encoder in /proc")


@linux_only
def test_an_encoder_killed_mid_run_drops_only_the_video(mj_model, tmp_path, recwarn):
    """ffmpeg dies after 3 frames: the next frame is refused with one VideoWarning
    naming the file, the frame and ffmpeg's broken pipe; later ticks are ignored (no
    error, no frame), the partial file is removed and close() says None."""
    from usm_qp.reports.video import VideoWarning

    qpos = np.tile(mj_model.qpos0, (8, 1))
    qpos[:, 3:7] = [0.0, 1.0, 0.0, 0.0]
    path = tmp_path / "v.mp4"
    recorder = VideoRecorder(mj_model, path, width=160, height=120, shown_as="shown.mp4")
    ticks = list(_ticks(mj_model, qpos, 0.1))
    for tick in ticks[:3]:
        recorder(tick)
    _kill(_encoder_of(str(path)))
    for tick in ticks[3:]:
        recorder(tick)
    warned = [w for w in recwarn if issubclass(w.category, VideoWarning)]
    assert len(warned) == 1
    message = str(warned[0].message)
    assert message.startswith("video shown.mp4: the encoder (ffmpeg) stopped at frame 4 "
                              "(t = 0.30 s): [Errno 32] Broken pipe")
    assert "\n" not in message and recorder.dropped in message
    assert recorder.frames == 3 and not path.exists()
    assert recorder.close() is None  # closing says nothing more
    assert [w for w in recwarn if issubclass(w.category, VideoWarning)] == warned


@linux_only
def test_an_encoder_killed_before_the_file_is_finished(mj_model, tmp_path):
    """ffmpeg dies after the last frame: close() finds the file unreadable (no index),
    drops it with a warning; the same recording left alone reads back with its frames."""
    from usm_qp.reports.video import VideoWarning

    qpos = np.tile(mj_model.qpos0, (4, 1))
    qpos[:, 3:7] = [0.0, 1.0, 0.0, 0.0]
    kept, killed = tmp_path / "kept.mp4", tmp_path / "killed.mp4"
    assert _record(mj_model, qpos, kept, width=160, height=120) == kept
    assert len(_frames(kept)) == 4
    recorder = VideoRecorder(mj_model, killed, width=160, height=120)
    for tick in _ticks(mj_model, qpos, 0.1):
        recorder(tick)
    _kill(_encoder_of(str(killed)))
    with pytest.warns(VideoWarning, match=r"killed\.mp4: the encoder \(ffmpeg\) did not "
                                          r"finish the file: .*moov atom"):
        assert recorder.close() is None
    assert recorder.frames == 4 and not killed.exists()


def test_a_video_without_frames_is_not_written(mj_model, tmp_path):
    """Closed before any tick (an invalid MP4 otherwise): dropped with a warning."""
    from usm_qp.reports.video import VideoWarning

    recorder = VideoRecorder(mj_model, tmp_path / "v.mp4", width=160, height=120)
    with pytest.warns(VideoWarning, match="no frame was rendered"):
        assert recorder.close() is None
    assert not (tmp_path / "v.mp4").exists()


@linux_only
def test_cli_run_whose_encoder_dies_writes_its_results_without_the_video(
        tmp_path, capsys, monkeypatch):
    """``usm-qp run ... --video`` with ffmpeg killed at the 3rd frame: exit 0, one
    warning line naming the results' video.mp4, every result but the video written,
    and the metrics those of the same run without a video."""
    import json

    from usm_qp.cli import main
    from usm_qp.reports import video

    render, calls = video.FrameRenderer.render, []

    def render_then_kill(self, *args, **kwargs):
        calls.append(None)
        if len(calls) == 3:
            _kill(_encoder_of("video.mp4"))
        return render(self, *args, **kwargs)

    monkeypatch.setattr(video.FrameRenderer, "render", render_then_kill)
    out, plain = tmp_path / "out", tmp_path / "plain"
    argv = ["run", str(TASKS_DIR / "surge.toml"), "--set", "duration_s=1.0"]
    assert main([*argv, "--video", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert err == (f"usm-qp: warning: video {out / 'video.mp4'}: the encoder (ffmpeg) "
                   "stopped at frame 3 (t = 0.21 s): [Errno 32] Broken pipe; no video is "
                   "written, the run goes on\n")
    assert len(calls) == 3  # no frame rendered after the encoder was gone
    assert main([*argv, "--out", str(plain)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert "video.mp4" not in names and names == sorted(p.name for p in plain.iterdir())
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    metrics, expected = (json.loads((d / "metrics.json").read_text()) for d in (out, plain))
    assert metrics["duration_s"] == expected["duration_s"] == 1.0
    assert metrics["final_surge_speed_mps"] == expected["final_surge_speed_mps"]
    with np.load(out / "timeseries.npz") as a, np.load(plain / "timeseries.npz") as b:
        assert a["q"].shape == (100, 15) and np.array_equal(a["q"], b["q"])


def test_cli_prints_an_os_error_without_a_reason_as_its_first_line(tmp_path, capsys,
                                                                    monkeypatch):
    """An OSError whose strerror is None (as imageio raises for ffmpeg's pipe) is one
    line, its message's first, not ': None'; nothing is left behind."""
    import usm_qp.scenarios
    from usm_qp.cli import main

    def broken(*args, **kwargs):
        raise OSError("[Errno 32] Broken pipe\n\nFFMPEG COMMAND:\nffmpeg -y ...\n")

    monkeypatch.setattr(usm_qp.scenarios, "write_outputs", broken)
    out = tmp_path / "out"
    assert main(["run", str(TASKS_DIR / "surge.toml"), "--set", "duration_s=0.2",
                 "--out", str(out)]) == 2
    assert capsys.readouterr().err == "usm-qp: error: [Errno 32] Broken pipe\n"
    assert list(tmp_path.iterdir()) == []


def test_video_on_a_display_that_does_not_answer_renders_with_egl(tmp_path):
    """``usm-qp run --video`` with DISPLAY set to a display that is not there and
    MUJOCO_GL unset: no viewer is asked for, so the offscreen renderer uses EGL (GLFW
    would fail on the display) and the video has its frames."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env["DISPLAY"] = ":4093"
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "usm_qp.cli", "run",
                           str(TASKS_DIR / "surge.toml"), "--set", "duration_s=0.5",
                           "--video", "--out", str(out)], env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert len(_frames(out / "video.mp4")) == 5


@pytest.mark.parametrize(("argv", "viewer"), [
    (["run", "drift", "--video"], False),
    (["run", "drift"], False),
    (["run", "drift", "--viewer"], True),
    (["run", "drift", "--vie", "--video"], True),  # an abbreviation argparse accepts
    (["replay", "results/x"], True),  # replay's default is the viewer
    (["replay", "results/x", "--video=/tmp/x.mp4"], False),
    (["replay", "results/x", "--vid", "/tmp/x.mp4", "--viewer"], True),
    (["bench", "--quick"], False),
    (["run", "drift", "--", "--viewer"], False),  # after --: not an option
])
def test_the_gl_backend_follows_whether_a_viewer_is_asked_for(argv, viewer):
    """The words read before the parser (which loads MuJoCo) agree with the parser."""
    from usm_qp.cli import _asks_for_viewer, build_parser

    assert _asks_for_viewer(argv) is viewer
    if "--" not in argv:
        args = build_parser().parse_args(argv)
        assert (getattr(args, "viewer", False) or (args.command == "replay"
                                                   and args.video is None)) is viewer
