"""Replay of a finished run from its folder, ``--rerun``, ``--format csv``, and the bad
folders the replay must refuse in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from usm_qp.cli import main
from usm_qp.kinematics.mujoco_convert import qpos_from_q, qvel_from_zeta
from usm_qp.paths import TASKS_DIR
from usm_qp.reports.replay import Playback, replay
from usm_qp.scenarios import load_results

SCENARIO = TASKS_DIR / "ca_single_tb.toml"
TIMINGS = ("realtime_factor", "controller_time_us", "peak_rss_mb", "provenance")


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A finished 2 s run with its video, written by ``usm-qp run``."""
    out = tmp_path_factory.mktemp("replay") / "run"
    assert main(["run", str(SCENARIO), "--out", str(out), "--video", "--format", "csv",
                 "--set", "duration_s=2"]) == 0
    return out


class StandInViewer:
    """Records the MuJoCo state each replayed tick hands over."""

    name = "stand-in"

    def __init__(self, stop_at=None):
        self.stop_at, self.qpos, self.qvel, self.t = stop_at, [], [], []

    def __call__(self, tick):
        assert isinstance(tick.sim, Playback) and tick.output is None
        self.qpos.append(tick.sim.data.qpos.copy())
        self.qvel.append(tick.sim.data.qvel.copy())
        self.t.append(tick.t)
        return tick.index == self.stop_at


def test_replay_hands_the_viewer_the_logged_states_bit_for_bit(folder):
    """Every logged row, in order: qpos is the logged q in MuJoCo order (the quaternion
    moved from x y z w to w x y z, nothing recomputed), qvel the logged velocity in
    MuJoCo's world-frame convention, t the logged time."""
    record = load_results(folder)
    q, zeta, t = record.arrays["q"], record.arrays["zeta"], record.arrays["t"]
    viewer = StandInViewer()
    played = replay(record, viewer)
    assert played.ticks == len(t) == 200 and played.stopped_by is None
    assert np.array_equal(np.array(viewer.t), t)
    for k in range(len(t)):
        assert np.array_equal(viewer.qpos[k], qpos_from_q(q[k]))
        assert np.array_equal(viewer.qpos[k][[3, 4, 5, 6]], q[k][[6, 3, 4, 5]])
        assert np.array_equal(viewer.qvel[k], qvel_from_zeta(q[k], zeta[k]))


def test_replay_states_are_the_simulated_ones(folder):
    """The replayed positions are those MuJoCo simulated: a run's live tick k (after its
    step) equals the replay's row k + 1 (taken before the next step)."""
    from usm_qp.scenarios import load_scenario, run_scenario

    live = []
    run_scenario(load_scenario(SCENARIO, sets=["duration_s=2"]),
                 on_tick=lambda tick: live.append(tick.sim.data.qpos.copy()))
    viewer = StandInViewer()
    replay(load_results(folder), viewer)
    for k in range(len(viewer.qpos) - 1):
        assert np.array_equal(live[k], viewer.qpos[k + 1])


def test_a_callback_can_end_the_replay(folder):
    viewer = StandInViewer(stop_at=49)
    played = replay(load_results(folder), viewer)
    assert played.ticks == 50 and played.stopped_by == "stand-in"
    assert played.t_end == pytest.approx(0.49)


def test_replay_to_video_matches_the_run(folder, tmp_path, capsys):
    """``usm-qp replay DIR --video OUT.mp4``: one frame per tenth of a second, as the
    run's own video."""
    import imageio_ffmpeg

    out = tmp_path / "replay.mp4"
    assert main(["replay", str(folder), "--video", str(out)]) == 0
    assert "replayed 200 ticks" in capsys.readouterr().out
    frames = imageio_ffmpeg.count_frames_and_secs(str(out))[0]
    assert frames == imageio_ffmpeg.count_frames_and_secs(str(folder / "video.mp4"))[0] == 20
    assert [p.name for p in tmp_path.iterdir()] == ["replay.mp4"]  # no temporary left


def test_rerun_reproduces_the_metrics(folder, tmp_path):
    """``usm-qp run --rerun DIR``: every metric but the timings (and the provenance, which
    records the command) equal."""
    again = tmp_path / "again"
    assert main(["run", "--rerun", str(folder), "--out", str(again)]) == 0
    first = json.loads((folder / "metrics.json").read_text())
    second = json.loads((again / "metrics.json").read_text())
    assert set(first) == set(second)
    for key in set(first) - set(TIMINGS):
        assert first[key] == second[key], key
    assert np.array_equal(load_results(folder).arrays["q"], load_results(again).arrays["q"])


