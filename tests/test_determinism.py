"""The same scenario twice gives bit-identical metrics.json and time series (timings
excluded): no hidden randomness, no state carried between runs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from usm_qp.cli import main
from usm_qp.paths import TASKS_DIR

TIMING_KEYS = {"realtime_factor", "controller_time_us", "peak_rss_mb",
               "provenance"}  # provenance: the command line (its --out) and the time


def _run(tmp_path, name: str, tag: str, extra: list[str]) -> tuple[dict, dict]:
    out = tmp_path / tag
    assert main(["run", str(TASKS_DIR / f"{name}.toml"), "--out", str(out), *extra]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    series = dict(np.load(out / "timeseries.npz"))
    return metrics, series


@pytest.mark.parametrize(("name", "extra"), [
    ("ca_single_tb", ["--resolution", "hqp", "--set", "duration_s=6.0"]),
    ("pf_waypoints_cc_on", ["--set", "duration_s=6.0"]),
])
def test_same_scenario_twice_is_bit_identical(tmp_path, name, extra):
    first, series_a = _run(tmp_path, name, "a", extra)
    second, series_b = _run(tmp_path, name, "b", extra)
    for key in TIMING_KEYS:
        first.pop(key), second.pop(key)
    assert json.dumps(first, sort_keys=True) == json.dumps(second, sort_keys=True)
    for key in ("q", "zeta", "thrust", "tau_c"):
        assert np.array_equal(series_a[key], series_b[key], equal_nan=True), key
