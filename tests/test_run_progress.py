"""The progress bar of ``usm-qp run``: on a terminal only, through the on-tick hook."""

from __future__ import annotations

import io

from usm_qp.paths import TASKS_DIR
from usm_qp.reports.progress import RunProgress
from usm_qp.scenarios import load_scenario, run_scenario


class Terminal(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def _run(progress: RunProgress):
    scenario = load_scenario(TASKS_DIR / "surge.toml", sets=["duration_s=2"])
    log = run_scenario(scenario, on_tick=progress).log
    progress.close()
    return log


def test_progress_bar_on_a_terminal_reaches_the_simulated_duration():
    terminal = Terminal()
    log = _run(RunProgress(2.0, "surge", terminal, delay_s=0.0, every_s=0.5))
    text = terminal.getvalue()
    assert "surge: 100%" in text and "2.0/2.0 s simulated" in text
    assert log.stopped_by is None  # a progress bar never stops a run


def test_no_progress_output_off_a_terminal():
    pipe = io.StringIO()
    _run(RunProgress(2.0, "surge", pipe, delay_s=0.0))
    assert pipe.getvalue() == ""


def test_short_runs_show_no_bar():
    """tqdm's delay: a run that ends within delay_s prints nothing, even on a terminal."""
    terminal = Terminal()
    _run(RunProgress(2.0, "surge", terminal, delay_s=600.0))
    assert terminal.getvalue() == ""
