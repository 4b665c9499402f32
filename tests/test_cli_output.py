"""What the CLI prints besides its results: a warning is one line (``usm-qp: warning: ...``),
and a reader that closes stdout early (``usm-qp scenarios | head -1``) gets no traceback."""

from __future__ import annotations

import subprocess
import sys
import warnings

from usm_qp.cli import EXIT_BROKEN_PIPE, _one_line_warning, main

USM_QP = [sys.executable, "-m", "usm_qp.cli"]


def test_a_guidance_warning_is_one_line(tmp_path):
    done = subprocess.run([*USM_QP, "run", "pf_waypoints_cc_off", "--set", "duration_s=0.05",
                           "--set", "guidance.switch_distance=50", "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stderr.splitlines()
    warned = [line for line in lines if "switch_distance 50 m is too long" in line]
    assert len(warned) == 1 and warned[0].startswith("usm-qp: warning: switch_distance 50 m")
    assert not any("GuidanceWarning" in line or "warnings.warn" in line for line in lines)


def test_warnings_format_and_the_hook_is_given_back(capsys):
    class Foreign(UserWarning):
        pass

    _one_line_warning(UserWarning("two\n  lines"), Foreign, "x.py", 3)
    assert capsys.readouterr().err == "usm-qp: warning: two lines (Foreign)\n"
    before = warnings.showwarning
    assert main(["scenarios"]) == 0
    assert warnings.showwarning is before  # the override lives inside main only


def test_a_closed_stdout_pipe_ends_quietly_with_141():
    proc = subprocess.Popen([*USM_QP, "scenarios"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader is gone before the first line is written
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == EXIT_BROKEN_PIPE == 141
    assert err == ""  # no traceback, no "Exception ignored" at exit
