"""Scenario files (``tasks/*.toml``): one parameter object per table.

A table *is* the parameter object of the component it configures (:mod:`usm_qp.params`):
``[control.dynamic]`` is :class:`~usm_qp.control.dynamic.DynamicParams`,
``[allocation]`` :class:`~usm_qp.control.allocation.AllocationParams`,
``[hydrodynamics]`` :class:`~usm_qp.simulation.hydrodynamics.HydroParams`, ``[faults]``
:class:`~usm_qp.simulation.faults.FaultParams`; where a scenario needs a few keys more
than the component (the obstacle scene, the goal, whether a part is enabled), the table
is the component's class extended by exactly those keys (``[avoidance]`` =
:class:`~usm_qp.control.collision_avoidance.AvoidanceParams` + ``scene`` and ``goal``).
Defaults, bounds, modes (``Literal``) and checks across fields are defined once, there.
The scenario-level tables (``[initial]``, ``[simulation]``, ``[current]``, ``[control]``,
``[frames]`` and the top-level keys) are defined here.

:func:`usm_qp.scenarios.loading.load_scenario` validates a file into a :class:`Scenario`
and words every error as ``file:line: [table] key: message``; it also renders the
reference (docs/scenario_reference.md).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, get_args

from pydantic import (
    AfterValidator,
    Field,
    PrivateAttr,
    create_model,
    field_validator,
    model_validator,
)

from usm_qp.checks import as_name
from usm_qp.control.allocation import AllocationParams
from usm_qp.control.collision_avoidance import AvoidanceParams
from usm_qp.control.dynamic import DynamicParams, PoseParams
from usm_qp.control.path_following import ConfigurationParams
from usm_qp.errors import ConfigError, ControlError, SimulationError
from usm_qp.guidance import GuidanceParams, PathParams
from usm_qp.kinematics.robot import ROLES
from usm_qp.params import F, Params
from usm_qp.paths import DEFAULT_ROBOT
from usm_qp.scenarios.modes import check_control_mode
from usm_qp.scenarios.wording import key_error
from usm_qp.simulation.faults import FaultParams
from usm_qp.simulation.hydrodynamics import HydroParams
from usm_qp.solvers import get_backend

ResolutionName = Literal["srmtp", "hqp", "weighted"]
RESOLUTIONS = get_args(ResolutionName)
ALLOCATIONS = get_args(AllocationParams.model_fields["method"].annotation)
Vec3 = tuple[float, float, float]


def table_field(table: type[Params], description: str):
    """A sub-table field: its class's defaults, built when a scenario is validated."""
    return Field(default_factory=table, description=description)


def _installed_solver(name: str) -> str:
    """A QP back-end name the registry of :mod:`usm_qp.solvers` has installed."""
    get_backend(name)  # SolverNotFound (a ValueError) names the installed ones
    return name


SolverName = Annotated[str, AfterValidator(_installed_solver)]


def _installed_solver_for(key: str, name: str) -> None:
    """:func:`_installed_solver` for a key of another table, named in the message."""
    try:
        _installed_solver(name)
    except ValueError as e:
        raise ValueError(f"{key}: {e}") from None


class Initial(Params):
    """Initial base pose (world, z up) relative to upright, and joint angles."""

    error = SimulationError

    position: Vec3 = F((0.0, 0.0, -5.0), "base position [m]")
    rpy_deg: Vec3 = F((0.0, 0.0, 0.0), "roll, pitch, yaw of the body relative to upright [deg]")
    joints_deg: tuple[float, ...] | None = F(None, "joint angles, one per joint; unset: "
                                             "straight [deg]")


