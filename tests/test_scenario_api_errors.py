"""Bad input to the scenarios, bench and robot-generator API (hypothesis).

As tests/test_api_errors.py: one argument at a time is replaced by a bad value (it must
raise the UsmQpError subclass of the table naming the argument) or a valid one (it must
be accepted). Valid runs are short (the drift scenario, 0.02 s simulated), so the calls
that run or plan scenarios stay quick; writing a results folder (plots) is the slow
one and gets few examples.
"""

from __future__ import annotations

import itertools
import tempfile
from pathlib import Path

import numpy as np
from api_fuzz import (
    Arg,
    Case,
    Fresh,
    choice,
    fixed,
    flag,
    instance,
    integer,
    name,
    number,
    property_test,
    vector,
)

from usm_qp import DEFAULT_ROBOT, Robot
from usm_qp.bench import (
    BenchJob,
    bench_markdown,
    bundle_scenario,
    monte_carlo_summary,
    plan,
    plan_markdown,
    plan_monte_carlo,
    plan_scenario,
    plan_scenarios,
    run_bench,
    run_job,
    scenario_use,
    write_bench,
    write_monte_carlo,
)
from usm_qp.errors import (
    ConfigError,
    ModelError,
    ParameterError,
    ResultsError,
    SimulationError,
    SolverNotFound,
)
from usm_qp.kinematics.generator import ThrusterSpec, USMSpec, usm_xml
from usm_qp.paths import ROBOTS_DIR, TASKS_DIR
from usm_qp.scenarios import (
    Scenario,
    load_results,
    load_scenario,
    register_control_mode,
    rerun_scenario,
    run_scenario,
    write_outputs,
)
from usm_qp.scenarios.modes import CONTROL_MODES
from usm_qp.solvers import available_solvers

ROBOT = Robot.from_mjcf(DEFAULT_ROBOT)
DRIFT = TASKS_DIR / "drift.toml"
SCENARIO = load_scenario(DRIFT, sets=["duration_s=0.02"])
RESULT = run_scenario(SCENARIO, ROBOT)
WORK = Path(tempfile.mkdtemp(prefix="usm-qp-api-errors-"))
FOLDER = write_outputs(RESULT, WORK / "drift")  # a results folder to read back
_fresh = itertools.count()
PLANNED = plan_scenario("drift", duration_s=0.02)
JOB = PLANNED.jobs[0]
NOT_A_FOLDER = [None, 1, b"x", WORK / "missing", DRIFT, ROBOTS_DIR]
SOLVERS = available_solvers()
BENCH_NAMES = fixed([1, [1], [None]], [None, [], "daqp", ["daqp"]])


def _out() -> Path:
    return WORK / f"out{next(_fresh)}"


def _restore_modes(call):
    def run(**kwargs):
        saved = dict(CONTROL_MODES)
        try:
            return call(**kwargs)
        finally:
            CONTROL_MODES.clear()
            CONTROL_MODES.update(saved)
    return run


