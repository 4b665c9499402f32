"""Build the simulator and controller a :class:`~usm_qp.scenarios.config.Scenario` names
and run it (its results folder: :mod:`usm_qp.scenarios.results`).

The built-in control modes are registered here (:mod:`usm_qp.scenarios.modes`): each
builder takes the robot, the scenario and the initial configuration and returns a
controller that follows the protocol of :mod:`usm_qp.control.controllers`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from usm_qp.control.controllers import Controller, OpenLoopThrust, StationKeeping
from usm_qp.control.dynamic import PoseLoop
from usm_qp.errors import ConfigError, ModelError
from usm_qp.kinematics import Robot
from usm_qp.kinematics.robot import UPRIGHT_QUAT_XYZW
from usm_qp.scenarios.columns import timeseries_columns
from usm_qp.scenarios.config import Scenario
from usm_qp.scenarios.guided import (
    blame,
    build_allocator,
    build_collision_avoidance,
    build_dynamic,
    build_path_following,
    build_world,
)
from usm_qp.scenarios.guided_metrics import guided_metrics, guided_series, plot_context
from usm_qp.scenarios.metrics import compute_metrics, reliability_metrics
from usm_qp.scenarios.modes import CONTROL_MODES, register_control_mode
from usm_qp.simulation import Simulator, ThrusterFault, constant_current, table_current
from usm_qp.simulation.runner import RunLog, run


@dataclass
class ScenarioResult:
    """A finished run: its scenario, time series and metrics."""

    scenario: Scenario
    log: RunLog
    metrics: dict
    series: dict = field(default_factory=dict)  # extra per-tick series (deviation, distances)
    context: dict = field(default_factory=dict)  # what the plots draw: path, obstacles, R_o
    columns: dict = field(default_factory=dict)  # array -> [(name, unit)] per column


def _attitude(rpy_deg) -> np.ndarray:
    """Quaternion (x y z w) of a body rotated by roll-pitch-yaw [deg] from upright."""
    upright = pin.Quaternion(UPRIGHT_QUAT_XYZW).toRotationMatrix()
    R = upright @ pin.rpy.rpyToMatrix(*np.radians(rpy_deg))
    return pin.Quaternion(R).coeffs().copy()


def load_robot(scenario: Scenario) -> Robot:
    """The scenario's robot, with its ``[frames]`` map (an error about a role is put on
    that role's key)."""
    frames = scenario.robot_frames
    try:
        return Robot.from_mjcf(scenario.robot_path, frames=frames)
    except ModelError as e:
        role = next((r for r in frames if f"role {r!r}" in str(e)), None)
        key = f"frames.{role}" if role else "frames" if frames else "robot"
        raise scenario.config_error(key, str(e)) from e


def initial_configuration(robot: Robot, scenario: Scenario) -> np.ndarray:
    """Pinocchio configuration of the scenario's initial state."""
    init = scenario.initial
    q = robot.neutral()
    q[:3] = init.position
    q[3:7] = _attitude(init.rpy_deg)
    if init.joints_deg is not None:
        if len(init.joints_deg) != robot.n_joints:
            raise scenario.config_error("initial.joints_deg", f"expected {robot.n_joints} "
                                        f"numbers (one per joint), got {len(init.joints_deg)}")
        q[7:] = np.radians(init.joints_deg)
    return q


def build_simulator(robot: Robot, scenario: Scenario) -> Simulator:
    """The simulator with the scenario's rates, hydrodynamics and current."""
    sim, cur = scenario.simulation, scenario.current
    with blame(scenario, "current.table"):
        current = (table_current([r[0] for r in cur.table], [r[1:] for r in cur.table])
                   if cur.table else constant_current(cur.velocity))
    substeps = max(1, int(round(sim.physics_hz / sim.hydro_hz)))
    with blame(scenario, "avoidance.scene" if scenario.scene_path else "robot"):
        return Simulator(robot, scenario.hydrodynamics, physics_dt=1.0 / sim.physics_hz,
                         hydro_substeps=substeps, thruster_tau=sim.thruster_tau_s,
                         current=current, model_path=scenario.scene_path)