class Simulation(Params):
    """Rates and actuator dynamics."""

    error = SimulationError

    physics_hz: float = F(500.0, "MuJoCo step rate [Hz]", ge=500.0, le=100_000.0)
    control_hz: float = F(100.0, "controller rate [Hz], at most physics_hz", gt=0.0)
    hydro_hz: float = F(500.0, "rate of the hydrodynamic forces [Hz], at most physics_hz",
                        gt=0.0)
    thruster_tau_s: float = F(0.0, "first-order thruster lag [s]; 0: none", ge=0.0)

    @model_validator(mode="after")
    def _rates(self) -> Simulation:
        for key in ("control_hz", "hydro_hz"):
            if getattr(self, key) > self.physics_hz:
                raise ValueError(f"{key}: must be <= physics_hz ({self.physics_hz:g} Hz)")
        return self


class Current(Params):
    """Uniform ocean current, world frame; ``table`` rows [t, vx, vy, vz] make it vary."""

    error = SimulationError

    velocity: Vec3 = F((0.0, 0.0, 0.0), "water velocity [m/s]")
    table: tuple[tuple[float, float, float, float], ...] = F(
        (), "rows [t [s], vx, vy, vz [m/s]]; empty: the constant velocity")


class Pose(PoseParams):
    """Station keeping: the pose loop (V_r = gain log6(T_b^-1 T_d)) and its target."""

    target_position: Vec3 | None = F(None, "target position [m]; unset: the initial one")
    target_rpy_deg: Vec3 | None = F(None, "target attitude [deg]; unset: the initial one")


class Control(Params):
    """What drives the thrusters: a registered control mode and its parameters."""

    error = ControlError

    mode: Annotated[str, AfterValidator(check_control_mode)] = F(
        "none", "control mode (the registered ones are listed below)")
    thrust: tuple[float, ...] = F((), "open loop: one thrust per thruster [N]")
    reuse_tol_rad: float = F(0.0, "reuse T(q), M11(q) while joints move less [rad]", ge=0.0)
    pose: Pose = table_field(Pose, "station-keeping pose loop")
    dynamic: DynamicParams = table_field(DynamicParams, "dynamic controller (thesis eq. 3.6-3.7)")


class Guidance(GuidanceParams, PathParams):
    """WLOS path following (thesis eq. 4.1-4.6): the path and the guidance parameters."""


class Configuration(ConfigurationParams):
    """Configuration controller (thesis eq. 4.7-4.15); off: the body is held straight."""

    enabled: bool = F(False, "bend the body towards the path")


class Avoidance(AvoidanceParams):
    """Collision avoidance towards a goal (thesis 4.2; velocity dampers beyond it)."""

    scene: str | None = F(None, "obstacle scene MJCF (it includes the robot), relative to "
                          "this file")
    goal: Vec3 | None = F(None, "end-effector goal [x, y, z] [m]")


Frames = create_model(
    "Frames", __base__=Params, __doc__="The robot's frames by role: each names the MJCF "
    "site that plays the role (unset: the site named like the role; docs/robot.md).",
    **{role: (str | None, F(None, f"site of the {role} frame")) for role in ROLES})
Frames.error = ConfigError


