"""metrics.json says why a run ended (``stopped_by``), and Ctrl-C in ``usm-qp run`` ends the
run cleanly with the results so far (a second Ctrl-C interrupts at once)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from usm_qp import DEFAULT_ROBOT, Robot
from usm_qp.cli.run import InterruptStop
from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario, run_scenario
from usm_qp.scenarios.runner import initial_configuration
from usm_qp.simulation.runner import Tick


def _drift(duration_s: float):
    return load_scenario(TASKS_DIR / "drift.toml", sets=(f"duration_s={duration_s}",))


def test_a_run_over_its_whole_duration_is_stopped_by_duration():
    result = run_scenario(_drift(0.1))
    assert len(result.log.t) == 10
    assert result.metrics["stopped_by"] == "duration"


def test_a_callback_that_ends_the_run_is_named():
    class Closer:
        name = "viewer"

        def __call__(self, tick: Tick) -> bool:
            return tick.index == 3

    result = run_scenario(_drift(1.0), on_tick=Closer())
    assert len(result.log.t) == 4
    assert result.metrics["stopped_by"] == "viewer"
    assert result.metrics["duration_s"] == pytest.approx(0.04)


def _end_effector_distances(robot, log, goal) -> np.ndarray:
    return np.array([np.linalg.norm(robot.state(q).position("end_effector") - goal)
                     for q in log.q])


def test_a_goal_reached_is_stopped_by_goal():
    """ca_single_tb with the goal 0.6 m ahead of the end effector: the run ends at the
    first logged state within goal_tolerance of the goal (recomputed here from the log's
    configurations), well before its duration; with stop_at_goal off it runs on."""
    robot = Robot.from_mjcf(DEFAULT_ROBOT)
    base = load_scenario(TASKS_DIR / "ca_single_tb.toml")
    goal = robot.state(initial_configuration(robot, base)).position("end_effector")
    goal = goal + [0.6, 0.0, 0.0]
    sets = ("duration_s=5", f"avoidance.goal=[{goal[0]}, {goal[1]}, {goal[2]}]")
    result = run_scenario(load_scenario(TASKS_DIR / "ca_single_tb.toml", sets=sets), robot)
    assert result.metrics["stopped_by"] == "goal"
    d = _end_effector_distances(robot, result.log, goal)
    tolerance = base.avoidance.goal_tolerance
    assert d[-1] < tolerance and (d[:-1] >= tolerance).all()  # ends at the first arrival
    assert result.log.t[-1] < 4.0
    assert result.metrics["duration_s"] == pytest.approx(result.log.t[-1] + 0.01)
    on = run_scenario(load_scenario(TASKS_DIR / "ca_single_tb.toml", sets=(
        *sets, "duration_s=2", "avoidance.stop_at_goal=false")), robot)
    assert on.metrics["stopped_by"] == "duration" and len(on.log.t) == 200
    assert _end_effector_distances(robot, on.log, goal).min() < tolerance  # it got there


def test_a_path_end_reached_is_stopped_by_path_end():
    """A straight 1 m path ahead of the base (thruster_failure's controller, no fault):
    the run ends at the first logged base position past the last waypoint, along the
    track (x here), before its duration."""
    sets = ("duration_s=30", "guidance.waypoints=[[0.0, 0.0, -10.0], [1.0, 0.0, -10.0]]",
            "faults.thrusters=[]")
    result = run_scenario(load_scenario(TASKS_DIR / "thruster_failure.toml", sets=sets))
    assert result.metrics["stopped_by"] == "path_end"
    along = result.log.q[:, 0]  # the base's position on the path's line, from its start
    assert along[-1] >= 1.0 and (along[:-1] < 1.0).all()
    assert result.log.t[-1] < 20.0 and len(result.log.t) < 3000


def test_first_ctrl_c_asks_to_stop_and_a_second_interrupts_at_once():
    before = signal.getsignal(signal.SIGINT)
    with InterruptStop() as stop:
        assert not stop(Tick(0, 0.01, None, None, None))
        os.kill(os.getpid(), signal.SIGINT)
        assert stop.asked and stop(Tick(1, 0.02, None, None, None)) and stop.at == 0.02
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is before  # the handler is given back


DRIVER = """
import os, signal, sys
import usm_qp.scenarios.runner as runner
from usm_qp.cli import main

original = runner.run_scenario

def with_ctrl_c(scenario, robot=None, on_tick=()):
    def press(tick):  # Ctrl-C while tick 10 runs
        if tick.index == 10:
            os.kill(os.getpid(), signal.SIGINT)
    return original(scenario, robot, on_tick=[*on_tick, press])

runner.run_scenario = with_ctrl_c
sys.exit(main(["run", "drift", "--set", "duration_s=30", "--out", sys.argv[1]]))
"""


def test_ctrl_c_in_usm_qp_run_writes_the_run_so_far(tmp_path):
    out = tmp_path / "drift"
    done = subprocess.run([sys.executable, "-c", DRIVER, str(out)], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 130, done.stderr[-2000:]
    assert "Traceback" not in done.stderr
    assert done.stderr.splitlines()[-1] == ("usm-qp: interrupted at t = 0.12 s; the results "
                                            "hold the run up to then")
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["stopped_by"] == "interrupt"
    assert metrics["duration_s"] == pytest.approx(0.12)  # ticks 0..11: seen at tick 11