def _open_loop(robot: Robot, scenario: Scenario, q0: np.ndarray) -> Controller:
    thrust = scenario.control.thrust
    if len(thrust) != robot.n_thrusters:
        raise scenario.config_error("control.thrust", f"expected {robot.n_thrusters} numbers "
                                    f"(one per thruster), got {len(thrust)}")
    return OpenLoopThrust(thrust, q0[7:])


def station_target(scenario: Scenario, q0: np.ndarray) -> pin.SE3:
    """The pose that station keeping holds: ``[control.pose]``'s target, else the initial."""
    pose = scenario.control.pose
    rpy = pose.target_rpy_deg or scenario.initial.rpy_deg
    position = pose.target_position or q0[:3]
    return pin.SE3(pin.Quaternion(_attitude(rpy)).toRotationMatrix(),
                   np.array(position, dtype=float))


def _station_keeping(robot: Robot, scenario: Scenario, q0: np.ndarray) -> Controller:
    return StationKeeping(robot, station_target(scenario, q0), PoseLoop(scenario.control.pose),
                          build_dynamic(scenario), build_allocator(scenario, robot), q0[7:],
                          reuse_tol=scenario.control.reuse_tol_rad, hydro=scenario.hydrodynamics)


register_control_mode("none", lambda robot, scenario, q0: OpenLoopThrust(
    np.zeros(robot.n_thrusters), q0[7:]), "no thrust, joints held: an uncontrolled drift")
register_control_mode("open_loop", _open_loop,
                      "constant thrust per thruster (`[control] thrust`), joints held")
register_control_mode("station_keeping", _station_keeping,
                      "hold a base pose: pose loop, dynamic controller, allocation")
register_control_mode("path_following", build_path_following,
                      "WLOS path following, configuration controller optional (thesis "
                      "fig. 4.1)")
register_control_mode("collision_avoidance", lambda robot, scenario, q0:
                      build_collision_avoidance(robot, scenario, build_world(scenario)),
                      "collision avoidance towards an end-effector goal (thesis fig. 4.10)")


def build_controller(robot: Robot, scenario: Scenario, q0: np.ndarray) -> Controller:
    """The controller of ``[control] mode``, built by its registered builder."""
    return CONTROL_MODES[scenario.control.mode].build(robot, scenario, q0)


def build_faults(robot: Robot, scenario: Scenario) -> tuple[ThrusterFault, ...]:
    """The ``[faults]`` table as scheduled thruster faults (thrusters 1..m, 0-based here)."""
    with blame(scenario, "faults.thrusters"):
        return scenario.faults.faults(robot.n_thrusters)


def run_scenario(scenario: Scenario, robot: Robot | None = None, on_tick=()) -> ScenarioResult:
    """Run a scenario to the end (raises DivergenceError on a NaN state); ``robot``: the
    scenario's robot, already loaded (None: load it); ``on_tick``: callbacks called after
    every tick (:func:`usm_qp.simulation.runner.run`: viewer, video, progress)."""
    if not isinstance(scenario, Scenario):
        raise ConfigError(f"run_scenario: scenario must be a Scenario (load_scenario(path)), "
                          f"got {type(scenario).__name__}")
    if robot is not None and not isinstance(robot, Robot):
        raise ConfigError(f"run_scenario: robot must be a usm_qp.Robot or None, got "
                          f"{type(robot).__name__}")
    robot = robot or load_robot(scenario)
    q0 = initial_configuration(robot, scenario)
    controller = build_controller(robot, scenario, q0)  # all config checks before the run
    faults = build_faults(robot, scenario)
    sim = build_simulator(robot, scenario)
    sim.reset(q0)
    log = run(sim, controller, scenario.duration_s, 1.0 / scenario.simulation.control_hz,
              faults=faults, on_tick=on_tick)
    diagnostics = controller.diagnostics()
    metrics = compute_metrics(scenario, log, q0, diagnostics)
    series = guided_series(robot, scenario, log, q0)
    metrics.update(guided_metrics(scenario, log, q0, diagnostics, series))
    metrics.update(reliability_metrics(scenario, log, diagnostics, series))
    columns = timeseries_columns(robot, {**log.arrays(), **series})
    return ScenarioResult(scenario, log, metrics, series, plot_context(scenario, q0), columns)

