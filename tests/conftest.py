"""Shared fixtures: the Eely robot on Pinocchio and MuJoCo, and seeded generators."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering on the CPU; before mujoco

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from usm_qp import DEFAULT_ROBOT, Robot  # noqa: E402


@pytest.fixture(scope="session")
def robot() -> Robot:
    return Robot.from_mjcf(DEFAULT_ROBOT)


@pytest.fixture(scope="session")
def mj_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(DEFAULT_ROBOT))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20181)


def pytest_terminal_summary(terminalreporter):
    """Report how many bad-input cases the fuzzed CLI corpus and the property test of the
    Python API tried (tests/test_bad_input_corpus.py, tests/api_fuzz.py)."""
    import sys

    corpus = sys.modules.get("test_bad_input_corpus") or sys.modules.get(
        "tests.test_bad_input_corpus")
    cases = getattr(corpus, "CASES", None)
    if cases and cases["tried"]:
        terminalreporter.write_line(
            f"bad-input corpus: {cases['tried']} cases tried, {cases['exit_2']} refused with "
            f"exit 2 and one line, {cases['exit_0']} valid and run to completion")
    api = getattr(sys.modules.get("api_fuzz"), "TALLY", None)
    if api and api["tried"]:
        categories = ", ".join(f"{k.split(':')[1]} {v}" for k, v in sorted(api.items())
                               if k.startswith("refused:"))
        terminalreporter.write_line(
            f"public API property test: {api['tried']} cases tried, {api['refused']} refused "
            f"with a UsmQpError naming the argument ({categories}), {api['valid']} valid and "
            f"accepted; {api['tried'] - api['refused'] - api['valid']} otherwise (the known "
            "failures, marked xfail)")