SCENARIOS = [
    Case("Scenario", lambda name, duration_s, resolution, resolution_solver,
         resolution_damping: Scenario(name=name, duration_s=duration_s, resolution=resolution,
                                      resolution_solver=resolution_solver,
                                      resolution_damping=resolution_damping),
         {"name": "probe", "duration_s": 1.0, "resolution": "srmtp",
          "resolution_solver": "daqp", "resolution_damping": 0.05}, {
             "name": Arg(name(), ConfigError, "name"),
             "duration_s": Arg(number(0.01, 100.0, gt=0.0, le=86400.0), ConfigError,
                               "duration_s"),
             "resolution": Arg(choice(["srmtp", "hqp", "weighted"]), ConfigError,
                               "resolution"),
             "resolution_solver": Arg(choice(SOLVERS), ConfigError, "resolution_solver"),
             "resolution_damping": Arg(number(0.0, 1.0, ge=0.0), ConfigError,
                                       "resolution_damping")}),
    Case("Scenario.replace", lambda duration_s: SCENARIO.replace(duration_s=duration_s),
         {"duration_s": 1.0}, {"duration_s": Arg(number(0.01, 100.0, gt=0.0, le=86400.0),
                                                 ConfigError, "duration_s")}),
    Case("Scenario.resolve", SCENARIO.resolve, {"path": "robots/eely.xml"},
         {"path": Arg(fixed([None, 1, b"x", ["a"]], ["a.xml", "../robots/eely.xml"]),
                      ConfigError, "path")}),
    Case("Scenario.config_error", SCENARIO.config_error, {"key": "allocation.u_max",
                                                          "message": "too large"}, {
        "key": Arg(fixed([None, 1, "", ["a"]], ["allocation.u_max", "duration_s"]),
                   ConfigError, "key"),
        "message": Arg(name(), ConfigError, "message")}),
    Case("load_scenario", load_scenario, {"path": DRIFT, "sets": ()}, {
        "path": Arg(fixed([None, 1, "", b"x", WORK / "missing.toml", TASKS_DIR,
                           DEFAULT_ROBOT], [DRIFT, str(DRIFT)]), ConfigError,
                    ("path", "{value}", "{name}")),
        "sets": Arg(fixed(["duration_s=1", [1], ["novalue"], ["control.nope=1"],
                           ["duration_s=-1"], ["duration_s=nan"], None],
                          [(), ["duration_s=0.5"], ("allocation.method=\"qp\"",)]),
                    ConfigError, ("sets", "--set"))}),
    Case("load_scenario(**overrides)", lambda duration_s: load_scenario(
        DRIFT, duration_s=duration_s), {"duration_s": 1.0}, {
        "duration_s": Arg(number(0.01, 100.0, gt=0.0, le=86400.0, optional=True),
                          ConfigError, "duration_s")}),
    Case("run_scenario", run_scenario, {"scenario": SCENARIO, "robot": ROBOT, "on_tick": ()}, {
        "scenario": Arg(instance(SCENARIO, extra_bad=[DRIFT, RESULT]), ConfigError,
                        "scenario"),
        "robot": Arg(instance(ROBOT, optional=True, extra_bad=[DEFAULT_ROBOT]), ConfigError,
                     "robot"),
        "on_tick": Arg(fixed([1, "x", [1], [print, None]], [(), [lambda tick: False]]),
                       SimulationError, "on_tick")}, examples=10),
    Case("write_outputs", write_outputs, {"result": RESULT, "out": Fresh(_out),
                                          "formats": ("npz",), "extra_files": None}, {
        "result": Arg(instance(RESULT, extra_bad=[SCENARIO]), ResultsError, "result"),
        "formats": Arg(fixed(["npz", [], ["xls"], [1], None], [("npz", "csv")]),
                       ResultsError, "formats"),
        "extra_files": Arg(fixed([{"../x": DRIFT}, {"a.txt": WORK / "missing"}, {1: DRIFT},
                                  {".hidden": DRIFT}], [None, {}]), ResultsError,
                           ("extra file", "extra_files"))}, examples=3),
    Case("load_results", load_results, {"folder": FOLDER}, {
        "folder": Arg(fixed(NOT_A_FOLDER, [FOLDER, str(FOLDER)]), ResultsError,
                      ("folder", "{value}"))}, examples=10),
    Case("rerun_scenario", rerun_scenario, {"folder": FOLDER}, {
        "folder": Arg(fixed(NOT_A_FOLDER, [FOLDER, str(FOLDER)]), ResultsError,
                      ("folder", "{value}"))}, examples=10),
    Case("register_control_mode", _restore_modes(register_control_mode), {
        "name": "probe", "build": lambda robot, scenario, q0: None, "description": "x"}, {
        "name": Arg(name(), ConfigError, "name"),
        "build": Arg(instance(print, extra_bad=[{}]), ConfigError, "build"),
        "description": Arg(name(), ConfigError, "description")}),
]