class Scenario(Params):
    """One run: robot, duration, initial state, environment, controller, allocation."""

    error = ConfigError

    name: str = F(..., "scenario name (the default output folder)", min_length=1)
    duration_s: float = F(..., "simulated time [s], at most a day", gt=0.0, le=86400.0)
    description: str = F("", "one line")
    robot: str | None = F(None, "robot MJCF, relative to this file; unset: the Eely")
    resolution: ResolutionName = F("srmtp", "srmtp, hqp or weighted (one QP)")
    resolution_solver: SolverName = F("daqp", "QP back-end of the HQP / weighted QP")
    resolution_damping: float = F(0.05, "damping lambda of either resolution; 0: exact", ge=0.0)
    resolution_fallback: tuple[str, ...] = F(
        (), "hqp / weighted: back-ends (or srmtp, last) that answer when the solver fails")
    solver_time_budget_s: float | None = F(
        None, "hqp / weighted: an answer slower than this falls back; unset: none [s]", gt=0.0)
    frames: Frames = table_field(Frames, "the robot's frames by role")
    initial: Initial = table_field(Initial, "initial state")
    simulation: Simulation = table_field(Simulation, "rates and actuator dynamics")
    hydrodynamics: HydroParams = table_field(HydroParams, "hydrodynamic coefficients "
                                   "(docs/hydrodynamics.md)")
    current: Current = table_field(Current, "ocean current")
    control: Control = table_field(Control, "controller")
    allocation: AllocationParams = table_field(AllocationParams, "thrust allocation")
    guidance: Guidance = table_field(Guidance, "WLOS guidance and its path")
    configuration: Configuration = table_field(Configuration, "configuration controller")
    avoidance: Avoidance = table_field(Avoidance, "collision avoidance")
    faults: FaultParams = table_field(FaultParams, "thruster failures")
    source: str = F("", "the file it came from (set by the loader)")
    _overridden: dict = PrivateAttr(default_factory=dict)  # key path -> CLI flag that set it

    @field_validator("resolution_fallback")
    @classmethod
    def _chain(cls, chain: tuple[str, ...]) -> tuple[str, ...]:
        for k, name in enumerate(chain):
            if name == "srmtp":
                if k != len(chain) - 1:
                    raise ValueError("srmtp must come last")
                continue
            _installed_solver(name)
        return chain

    @model_validator(mode="after")
    def _across_tables(self) -> Scenario:
        mode = self.control.mode
        if mode == "path_following" and not self.guidance.given:
            raise ValueError("guidance.waypoints: give either waypoints or a generated path")
        if mode == "collision_avoidance":
            if self.avoidance.scene is None:
                raise ValueError("avoidance.scene: missing: the obstacle scene MJCF")
            if self.avoidance.goal is None:
                raise ValueError("avoidance.goal: missing: the end-effector goal [x, y, z]")
        _installed_solver_for("allocation.solver", self.allocation.solver)
        if self.robot is not None and not self.robot_path.is_file():
            raise ValueError(f"robot: file not found: {self.robot_path}")
        if self.scene_path is not None and not self.scene_path.is_file():
            raise ValueError(f"avoidance.scene: file not found: {self.scene_path}")
        return self

    def replace(self, **changes) -> Scenario:
        """A copy with ``changes`` applied and validated again (remembering which keys
        came from command-line overrides)."""
        new = super().replace(**changes)
        new._overridden = dict(self._overridden)
        return new

    def resolve(self, path: str) -> Path:
        """``path`` as written in the scenario file: relative to the file's folder (to the
        working folder for a scenario built in Python, without a source)."""
        if not isinstance(path, str | Path):
            raise ConfigError(f"Scenario.resolve: path must be a file path, got {path!r}")
        base = Path(self.source).parent if self.source else Path.cwd()
        return (base / path).resolve()

    @property
    def robot_path(self) -> Path:
        """Absolute path of the robot MJCF (relative paths: from the scenario's folder)."""
        return DEFAULT_ROBOT if self.robot is None else self.resolve(self.robot)

    @property
    def scene_path(self) -> Path | None:
        """Absolute path of the obstacle scene MJCF (it includes the robot), if any."""
        scene = self.avoidance.scene
        return None if scene is None else self.resolve(scene)

    @property
    def robot_frames(self) -> dict[str, str]:
        """``[frames]`` as the ``frames`` map of :meth:`usm_qp.Robot.from_mjcf`."""
        return {role: site for role, site in self.frames.model_dump().items()
                if site is not None}

    def config_error(self, key: str, message: str) -> ConfigError:
        """A ConfigError for the dotted ``key`` (``"allocation.u_max"``) worded as the
        loader words its own: ``file:line: [table] key: message`` (or the CLI flag that
        set the key)."""
        key = as_name(key, "Scenario.config_error: key", error=ConfigError)
        message = as_name(message, "Scenario.config_error: message", error=ConfigError)
        return key_error(self, tuple(key.split(".")), message)
