"""``usm-qp run``: outputs on success; one line and exit 2 on bad input or divergence."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest

from usm_qp.cli import main
from usm_qp.paths import TASKS_DIR

DRIFT = (TASKS_DIR / "drift.toml").read_text()


def _scenario(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


def _bad(capsys, tmp_path, argv):
    out = tmp_path / "out"
    code = main(["run", *argv, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("usm-qp: error: ")
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith((".out", "out"))]
    return err


def test_run_writes_metrics_timeseries_and_plots(tmp_path, capsys):
    path = _scenario(tmp_path, DRIFT.replace("duration_s = 60.0", "duration_s = 1.0"))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--allocation", "qp"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("duration_s", "realtime_factor", "controller_time_us", "thrust_integral",
                "saturation_fraction", "peak_rss_mb", "depth_drift_m", "final_roll_deg"):
        assert key in metrics
    assert set(metrics["controller_time_us"]["split"]) == {
        "kinematics", "collision", "solve", "allocation"}
    for name in ("timeseries.npz", "trajectory.png", "velocities.png", "thrust.png"):
        assert (out / name).stat().st_size > 0
    assert "wrote" in capsys.readouterr().out


def test_unknown_key(tmp_path, capsys):
    path = _scenario(tmp_path, DRIFT.replace("[control]", "[control]\nspeed = 3"))
    err = _bad(capsys, tmp_path, [str(path)])
    assert "case.toml" in err and "[control] speed" in err and "unknown key" in err


def test_wrong_type(tmp_path, capsys):
    path = _scenario(tmp_path, DRIFT.replace("duration_s = 60.0", 'duration_s = "long"'))
    err = _bad(capsys, tmp_path, [str(path)])
    assert re.search(r"case\.toml:\d+: duration_s: input should be a valid number", err)
    line = int(err.split("case.toml:")[1].split(":")[0])
    assert 'duration_s = "long"' in path.read_text().splitlines()[line - 1]


def test_wrong_length(tmp_path, capsys):
    path = _scenario(tmp_path, DRIFT.replace("rpy_deg = [30.0, 0.0, 0.0]", "rpy_deg = [30.0]"))
    err = _bad(capsys, tmp_path, [str(path)])
    assert "[initial] rpy_deg" in err


def test_missing_file(tmp_path, capsys):
    err = _bad(capsys, tmp_path, [str(tmp_path / "nope.toml")])
    assert "nope.toml" in err and "not found" in err


def test_missing_robot_file(tmp_path, capsys):
    path = _scenario(tmp_path, 'robot = "robots/nope.xml"\n' + DRIFT)
    err = _bad(capsys, tmp_path, [str(path)])
    assert "robot" in err and "not found" in err


def test_unknown_solver(tmp_path, capsys):
    err = _bad(capsys, tmp_path, [str(TASKS_DIR / "station_keeping.toml"), "--solver", "nosuch"])
    assert "--solver" in err and "nosuch" in err and "daqp" in err


def test_malformed_toml(tmp_path, capsys):
    path = _scenario(tmp_path, "name = [unclosed")
    assert "malformed TOML" in _bad(capsys, tmp_path, [str(path)])


def test_divergence_is_reported(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to ./MUJOCO_LOG.TXT
    text = DRIFT + "\n[current]\nvelocity = [1e9, 0.0, 0.0]\n"
    path = _scenario(tmp_path, text)
    err = _bad(capsys, tmp_path, [str(path)])
    assert "diverged at t =" in err


@pytest.mark.parametrize("flag", ["--allocation", "--resolution"])
def test_bad_choice_is_one_line(tmp_path, capsys, flag):
    with pytest.raises(SystemExit) as exit_info:
        main(["run", str(TASKS_DIR / "drift.toml"), flag, "nonsense", "--out",
              str(tmp_path / "out")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "invalid choice" in err
    assert not (tmp_path / "out").exists()


def test_out_of_range_value_names_key_and_line(tmp_path, capsys):
    path = _scenario(tmp_path, DRIFT.replace("physics_hz = 500.0", "physics_hz = 50.0"))
    err = _bad(capsys, tmp_path, [str(path)])
    assert re.search(r"case\.toml:\d+: \[simulation\] physics_hz: input should be greater "
                     r"than or equal to 500", err)


def test_nan_value_is_refused(tmp_path, capsys):
    path = _scenario(tmp_path, DRIFT.replace("rpy_deg = [30.0, 0.0, 0.0]",
                                             "rpy_deg = [nan, 0.0, 0.0]"))
    assert "finite number" in _bad(capsys, tmp_path, [str(path)])


def test_unknown_scenario(tmp_path, capsys):
    err = _bad(capsys, tmp_path, ["tasks/no_such_scenario.toml"])
    assert "no_such_scenario.toml: scenario file not found" in err


def test_set_override_is_validated_like_the_file(tmp_path, capsys):
    err = _bad(capsys, tmp_path, [str(TASKS_DIR / "drift.toml"), "--set",
                                  "simulation.control_hz=-1"])
    assert "--set simulation.control_hz: input should be greater than 0" in err
    err = _bad(capsys, tmp_path, [str(TASKS_DIR / "drift.toml"), "--set", "control.spin=1"])
    assert "--set control.spin: unknown key" in err


def test_set_override_changes_the_run(tmp_path):
    out = tmp_path / "out"
    assert main(["run", str(TASKS_DIR / "drift.toml"), "--out", str(out),
                 "--set", "duration_s=0.5"]) == 0
    assert json.loads((out / "metrics.json").read_text())["duration_s"] == 0.5


def test_unwritable_output_folder(tmp_path, capsys):
    # /proc refuses new files even to root, who ignores permission bits elsewhere
    locked = Path("/proc/usm-qp-out") if os.geteuid() == 0 else tmp_path / "locked" / "out"
    if os.geteuid() != 0:
        locked.parent.mkdir(mode=0o500)
    code = main(["run", str(TASKS_DIR / "drift.toml"), "--out", str(locked)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "not writable" in err
    assert not locked.exists()


def test_output_path_that_is_a_file(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code = main(["run", str(TASKS_DIR / "drift.toml"), "--out", str(blocker)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "not a folder" in err
    assert blocker.read_text() == "x"  # nothing lost


def test_scenario_reference_is_current():
    PROJECT_ROOT = Path(__file__).resolve().parents[1]
    from usm_qp.scenarios.loading import schema_markdown

    committed = (PROJECT_ROOT / "docs" / "scenario_reference.md").read_text()
    assert committed == schema_markdown(), "run: python -m usm_qp.scenarios.reference"


def test_every_shipped_scenario_validates():
    from usm_qp.scenarios import load_scenario

    files = sorted(TASKS_DIR.glob("*.toml"))
    assert len(files) >= 14
    for path in files:
        assert load_scenario(path).name == path.stem


@pytest.mark.parametrize(("name", "sets", "expected"), [
    ("pf_waypoints_cc_on", ['guidance.path=""', "guidance.waypoints=[[0.0, 0.0, -5.0]]"],
     "at least two waypoints"),
    ("pf_waypoints_cc_on", ['guidance.path=""',
                            "guidance.waypoints=[[0, 0, -5], [4, 0, -5], [4, 0, -5]]"],
     "waypoints 1 and 2 are the same point"),
    ("pf_waypoints_cc_on", ["guidance.lookahead=0"], "guidance.lookahead: input should be "
                                                     "greater than 0"),
    ("ca_single_tb", ["avoidance.goal=[6.0, 0.0, 0.0]"], "lies inside obstacle "
                                                        "'obstacle_cylinder'"),
])
def test_guided_bad_input_before_the_simulation(tmp_path, capsys, name, sets, expected):
    argv = [str(TASKS_DIR / f"{name}.toml")]
    for item in sets:
        argv += ["--set", item]
    assert expected in _bad(capsys, tmp_path, argv)
