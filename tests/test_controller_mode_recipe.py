"""docs/architecture.md, "Add a controller mode", done as the recipe says.

A small controller (one body wrench, allocated every tick) is written against the
controller protocol, registered as ``[control] mode = "constant_wrench"`` and run from a
scenario file through the command line. The run's commanded thrust equals the allocation
of that wrench computed independently, and its metrics come from the controller's
``diagnostics()`` record.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from usm_qp.control.allocation import ThrustAllocator
from usm_qp.control.controllers import Controller, ControlOutput
from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios.loading import load_scenario, schema_markdown
from usm_qp.scenarios.modes import CONTROL_MODES, register_control_mode
from usm_qp.scenarios.runner import build_allocator, initial_configuration, load_robot

WRENCH = np.array([30.0, 0.0, 5.0, 0.0, 0.0, 1.0])  # [N, N m] body frame


class ConstantWrench(Controller):
    """Step 1: the controller. One body wrench [N, N m], allocated every tick; joints
    held at ``joint_ref`` [rad]."""

    def __init__(self, robot, wrench, allocator: ThrustAllocator, joint_ref):
        self.robot, self.wrench = robot, np.asarray(wrench, dtype=float)
        self.allocator, self.joint_ref = allocator, np.asarray(joint_ref, dtype=float)

    def __call__(self, q, zeta, t, dt) -> ControlOutput:
        result = self.allocator.allocate(self.robot.thruster_matrix(q), self.wrench)
        return ControlOutput(result.u, joint_ref=self.joint_ref, tau_c=self.wrench,
                             allocation=result)

    def diagnostics(self) -> dict:
        return super().diagnostics() | {"wrench": self.wrench.tolist()}


def build_constant_wrench(robot, scenario, q0) -> ConstantWrench:
    """Step 2: the builder, from the scenario's tables (here ``[allocation]``)."""
    return ConstantWrench(robot, WRENCH, build_allocator(scenario, robot), q0[7:])


@pytest.fixture
def mode():
    """Step 3: registration (and, for the test, removal afterwards)."""
    registered = register_control_mode("constant_wrench", build_constant_wrench,
                                       "one body wrench, allocated every tick")
    yield registered
    del CONTROL_MODES["constant_wrench"]


def test_a_registered_mode_runs_from_a_scenario_file(mode, tmp_path, capsys):
    from usm_qp.cli import main

    text = (TASKS_DIR / "drift.toml").read_text().replace('mode = "none"',
                                                          'mode = "constant_wrench"')
    text = text.replace("duration_s = 60.0", "duration_s = 1.0")
    text += '\n[allocation]\nmethod = "qp"\n'
    path = tmp_path / "wrench.toml"  # step 4: a scenario names the mode
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 0, capsys.readouterr().err
    log = np.load(out / "timeseries.npz")
    scenario = load_scenario(path)
    robot = load_robot(scenario)
    q0 = initial_configuration(robot, scenario)
    reference = ThrustAllocator.from_params(scenario.allocation, robot)  # independent
    expected = reference.allocate(robot.thruster_matrix(q0), WRENCH).u
    np.testing.assert_allclose(log["thrust_cmd"][0], expected, atol=1e-9)
    np.testing.assert_allclose(log["tau_c"], np.tile(WRENCH, (len(log["t"]), 1)))
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["solver_fallbacks"]["allocation_count"] == 0  # from diagnostics()
    assert "| `constant_wrench` | one body wrench" in schema_markdown()


def test_an_unregistered_mode_is_refused_with_the_registered_ones(tmp_path):
    from usm_qp.errors import ConfigError

    with pytest.raises(ConfigError, match="--set control.mode: must be one of none, "
                                          "open_loop, station_keeping"):
        load_scenario(TASKS_DIR / "drift.toml", sets=['control.mode="constant_wrench"'])
