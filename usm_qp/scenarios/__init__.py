"""Scenarios: TOML loading and validation, building and running them, metrics and plots."""

from usm_qp.scenarios.config import Scenario
from usm_qp.scenarios.loading import load_scenario
from usm_qp.scenarios.runner import ScenarioResult, run_scenario, write_outputs

__all__ = ["Scenario", "ScenarioResult", "load_scenario", "run_scenario", "write_outputs"]
