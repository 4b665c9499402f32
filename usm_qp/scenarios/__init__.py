"""Scenarios: TOML loading and validation, the registry of control modes, building and
running them, metrics, plots and results folders."""

from usm_qp.scenarios.config import Scenario
from usm_qp.scenarios.loading import load_scenario
from usm_qp.scenarios.modes import register_control_mode
from usm_qp.scenarios.results import RunRecord, load_results, rerun_scenario, write_outputs
from usm_qp.scenarios.runner import ScenarioResult, run_scenario

__all__ = ["RunRecord", "Scenario", "ScenarioResult", "load_results", "load_scenario",
           "register_control_mode", "rerun_scenario", "run_scenario", "write_outputs"]
