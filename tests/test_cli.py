"""``usm-qp run``: outputs on success; one line and exit 2 on bad input or divergence."""

from __future__ import annotations

import json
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
    assert "case.toml: duration_s: expected a number" in err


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
    assert "[allocation] solver" in err and "nosuch" in err and "daqp" in err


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
