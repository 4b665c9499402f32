"""``usm-qp bench --plan --estimate-from``: the estimated wall time follows the earlier
rows' costs (fixed part + simulated seconds at their realtime factor), the runs' ends,
the scaling by full-length runs and the local pool's order, each checked by hand; bad
input is one line."""

from __future__ import annotations

import json

import pytest

from usm_qp.bench import plan
from usm_qp.bench.estimate import estimate_bench
from usm_qp.cli import main
from usm_qp.errors import ParameterError


def _earlier_rows() -> list[dict]:
    """station_keeping's two runs, measured ending at 30 s of their 60 (drift: none)."""
    base = {"scenario": "station_keeping", "resolution": "-", "status": "ok",
            "duration_s": 30.0, "duration_cap_s": 60.0}
    return [base | {"allocation": "pinv", "backend": "-", "realtime_factor": 10.0,
                    "wall_s": 4.0},  # 1 s fixed + 30 s / 10
            base | {"allocation": "qp", "backend": "daqp", "realtime_factor": 5.0,
                    "wall_s": 8.0}]  # 2 s fixed + 30 s / 5


def test_the_estimate_follows_the_earlier_rows_and_the_pools_order(tmp_path, capsys):
    jobs = plan(scenarios=["station_keeping", "drift"], backends=["daqp"])
    assert [(j.scenario, j.allocation, j.simulated_s) for j in jobs] == [
        ("station_keeping", "pinv", 60.0), ("station_keeping", "qp", 60.0), ("drift", "-", 60.0)]
    # by hand: station keeping ends at 30 s: 1 + 3 = 4 s and 2 + 6 = 8 s; drift has no row
    # of its own: the median fixed part 1.5 s and realtime factor 7.5 over its 60 s = 9.5 s;
    # two workers take 4 and 8, drift goes to the first free one: 4 + 9.5 = 13.5 s
    two = estimate_bench(jobs, _earlier_rows(), workers=2)
    assert (two.wall_s, two.run_s, two.runs, two.unmatched) == (13.5, 21.5, 3, 1)
    assert estimate_bench(jobs, _earlier_rows(), workers=1).wall_s == 21.5
    path = tmp_path / "bench.json"
    path.write_text(json.dumps({"rows": _earlier_rows()}))
    assert main(["bench", "--plan", "--scenario", "station_keeping", "--scenario", "drift",
                 "--backend", "daqp", "--workers", "2", "--estimate-from", str(path)]) == 0
    assert ("estimated wall time: 0.2 min with 2 workers (3 runs, 0.4 min of run time; "
            "1 without an earlier row of their own)") in capsys.readouterr().out


def test_the_estimate_scales_short_runs_by_their_scenarios_full_length_ones():
    jobs = plan(scenarios=["station_keeping", "drift"], backends=["daqp"])
    short = {"scenario": "station_keeping", "resolution": "-", "status": "ok",
             "duration_s": 10.0, "duration_cap_s": 10.0}
    rows = [short | {"allocation": "pinv", "backend": "-", "realtime_factor": 10.0,
                     "wall_s": 1.5},  # 0.5 s fixed + 10 s / 10
            short | {"allocation": "qp", "backend": "daqp", "realtime_factor": 5.0,
                     "wall_s": 3.0},  # 1 s fixed + 10 s / 5
            _earlier_rows()[0]]  # pinv at full length: 4 s where its short twin says 3.5
    # by hand: station keeping ends at 30 s; every short cost scaled by 4 / 3.5: pinv
    # (0.5 + 3) * 8/7 = 4, qp (1 + 6) * 8/7 = 8; drift from the short costs' medians,
    # unscaled: 0.75 + 60 / 7.5 = 8.75; on two workers 4 + 8.75 = 12.75
    estimate = estimate_bench(jobs, rows, workers=2)
    assert estimate.wall_s == pytest.approx(12.75) and estimate.run_s == pytest.approx(20.75)


def test_estimate_bad_input_is_one_line(tmp_path, capsys):
    plan_args = ["bench", "--plan", "--scenario", "drift", "--estimate-from"]
    (tmp_path / "junk.json").write_text("[1, 2")
    for path, said in ((tmp_path / "none.json", "cannot read"),
                       (tmp_path / "junk.json", "is not a bench.json")):
        assert main([*plan_args, str(path)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and said in err and str(path) in err
    assert main(["bench", "--scenario", "drift", "--estimate-from", str(tmp_path / "x.json"),
                 "--out", str(tmp_path / "out")]) == 2
    assert "--estimate-from goes with --plan" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    jobs = plan(scenarios=["drift"])
    with pytest.raises(ParameterError, match="no finished run"):
        estimate_bench(jobs, [{"status": "failed: x"}], workers=2)
    with pytest.raises(ParameterError, match="workers must be >= 1"):
        estimate_bench(jobs, _earlier_rows(), workers=0)