BENCH = [
    Case("plan", plan, {"quick": False, "scenarios": ["drift"], "backends": None,
                        "resolutions": None, "allocations": None, "duration_s": 0.02}, {
        "quick": Arg(flag(), ParameterError, "quick"),
        "scenarios": Arg(fixed([1, [1], ["no_such_scenario"], [DRIFT.parent]],
                               [["drift"], "drift", [str(DRIFT)]]), (ParameterError,
                                                                     ConfigError),
                         "scenario"),
        "backends": Arg(BENCH_NAMES, (ParameterError, SolverNotFound), ("backend", "solver")),
        "resolutions": Arg(fixed([1, ["nope"], [None]], [None, ["srmtp", "hqp"]]),
                           ParameterError, "resolution"),
        "allocations": Arg(fixed([1, ["nope"], "magic"], [None, ["pinv"], "qp"]),
                           ParameterError, "allocation"),
        "duration_s": Arg(number(0.01, 0.05, gt=0.0, optional=True), ParameterError,
                          "duration_s")}, examples=8),
    Case("plan_scenario", plan_scenario, {"name_or_path": "drift", "quick": False,
                                          "backends": None, "duration_s": 0.02}, {
        "name_or_path": Arg(fixed([None, 1, "no_such_scenario", WORK / "missing.toml"],
                                  ["drift", DRIFT, str(DRIFT)]), ConfigError, "scenario"),
        "quick": Arg(flag(), ParameterError, "quick"),
        "backends": Arg(BENCH_NAMES, (ParameterError, SolverNotFound), ("backend", "solver")),
        "duration_s": Arg(number(0.01, 0.05, gt=0.0, optional=True), ParameterError,
                          "duration_s")}, examples=8),
    Case("plan_scenarios", plan_scenarios, {"scenarios": ["drift"], "duration_s": 0.02}, {
        "scenarios": Arg(fixed([1, [1], ["no_such_scenario"]], [["drift"], "drift"]),
                         (ParameterError, ConfigError), "scenario")}, examples=8),
    Case("plan_markdown", plan_markdown, {"planned": [PLANNED], "n_backends": 3}, {
        "planned": Arg(fixed([None, 1, [1], [JOB], PLANNED], [[], [PLANNED]]), ParameterError,
                       "planned"),
        "n_backends": Arg(integer(1, 6, ge=1), ParameterError, "n_backends")}),
    Case("plan_monte_carlo", plan_monte_carlo, {"n": 1, "seed": 0, "methods": None,
                                                "scenario": "ca_monte_carlo",
                                                "duration_s": 0.02}, {
        "n": Arg(integer(1, 2, ge=1), ParameterError, "n"),
        "seed": Arg(integer(0, 5, ge=0), ParameterError, "seed"),
        "methods": Arg(fixed([1, ["nope"], [None], "nope"], [None, ["hqp_caps"], "srmtp_tasks"]),
                       ParameterError, "method"),
        "scenario": Arg(fixed([None, 1, "no_such_scenario"], ["ca_monte_carlo"]), ConfigError,
                        "scenario"),
        "duration_s": Arg(number(0.01, 0.05, gt=0.0, optional=True), ParameterError,
                          "duration_s")}, examples=6),
    Case("monte_carlo_summary", monte_carlo_summary, {"rows": []}, {
        "rows": Arg(fixed([None, 1, [1], [{}], [{"method": "m"}], "rows"],
                          [[], [{"method": "m", "status": "failed: x"}]]), ParameterError,
                    "rows")}),
    Case("bench_markdown", bench_markdown, {"rows": [], "command": "usm-qp bench"}, {
        "rows": Arg(fixed([None, 1, [1], "rows"], [[]]), ParameterError, "rows"),
        "command": Arg(name(), ParameterError, "command")}),
    Case("write_bench", write_bench, {"rows": [], "out": Fresh(_out), "command": "usm-qp bench",
                                      "extra": None, "figures": False}, {
        "rows": Arg(fixed([None, 1, [1], "rows"], [[]]), ParameterError, "rows"),
        "out": Arg(fixed([None, 1, DRIFT], [WORK / "bench"]), ParameterError, "out"),
        "command": Arg(name(), ParameterError, "command"),
        "extra": Arg(fixed([1, ["a"], {"a": 1}, {"../a": "x"}], [None, {}, {"a.md": "x"}]),
                     ParameterError, "extra"),
        "figures": Arg(flag(), ParameterError, "figures")}, examples=6),
    Case("write_monte_carlo", write_monte_carlo, {"rows": [], "out": Fresh(_out),
                                                  "command": "usm-qp bench", "worlds": {}}, {
        "rows": Arg(fixed([None, 1, [1], [{}]], [[]]), ParameterError, "rows"),
        "worlds": Arg(fixed([None, 1, ["a"], {"a.xml": 1}, {"../a.xml": "x"}],
                            [{}, {"field_0.xml": "<mujoco/>"}]), ParameterError, "worlds")},
         examples=6),
    Case("bundle_scenario", bundle_scenario, {"scenario": SCENARIO}, {
        "scenario": Arg(instance(SCENARIO, extra_bad=[DRIFT, "drift"]), ConfigError,
                        "scenario")}),
    Case("ScenarioBundle.materialize", JOB.bundle.materialize, {"folder": Fresh(_out)}, {
        "folder": Arg(fixed([None, 1, b"x", DRIFT], [WORK / "bundles"]), ParameterError,
                      ("folder", "{value}"))}),
    Case("scenario_use", scenario_use, {"scenario": SCENARIO}, {
        "scenario": Arg(instance(SCENARIO, extra_bad=[DRIFT, "drift"]), ConfigError,
                        "scenario")}),
    Case("run_job", run_job, {"job": JOB, "warm_up": False}, {
        "job": Arg(instance(JOB, extra_bad=[PLANNED, SCENARIO]), ParameterError, "job"),
        "warm_up": Arg(flag(), ParameterError, "warm_up")}, examples=8),
    Case("run_bench", run_bench, {"jobs": [JOB], "workers": 1, "dask": None, "stream": None,
                                  "journal": None}, {
        "jobs": Arg(fixed([[], None, 1, [SCENARIO], JOB], [[JOB]]), ParameterError, "jobs"),
        "workers": Arg(integer(1, 1, ge=1), ParameterError, "workers")}, examples=4),
    Case("BenchJob", BenchJob, {"scenario": "drift", "resolution": "-", "allocation": "-",
                                "backend": "-", "bundle": JOB.bundle, "duration_s": 0.02,
                                "sets": (), "method": "", "simulated_s": 0.02}, {
        "scenario": Arg(name(), ParameterError, "scenario"),
        "resolution": Arg(choice(["-", "srmtp", "hqp", "weighted"]), ParameterError,
                          "resolution"),
        "allocation": Arg(choice(["-", "pinv", "qp"]), ParameterError, "allocation"),
        "backend": Arg(choice(["-", *SOLVERS]), (ParameterError, SolverNotFound),
                       ("backend", "solver")),
        "duration_s": Arg(number(0.01, 10.0, gt=0.0, optional=True), ParameterError,
                          "duration_s"),
        "sets": Arg(fixed(["a=1", [1], None], [(), ("duration_s=1",)]), ParameterError, "sets"),
        "simulated_s": Arg(number(0.01, 10.0, gt=0.0), ParameterError, "simulated_s")}),
]

