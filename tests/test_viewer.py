"""The on-tick hook and the live viewer: what the viewer is given is what was simulated.

A stand-in viewer (a callback recording what it is handed) checks the hook against the
RunLog; the real ``mujoco.viewer`` runs in a child process on a virtual display (Xvfb),
where the states it is given, the geoms in its ``user_scn``, a screenshot and closing
the window mid-run are checked.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest
from xvfb import SCREEN, display_env, virtual_display

from usm_qp.errors import SimulationError
from usm_qp.kinematics.mujoco_convert import qpos_from_q
from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario
from usm_qp.scenarios.runner import run_scenario
from usm_qp.simulation.runner import STOPPED_BY_CONTROLLER, Tick

SCENARIO = TASKS_DIR / "ca_single_tb.toml"


class StandInViewer:
    """Records what a viewer is given at each tick; asks to stop at tick ``stop_at``."""

    name = "stand-in"

    def __init__(self, stop_at: int | None = None):
        self.stop_at, self.seen = stop_at, []

    def __call__(self, tick: Tick):
        assert isinstance(tick, Tick)
        self.seen.append((tick.index, tick.t, tick.sim.data.qpos.copy(),
                          tick.output.thrust.copy()))
        return tick.index == self.stop_at


def _scenario(duration: float = 1.0):
    return load_scenario(SCENARIO, sets=[f"duration_s={duration}"])


def test_stand_in_viewer_is_given_the_simulated_states():
    """Tick k carries the state after its step: MuJoCo's qpos at tick k is the log's q at
    row k + 1 (taken by the loop before tick k + 1) in MuJoCo order, bit for bit; its time
    is t[k + 1] and its thrust command the logged one."""
    viewer = StandInViewer()
    log = run_scenario(_scenario(), on_tick=viewer).log
    assert [s[0] for s in viewer.seen] == list(range(len(log.t)))
    assert log.stopped_by is None
    for k, t, qpos, thrust in viewer.seen[:-1]:
        assert np.array_equal(qpos, qpos_from_q(log.q[k + 1]))
        assert t == pytest.approx(log.t[k + 1], abs=1e-12)
        assert np.array_equal(thrust, log.thrust_cmd[k])


def test_a_callback_returning_true_ends_the_run_at_that_tick():
    viewer, other = StandInViewer(stop_at=30), StandInViewer()
    log = run_scenario(_scenario(), on_tick=[viewer, other]).log
    assert len(log.t) == 31 and log.stopped_by == "stand-in"
    assert len(other.seen) == 31  # every callback saw the last tick too
    assert np.isfinite(log.q).all()


def test_time_in_callbacks_is_left_out_of_the_loop_wall_time():
    """A callback sleeping 4 ms per tick: callback_s holds that time and wall_s does not."""
    def slow(tick):
        time.sleep(0.004)

    start = time.perf_counter()
    result = run_scenario(_scenario(0.5), on_tick=slow)
    elapsed = time.perf_counter() - start
    log = result.log
    assert log.callback_s >= 0.004 * len(log.t)
    assert log.wall_s + log.callback_s <= elapsed
    assert log.wall_s < elapsed - 0.004 * len(log.t)
    assert result.metrics["realtime_factor"] == pytest.approx(len(log.t) * 0.01 / log.wall_s)


def test_the_controller_finishing_is_recorded_as_such():
    from usm_qp.simulation.runner import run

    class Finishing:
        """Zero thrust, done after 5 ticks."""

        def __init__(self, n_thrusters):
            from usm_qp.control.controllers import ControlOutput

            self.done, self.k, self.out = False, 0, ControlOutput(np.zeros(n_thrusters))

        def __call__(self, q, zeta, t, dt):
            self.k += 1
            self.done = self.k >= 5
            return self.out

    from usm_qp.scenarios.runner import build_simulator, initial_configuration, load_robot

    scenario = _scenario()
    robot = load_robot(scenario)
    sim = build_simulator(robot, scenario)
    sim.reset(initial_configuration(robot, scenario))
    log = run(sim, Finishing(robot.n_thrusters), 1.0, 0.01, on_tick=StandInViewer())
    assert len(log.t) == 5 and log.stopped_by == STOPPED_BY_CONTROLLER


@pytest.mark.parametrize("bad", [42, "viewer", [print, 3]])
def test_on_tick_must_be_callables(bad):
    from usm_qp.simulation.runner import run

    with pytest.raises(SimulationError, match="on_tick"):
        run(None, None, 1.0, 0.01, on_tick=bad)


def test_viewer_without_a_display_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    from usm_qp.cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "out"
    assert main(["run", str(SCENARIO), "--viewer", "--out", str(out),
                 "--set", "duration_s=2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--viewer needs a display" in err
    assert not out.exists()  # refused before any simulation


def test_viewer_on_a_display_that_is_not_there(tmp_path, monkeypatch, capsys):
    from usm_qp.cli import main

    monkeypatch.setenv("DISPLAY", ":4093")
    assert main(["run", str(SCENARIO), "--viewer", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot open the display ':4093'" in err


def test_speed_without_viewer_is_refused(tmp_path, capsys):
    from usm_qp.cli import main

    assert main(["run", str(SCENARIO), "--speed", "2", "--out", str(tmp_path / "o")]) == 2
    assert "--speed sets the viewer's pace" in capsys.readouterr().err


# -- the real mujoco.viewer, in a child process on Xvfb ------------------------------------

DRIVER = r'''
import json, sys, time
from pathlib import Path
import numpy as np
from usm_qp.kinematics.mujoco_convert import q_from_qpos
from usm_qp.reports.decorations import Decorations
from usm_qp.reports.video import FrameRenderer
from usm_qp.reports.viewer import LiveViewer, grab_screen
from usm_qp.scenarios import load_scenario, write_outputs
from usm_qp.scenarios.runner import load_robot, run_scenario
from usm_qp.simulation.scene_model import simulation_model

out, close_at, shot_at = Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
scenario = load_scenario(sys.argv[4], sets=["duration_s=3"])
robot = load_robot(scenario)
model = simulation_model(scenario.robot_path, scenario.scene_path)
decorations = Decorations.for_scenario(scenario, robot)
viewer = LiveViewer(model, decorations, speed=2.0)
shown, geoms = [], {}
show = viewer.show

def recording_show(tick, texts=False):  # what the real viewer is given, at each sync
    show(tick, texts)
    shown.append([tick.index, viewer.data.qpos.tolist()])

viewer.show = recording_show

def geom_rows(scene, first):
    return [[int(g.type), *map(float, (*g.pos, *g.size, *g.rgba))]
            for g in scene.geoms[first:scene.ngeom]]

def user(tick):  # the person at the screen: a screenshot, then the close button
    if tick.index == shot_at:
        viewer.show(tick, texts=True)
        time.sleep(1.0)
        grab_screen(out / "shot.png")
        with viewer.handle.lock():
            geoms["viewer"] = geom_rows(viewer.handle.user_scn, 0)
        video = FrameRenderer(model, 320, 240)
        overlay = decorations.measure(q_from_qpos(viewer.data.qpos), tick.t)
        video.render(viewer.data.qpos, lambda s: decorations.draw(s, overlay))
        scene = video.renderer.scene
        geoms["video"] = geom_rows(scene, scene.ngeom - len(geoms["viewer"]))
        video.close()
    if tick.index == close_at:
        viewer.handle.close()  # what the window's close button does

try:
    result = run_scenario(scenario, robot, on_tick=[viewer, user])
finally:
    viewer.close()
write_outputs(result, out / "results")
(out / "viewer.json").write_text(json.dumps({"shown": shown, "geoms": geoms,
                                             "stopped_by": result.log.stopped_by,
                                             "closed_at": viewer.closed_at}))
'''


@pytest.fixture(scope="module")
def display():
    with virtual_display() as name:
        yield name


@pytest.fixture(scope="module")
def viewer_run(display, tmp_path_factory):
    """The driver above: ca_single_tb with the real viewer, a screenshot at tick 60,
    the window closed at tick 150 of 300."""
    out = tmp_path_factory.mktemp("viewer")
    done = subprocess.run([sys.executable, "-c", DRIVER, str(out), "150", "60", str(SCENARIO)],
                          env=display_env(display), capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]  # no crash at exit either
    return out, json.loads((out / "viewer.json").read_text())


def test_real_viewer_is_given_the_simulated_states(viewer_run):
    from usm_qp.scenarios import load_results

    out, record = viewer_run
    logged = load_results(out / "results").arrays["q"]
    assert len(record["shown"]) >= 3
    for k, qpos in record["shown"]:
        if k + 1 < len(logged):
            assert np.array_equal(np.array(qpos), qpos_from_q(logged[k + 1]))


def test_closing_the_window_ends_the_run_cleanly_with_results(viewer_run):
    from usm_qp.scenarios import load_results

    out, record = viewer_run
    results = load_results(out / "results")
    assert record["stopped_by"] == "viewer"
    assert len(results.arrays["t"]) == 152  # the close at tick 150, seen at tick 151
    assert record["closed_at"] == pytest.approx(1.52, abs=1e-9)
    assert np.isfinite(results.arrays["q"]).all()
    assert results.metrics["duration_s"] == pytest.approx(1.51, abs=0.011)


def test_viewer_and_video_draw_the_same_geoms(viewer_run):
    """The decorations in the viewer's user_scn equal those the video renderer adds
    (path, goal, CAP spheres, distance lines: type, position, size, colour)."""
    _, record = viewer_run
    viewer, video = record["geoms"]["viewer"], record["geoms"]["video"]
    assert len(viewer) == 1 + 3 + 3  # goal, three CAP spheres, three distance lines
    np.testing.assert_allclose(np.array(viewer), np.array(video), rtol=0, atol=1e-9)


def test_screenshot_of_the_live_viewer_shows_the_decorations(viewer_run):
    """The grabbed screen (window 2/3 of it, top left) shows the obstacle and the
    translucent blue CAP spheres; the captions are white text at the top left."""
    from PIL import Image

    out, _ = viewer_run
    shot = np.asarray(Image.open(out / "shot.png").convert("RGB")).astype(int)
    assert shot.shape == (SCREEN[1], SCREEN[0], 3)
    window = shot[: 2 * SCREEN[1] // 3, : 2 * SCREEN[0] // 3]
    r, b = window[..., 0], window[..., 2]
    spheres = (b > r + 40) & (b > 70)
    assert spheres.sum() > 2000
    captions = window[:100, :200].min(axis=2) > 200
    assert captions.sum() > 100
    assert shot[2 * SCREEN[1] // 3 + 10:].max() < 30  # nothing drawn outside the window


CLI_DRIVER = r'''
import sys
from usm_qp.reports import viewer

show_tick = viewer.LiveViewer.__call__

def closed_at_tick_80(self, tick):  # the window's close button, pressed mid-run
    if tick.index == 80:
        self.handle.close()
    return show_tick(self, tick)

viewer.LiveViewer.__call__ = closed_at_tick_80
from usm_qp.cli import main
sys.exit(main(sys.argv[1:]))
'''


def test_cli_viewer_closed_mid_run_writes_the_results_so_far(display, tmp_path):
    """``usm-qp run --viewer --video`` with MUJOCO_GL unset, on Xvfb, the window closed
    at tick 80 of 200: exit 0, one line saying so, the folder holds the 81 ticks run
    and a video of them (frames at t = 0.01, 0.11, ..., 0.81 s)."""
    import imageio_ffmpeg

    from usm_qp.scenarios import load_results

    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-c", CLI_DRIVER, "run", str(SCENARIO), "--viewer",
                           "--speed", "4", "--video", "--set", "duration_s=2", "--out",
                           str(out)], env=display_env(display), capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "usm-qp: viewer closed at t = 0.81 s" in done.stderr
    assert len(load_results(out).arrays["t"]) == 81
    assert imageio_ffmpeg.count_frames_and_secs(str(out / "video.mp4"))[0] == 9


@pytest.mark.parametrize("speed", [0, -1.0, float("inf"), "fast", True])
def test_viewer_speed_must_be_a_positive_number(mj_model, speed, monkeypatch):
    """Refused before any window is opened (so also on a headless machine)."""
    from usm_qp.errors import ParameterError
    from usm_qp.reports.viewer import LiveViewer

    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(ParameterError, match="speed"):
        LiveViewer(mj_model, speed=speed)


@pytest.mark.parametrize(("kwargs", "error", "match"), [
    ({"robot": "eely"}, "ParameterError", "robot must be a usm_qp.Robot"),
    ({"caps": ("cap_e",)}, "ParameterError", "World"),
    ({"radius": 0.0}, "ParameterError", "radius must be > 0"),
    ({"goal": [1.0, 2.0]}, "ParameterError", "goal must have 3 numbers"),
    ({"waypoints": [[0, 0, 0], [0, 0, 0]]}, "GuidanceError", "same point"),
    ({"waypoints": [[0, 0, np.nan], [1, 0, 0]]}, "ParameterError", "NaN or inf"),
])
def test_decorations_refuse_bad_input(robot, kwargs, error, match):
    from usm_qp import errors
    from usm_qp.reports.decorations import Decorations

    with pytest.raises(getattr(errors, error), match=match):
        Decorations(**({"robot": robot} | kwargs))


def test_decorations_refuse_an_unknown_cap(robot):
    from usm_qp.collision import World
    from usm_qp.errors import FrameNotFound
    from usm_qp.paths import SCENES_DIR
    from usm_qp.reports.decorations import Decorations

    with pytest.raises(FrameNotFound, match="cap_x"):
        Decorations(robot, world=World.from_mjcf(SCENES_DIR / "single_cylinder.xml"),
                    caps=("cap_x",))
