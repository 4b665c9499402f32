"""A fuzzed corpus of bad scenario files and CLI arguments.

Every case ends with exit status 0 and complete outputs, or exit status 2 with exactly
one line on stderr and no output folder (nor a temporary one) left behind; never a
traceback. Mutations: truncated TOML, wrong types, NaN/inf, huge values, unknown keys,
frames and solvers, empty stacks, duplicate waypoints, and bad CLI arguments. Scenario
durations are cut to 0.05 s first, so the cases that happen to be valid run quickly.
The number of cases tried is printed in pytest's terminal summary (tests/conftest.py).
"""

from __future__ import annotations

import re
import shutil

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from usm_qp.cli import main
from usm_qp.paths import ROBOTS_DIR, TASKS_DIR

BASES = {p.stem: re.sub(r"(?m)^duration_s = .*$", "duration_s = 0.05", p.read_text())
         for p in sorted(TASKS_DIR.glob("*.toml"))}
BAD_VALUES = ["nan", "inf", "-inf", "1e308", "-1e308", '"text"', "true", "[]", "-1", "0",
              "[1.0, 2.0]", '["cap_x"]', "{ a = 1 }", '""']
CASES = {"tried": 0, "exit_0": 0, "exit_2": 0}


def _value_lines(text: str) -> list[int]:
    return [i for i, line in enumerate(text.splitlines())
            if "=" in line and not line.lstrip().startswith(("#", "["))]


@st.composite
def scenario_texts(draw):
    name = draw(st.sampled_from(sorted(BASES)))
    text = BASES[name]
    kind = draw(st.sampled_from(["truncate", "value", "unknown_key", "solver", "points",
                                 "waypoints"]))
    lines = text.splitlines()
    if kind == "truncate":
        return text[: draw(st.integers(0, len(text) - 1))]
    if kind == "value":
        i = draw(st.sampled_from(_value_lines(text)))
        key = lines[i].split("=")[0]
        value = draw(st.sampled_from(BAD_VALUES) | st.floats(allow_nan=True).map(repr))
        lines[i] = f"{key}= {value}"
    elif kind == "unknown_key":
        i = draw(st.integers(0, len(lines)))
        lines.insert(i, f"{draw(st.sampled_from(['speed', 'kp2', 'frame']))} = 1.0")
    elif kind == "solver":
        lines.append(f'resolution_solver = "{draw(st.sampled_from(["nope", "", "DAQP"]))}"')
    elif kind == "points":
        points = draw(st.sampled_from(['[]', '["cap_x"]', '["base", "cap_e"]', '["module_9"]']))
        lines += ["[avoidance]", f"points = {points}"] if "[avoidance]" not in text else []
        lines = [f"points = {points}" if ln.startswith("points =") else ln for ln in lines]
    else:
        lines = [ln for ln in lines if not ln.startswith(("path =", "waypoints ="))]
        lines += ["", "[guidance]"] if "[guidance]" not in text else []
        at = lines.index("[guidance]") + 1
        lines.insert(at, "waypoints = [[0.0, 0.0, -5.0], [5.0, 0.0, -5.0], [5.0, 0.0, -5.0]]")
    return "\n".join(lines) + "\n"


CLI_EXTRAS = st.sampled_from([
    [], ["--resolution", "hqp"], ["--solver", "nope"], ["--allocation", "magic"],
    ["--set", "novalue"], ["--set", "control.nope=1"], ["--set", "avoidance.radius=-2"],
    ["--resolution"], ["--set", "guidance.lookahead=0"], ["--set", "duration_s=nan"],
    ["--set", "faults.thrusters=[1]", "--set", "faults.time_s=100.0"],  # fault after the end
    ["--set", "faults.thrusters=[9]"], ["--set", "faults.mode=\"broken\""],
    ["--set", "guidance.stop_at_end=false"],
])


def _check_case(tmp, text: str, extra: list[str], capsys) -> None:
    (tmp / "tasks").mkdir()  # beside a robots/ link, as in the package: ../robots/... resolves
    (tmp / "robots").symlink_to(ROBOTS_DIR, target_is_directory=True)
    path = tmp / "tasks" / "case.toml"
    path.write_text(text)
    out = tmp / "out"
    try:
        code = main(["run", str(path), "--out", str(out), *extra])
    except SystemExit as e:  # argparse
        code = e.code
    err = capsys.readouterr().err
    CASES["tried"] += 1
    assert "Traceback" not in err
    assert code in (0, 2), (code, err)
    if code == 2:
        CASES["exit_2"] += 1
        assert err.count("\n") == 1 and err.startswith("usm-qp: error: "), err
        assert not out.exists()
    else:
        CASES["exit_0"] += 1
        assert (out / "metrics.json").is_file() and (out / "timeseries.npz").is_file()
    assert not [p for p in tmp.iterdir() if p.name.startswith(".out.")]  # no temp folders


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(text=scenario_texts(), extra=CLI_EXTRAS)
def test_bad_input_corpus(tmp_path_factory, capsys, text, extra):
    tmp = tmp_path_factory.mktemp("case")
    try:
        _check_case(tmp, text, extra, capsys)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
