"""Build the simulator and controller a :class:`~usm_qp.scenarios.config.Scenario` names,
run it, and write its outputs (metrics.json, timeseries.npz, PNG plots) atomically."""

from __future__ import annotations

import contextlib
import json
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from usm_qp.control.controllers import OpenLoopThrust, StationKeeping
from usm_qp.control.dynamic import PoseLoop
from usm_qp.errors import ConfigError
from usm_qp.kinematics import Robot
from usm_qp.kinematics.robot import UPRIGHT_QUAT_XYZW
from usm_qp.scenarios.config import Scenario
from usm_qp.scenarios.guided import (
    build_allocator,
    build_collision_avoidance,
    build_dynamic,
    build_path_following,
    build_world,
)
from usm_qp.scenarios.guided_metrics import guided_metrics, guided_series
from usm_qp.scenarios.metrics import compute_metrics, reliability_metrics
from usm_qp.simulation import (
    HydroParams,
    Simulator,
    ThrusterFault,
    constant_current,
    table_current,
)
from usm_qp.simulation.runner import RunLog, run


@dataclass
class ScenarioResult:
    """A finished run: its scenario, time series and metrics."""

    scenario: Scenario
    log: RunLog
    metrics: dict
    series: dict = field(default_factory=dict)  # extra per-tick series (deviation, distances)
    context: dict = field(default_factory=dict)  # what the plots draw: path, obstacles, R_o


def _attitude(rpy_deg) -> np.ndarray:
    """Quaternion (x y z w) of a body rotated by roll-pitch-yaw [deg] from upright."""
    upright = pin.Quaternion(UPRIGHT_QUAT_XYZW).toRotationMatrix()
    R = upright @ pin.rpy.rpyToMatrix(*np.radians(rpy_deg))
    return pin.Quaternion(R).coeffs().copy()


def initial_configuration(robot: Robot, scenario: Scenario) -> np.ndarray:
    """Pinocchio configuration of the scenario's initial state."""
    init = scenario.initial
    q = robot.neutral()
    q[:3] = init.position
    q[3:7] = _attitude(init.rpy_deg)
    if init.joints_deg:
        if len(init.joints_deg) != robot.n_joints:
            raise ConfigError(f"{Path(scenario.source).name}: [initial] joints_deg: expected "
                              f"{robot.n_joints} numbers, got {len(init.joints_deg)}")
        q[7:] = np.radians(init.joints_deg)
    return q


def build_simulator(robot: Robot, scenario: Scenario) -> Simulator:
    """The simulator with the scenario's rates, hydrodynamics and current."""
    sim = scenario.simulation
    cur = scenario.current
    current = (table_current([r[0] for r in cur.table], [r[1:] for r in cur.table])
               if cur.table else constant_current(cur.velocity))
    hydro = HydroParams(**vars(scenario.hydrodynamics))
    substeps = max(1, int(round(sim.physics_hz / sim.hydro_hz)))
    return Simulator(robot, hydro, physics_dt=1.0 / sim.physics_hz, hydro_substeps=substeps,
                     thruster_tau=sim.thruster_tau_s, current=current,
                     model_path=scenario.scene_path)


def build_controller(robot: Robot, scenario: Scenario, q0: np.ndarray):
    """The controller of ``[control]``: zero or open-loop thrust, station keeping, path
    following or collision avoidance."""
    ctl, where = scenario.control, Path(scenario.source).name
    if ctl.mode == "none":
        return OpenLoopThrust(np.zeros(robot.n_thrusters), q0[7:])
    if ctl.mode == "path_following":
        return build_path_following(robot, scenario, q0)
    if ctl.mode == "collision_avoidance":
        return build_collision_avoidance(robot, scenario, build_world(scenario))
    if ctl.mode == "open_loop":
        if len(ctl.thrust) != robot.n_thrusters:
            raise ConfigError(f"{where}: [control] thrust: expected {robot.n_thrusters} "
                              f"numbers, got {len(ctl.thrust)}")
        return OpenLoopThrust(ctl.thrust, q0[7:])
    allocator = build_allocator(scenario)
    pose = ctl.pose
    target = pin.SE3(pin.Quaternion(_attitude(pose.target_rpy_deg or
                                              scenario.initial.rpy_deg)).toRotationMatrix(),
                     np.array(pose.target_position or q0[:3], dtype=float))
    return StationKeeping(
        robot, target, PoseLoop(pose.gain, pose.v_max, pose.w_max),
        build_dynamic(scenario),
        allocator, q0[7:], reuse_tol=ctl.reuse_tol_rad,
    )


