"""Compilation before the timed loop: the warm-up changes no result, and on a cold
kernel cache every compilation happens before the loop, announced by one line."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from usm_qp.control.controllers import Controller
from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario, run_scenario
from usm_qp.simulation.simulator import Simulator

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name, resolution", [("ca_single_tb", "hqp"),
                                              ("ca_single_tb", "srmtp"),
                                              ("pf_waypoints_cc_on", "srmtp"),
                                              ("station_keeping", "srmtp")])
def test_warm_up_changes_no_result(monkeypatch, name, resolution):
    """The same run with and without the controller's and simulator's warm-up: the
    same trajectory and commands to the bit (the warm-up ticks a copy, which shares the
    robot and the world but no state)."""
    scenario = load_scenario(TASKS_DIR / f"{name}.toml").replace(resolution=resolution,
                                                                   duration_s=1.5)
    if name.startswith("ca_"):  # start beside the obstacle: dampers and CA tasks act
        scenario = scenario.replace(initial=scenario.initial.replace(position=(3.5, 0.4, 0.0)))
    warm = run_scenario(scenario).log
    monkeypatch.setattr(Controller, "warm_up", lambda self, *args: None)
    monkeypatch.setattr(Simulator, "warm_up", lambda self: None)
    cold = run_scenario(scenario).log
    for series in ("q", "zeta", "thrust_cmd", "tau_c", "V_r"):
        np.testing.assert_array_equal(getattr(warm, series), getattr(cold, series))


COLD_RUN = textwrap.dedent("""
    import time
    from numba.core import event
    from usm_qp.paths import TASKS_DIR
    from usm_qp.scenarios import load_scenario, run_scenario
    import usm_qp.simulation.runner as runner

    compiles, warmed = [], []

    class Record(event.Listener):
        def on_start(self, e):
            compiles.append(time.perf_counter())

        def on_end(self, e):
            pass

    warm_up = runner._warm_up

    def timed_warm_up(*args):
        warm_up(*args)
        warmed.append(time.perf_counter())

    runner._warm_up = timed_warm_up
    s = load_scenario(TASKS_DIR / "station_keeping.toml").replace(duration_s=0.3)
    with event.install_listener("numba:compile", Record()):
        result = run_scenario(s)
    print("COMPILES", len(compiles), "AFTER_WARM_UP", sum(t > warmed[0] for t in compiles))
""")


def test_cold_cache_compiles_before_the_loop_with_one_notice(tmp_path):
    """A fresh process with an empty NUMBA_CACHE_DIR: numba compiles (so the cache was
    really cold), all of it before the timed loop, and the notice is one line on stderr;
    a second process on the now warm cache compiles nothing and prints nothing."""
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "numba"), "PATH": "/usr/bin:/bin"}
    runs = [subprocess.run([sys.executable, "-c", COLD_RUN], capture_output=True, text=True,
                           env=env, cwd=ROOT, timeout=600) for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr
    cold, warm = (r.stdout.split("COMPILES")[1].split() for r in runs)
    assert int(cold[0]) > 0 and int(cold[2]) == 0  # compiled, none of it in the loop
    assert int(warm[0]) == 0  # the cache serves the second process
    notices = [line for line in runs[0].stderr.splitlines() if "compiling" in line]
    assert len(notices) == 1 and notices[0].rstrip().endswith("s)")
    assert "compiling" not in runs[1].stderr