def test_rerun_refuses_overrides(folder, tmp_path, capsys):
    assert main(["run", "--rerun", str(folder), "--set", "duration_s=1",
                 "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "drop --set" in err


def test_format_csv_writes_the_time_series_as_csv(folder):
    lines = (folder / "timeseries.csv").read_text().splitlines()
    rows = [line for line in lines if line and not line.startswith("#")]
    assert len(rows) == 1 + 200  # a header, one row per tick


def _one_line_exit_2(argv, capsys, *needles):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("usm-qp: error: "), err
    for needle in needles:
        assert needle in err, err


def test_replay_of_a_missing_folder(tmp_path, capsys):
    _one_line_exit_2(["replay", str(tmp_path / "nothing"), "--video", str(tmp_path / "v.mp4")],
                     capsys, "no such results folder")
    assert not (tmp_path / "v.mp4").exists()


def test_replay_of_a_folder_from_another_version(folder, tmp_path, capsys):
    import shutil

    old = tmp_path / "old"
    shutil.copytree(folder, old)
    metrics = json.loads((old / "metrics.json").read_text())
    metrics["provenance"]["usm_qp_version"] = "0.0.1"
    (old / "metrics.json").write_text(json.dumps(metrics))
    _one_line_exit_2(["replay", str(old), "--video", str(tmp_path / "v.mp4")], capsys,
                     "written by usm-qp 0.0.1")


def test_replay_of_a_corrupt_npz(folder, tmp_path, capsys):
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(folder, bad)
    data = (bad / "timeseries.npz").read_bytes()
    (bad / "timeseries.npz").write_bytes(data[: len(data) // 2])  # cut short
    _one_line_exit_2(["replay", str(bad), "--video", str(tmp_path / "v.mp4")], capsys,
                     "timeseries.npz", "corrupt")


def test_replay_video_must_be_mp4(folder, tmp_path, capsys):
    _one_line_exit_2(["replay", str(folder), "--video", str(tmp_path / "v.gif")], capsys,
                     "must end in .mp4")


def test_replay_video_into_a_folder_that_does_not_exist_yet(folder, tmp_path, capsys):
    """``--video`` in missing folders creates them, as ``run --out`` does: the video is
    written there (the run's frame count) and no temporary is left beside it."""
    import imageio_ffmpeg

    out = tmp_path / "none" / "deeper" / "x.mp4"
    assert main(["replay", str(folder), "--video", str(out)]) == 0
    assert f"; wrote {out}" in capsys.readouterr().out
    assert imageio_ffmpeg.count_frames_and_secs(str(out))[0] == 20
    assert [p.name for p in out.parent.iterdir()] == ["x.mp4"]


def test_replay_video_below_a_file_names_the_users_path(folder, tmp_path, capsys):
    """A --video whose folder would be below a file: one line naming the path given,
    never an internal temporary one, and nothing created."""
    (tmp_path / "plain").write_text("not a folder")
    _one_line_exit_2(["replay", str(folder), "--video", str(tmp_path / "plain" / "x.mp4")],
                     capsys, str(tmp_path / "plain"), "is not a folder")
    assert [p.name for p in tmp_path.iterdir()] == ["plain"]


def test_replay_whose_encoder_fails_says_so_and_writes_no_video(folder, tmp_path, capsys,
                                                                monkeypatch):
    """The encoder refusing the first frame (ffmpeg gone): the replay plays on, one
    warning line names the user's OUT.mp4, the summary does not claim it was written."""
    from usm_qp.reports import video

    def gone(path, fps, size):
        class Writer:
            def send(self, frame):
                raise OSError("[Errno 32] Broken pipe\n\nFFMPEG COMMAND:\nffmpeg ...")

            def close(self):
                pass
        return Writer()

    monkeypatch.setattr(video, "open_encoder", gone)
    out = tmp_path / "r.mp4"
    assert main(["replay", str(folder), "--video", str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.err == (f"usm-qp: warning: video {out}: the encoder (ffmpeg) stopped at "
                            "frame 1 (t = 0.00 s): [Errno 32] Broken pipe; no video is "
                            "written, the run goes on\n")
    assert "replayed 200 ticks" in captured.out and "wrote" not in captured.out
    assert list(tmp_path.iterdir()) == []


def test_replay_viewer_without_a_display(folder, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    _one_line_exit_2(["replay", str(folder)], capsys, "--viewer needs a display")


def test_replay_refuses_what_is_not_a_results_folder(folder):
    from usm_qp.errors import ResultsError, SimulationError

    with pytest.raises(ResultsError, match="load_results"):
        replay({"t": [0.0]}, StandInViewer())
    with pytest.raises(SimulationError, match="replay: on_tick"):
        replay(load_results(folder), 42)


def test_replay_in_the_real_viewer_on_a_virtual_display(folder, tmp_path):
    """``usm-qp replay DIR --viewer --speed 8 --video OUT.mp4`` on Xvfb (MUJOCO_GL
    unset): every logged tick played, the video written beside."""
    import subprocess
    import sys

    from xvfb import display_env, virtual_display

    out = tmp_path / "both.mp4"
    with virtual_display() as display:
        done = subprocess.run([sys.executable, "-m", "usm_qp.cli", "replay", str(folder),
                               "--viewer", "--speed", "8", "--video", str(out)],
                              env=display_env(display), capture_output=True, text=True,
                              timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "replayed 200 ticks" in done.stdout and out.is_file()