THRUSTER = ThrusterSpec(0, (0.1, 0.0, 0.0), "+x")
SPEC = {"name": "probe", "lengths": (0.5, 0.5, 0.5), "centre": 1, "joint_axes": "ZY",
        "thrusters": (THRUSTER,), "radius": 0.08, "joint_limit": 1.0, "rho": 1026.0}
GENERATOR = [
    Case("USMSpec", USMSpec, SPEC, {
        "name": Arg(fixed([None, 1, "", "a<b", 'a"b'], ["probe", "usm_5"]), ModelError,
                    "name"),
        "lengths": Arg(vector(3, gt=0.0, lo=0.05, hi=2.0, extra_bad=[(0.5,)]), ModelError,
                       "lengths"),
        "centre": Arg(integer(0, 2, ge=0, lt=3), ModelError, "centre"),
        "joint_axes": Arg(fixed([None, 1, "Z", "ZYX", "zy", "AB", ["Z", "Y"]], ["ZY", "YY"]),
                          ModelError, "joint_axes"),
        "thrusters": Arg(fixed([None, 1, [1], THRUSTER, ["+x"],
                                (ThrusterSpec(7, (0.1, 0.0, 0.0), "+x"),)],
                               [(), (THRUSTER,), [THRUSTER, THRUSTER]]), ModelError,
                         "thruster"),
        "radius": Arg(vector(3, gt=0.0, lo=0.01, hi=0.2, broadcast=True), ModelError,
                      "radius"),
        "joint_limit": Arg(number(0.1, 3.0, gt=0.0, le=np.pi), ModelError, "joint_limit"),
        "rho": Arg(number(900.0, 1100.0, gt=0.0), ModelError, "rho")}),
    Case("ThrusterSpec", lambda **fields: USMSpec(**SPEC | {"thrusters": (ThrusterSpec(
        **fields),)}), {"module": 0, "position": (0.1, 0.0, 0.0), "axis": "+x", "lower": -40.0,
                        "upper": 40.0}, {
        "module": Arg(integer(0, 2, ge=0, lt=3), ModelError, "module"),
        "position": Arg(vector(3), ModelError, "position"),
        "axis": Arg(choice(["+x", "-x", "+y", "-y", "+z", "-z"]), ModelError, "axis"),
        "lower": Arg(number(-50.0, -1.0, lt=0.0), ModelError, "lower"),
        "upper": Arg(number(1.0, 50.0, gt=0.0), ModelError, "upper")}),
    Case("usm_xml", usm_xml, {"spec": USMSpec(**SPEC)}, {
        "spec": Arg(instance(USMSpec(**SPEC), extra_bad=[SPEC, THRUSTER]), ModelError,
                    "spec")}),
]

CASES = SCENARIOS + BENCH + GENERATOR

test_one_bad_argument_is_refused_and_named = property_test(CASES)