def build_faults(robot: Robot, scenario: Scenario) -> tuple[ThrusterFault, ...]:
    """The ``[faults]`` table as scheduled thruster faults (thrusters 1..m, 0-based here)."""
    f = scenario.faults
    m = robot.n_thrusters
    bad = [j for j in f.thrusters if j > m]
    if bad:
        raise ConfigError(f"{Path(scenario.source).name}: [faults] thrusters: the robot has "
                          f"thrusters 1..{m}, not {bad[0]}")
    return tuple(ThrusterFault(j - 1, f.time_s, f.mode) for j in f.thrusters)


def run_scenario(scenario: Scenario, robot: Robot | None = None) -> ScenarioResult:
    """Run a scenario to the end (raises DivergenceError on a NaN state)."""
    robot = robot or Robot.from_mjcf(scenario.robot_path)
    q0 = initial_configuration(robot, scenario)
    controller = build_controller(robot, scenario, q0)  # all config checks before the run
    faults = build_faults(robot, scenario)
    sim = build_simulator(robot, scenario)
    sim.reset(q0)
    log = run(sim, controller, scenario.duration_s, 1.0 / scenario.simulation.control_hz,
              faults=faults)
    metrics = compute_metrics(scenario, log, q0, getattr(controller, "target", None))
    series = guided_series(robot, scenario, log, controller)
    metrics.update(guided_metrics(scenario, log, controller, series))
    metrics.update(reliability_metrics(scenario, log, controller, series))
    return ScenarioResult(scenario, log, metrics, series, _plot_context(scenario, controller))


def _plot_context(scenario: Scenario, controller) -> dict:
    """Path waypoints, obstacle geoms and R_o for the plots of a guided run."""
    context = {"mode": scenario.control.mode}
    guidance = getattr(controller, "guidance", None)
    if guidance is not None:
        context["waypoints"] = guidance.path.waypoints
    world = getattr(controller, "world", None)
    if world is not None:
        context["obstacles"] = [g for o in world.obstacles for g in o.geoms]
        context["radius"] = controller.params.radius
        context["goal"] = controller.goal
    return context


def write_video(result: ScenarioResult, path: Path, fps: float = 10.0) -> Path:
    """Render the run (path or obstacles and CAP distances visible) to MP4, or GIF."""
    import mujoco

    from usm_qp.kinematics.mujoco_convert import qpos_from_q
    from usm_qp.reports.video import render_video

    scenario, log = result.scenario, result.log
    model = mujoco.MjModel.from_xml_path(str(scenario.scene_path or scenario.robot_path))
    step = max(1, int(round(scenario.simulation.control_hz / fps)))
    ticks = range(0, len(log.t), step)
    captions = []
    for k in ticks:
        line = [f"{scenario.name}  t = {log.t[k]:6.1f} s"]
        line += [f"d({c}) = {result.series[f'distance_{c}'][k]:.2f} m"
                 for c in ("cap_e", "cap_b", "cap_r") if f"distance_{c}" in result.series]
        if "path_deviation" in result.series:
            line.append(f"path deviation = {result.series['path_deviation'][k]:.3f} m")
        captions.append(line)
    return render_video(model, np.array([qpos_from_q(log.q[k]) for k in ticks]), path, fps=fps,
                        waypoints=result.context.get("waypoints"), captions=captions)


@contextlib.contextmanager
def replacing_folder(out: Path):
    """Yield a temporary folder next to ``out`` that then takes ``out``'s place.

    The folder is filled completely before an old ``out`` is removed and the new one
    renamed into place.

    Whatever fails inside the block, ``out`` keeps its old content (or stays absent) and
    the temporary folder is removed: no half-written result folder, ever.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        yield tmp
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_outputs(result: ScenarioResult, out: Path, video: bool = False) -> None:
    """Write metrics.json, timeseries.npz and the plots (and video) into ``out`` atomically."""
    from usm_qp.scenarios.plots import write_plots

    with replacing_folder(out) as tmp:
        (tmp / "metrics.json").write_text(json.dumps(result.metrics, indent=2) + "\n")
        np.savez_compressed(tmp / "timeseries.npz", **result.log.arrays(), **result.series)
        write_plots(result.log, tmp, result.series, result.context)
        if video:
            write_video(result, tmp / "video.mp4")
