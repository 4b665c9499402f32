"""Scenario files (``tasks/*.toml``): a frozen dataclass tree validated by pydantic.

Every table maps onto one dataclass whose fields carry a default, a description with the
unit, and bounds; pydantic validates strictly (no unknown keys, no coercion of a string
or a bool into a number, no NaN/inf). Every error is a :class:`~usm_qp.errors.ConfigError`
naming the file, the line and the key (``drift.toml:12: [control] thrust: expected 7
numbers, got 3``): the loading and the error messages are in
:mod:`usm_qp.scenarios.loading`, which also renders the reference
(docs/scenario_reference.md).
"""

from __future__ import annotations

from dataclasses import field
from pathlib import Path

from pydantic import ConfigDict, Field
from pydantic.dataclasses import dataclass

from usm_qp.paths import DEFAULT_ROBOT

CONTROL_MODES = ("none", "open_loop", "station_keeping", "path_following",
                 "collision_avoidance")
PATHS = ("", "waypoint_course", "spiral")
AVOIDANCE_FORMS = ("", "tasks", "damper")
ALLOCATIONS = ("pinv", "qp")
RESOLUTIONS = ("srmtp", "hqp", "weighted")
Vec3 = tuple[float, float, float]
Vec6 = tuple[float, float, float, float, float, float]


_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False)


def F(default, description: str, **constraints):  # noqa: N802 - reads like pydantic's Field
    """A schema field: default, description with its unit, optional bounds (gt, ge, le)."""
    return Field(default=default, description=description, **constraints)


@dataclass(frozen=True, config=_STRICT)
class Initial:
    """Initial base pose (world, z up) relative to upright, and joint angles."""

    position: Vec3 = F((0.0, 0.0, -5.0), "base position [m]")
    rpy_deg: Vec3 = F((0.0, 0.0, 0.0), "roll, pitch, yaw of the body relative to upright [deg]")
    joints_deg: tuple[float, ...] = F((), "joint angles, one per joint; empty: straight [deg]")


@dataclass(frozen=True, config=_STRICT)
class Simulation:
    """Rates and actuator dynamics."""

    physics_hz: float = F(500.0, "MuJoCo step rate [Hz]", ge=500.0, le=100_000.0)
    control_hz: float = F(100.0, "controller rate [Hz], at most physics_hz", gt=0.0)
    hydro_hz: float = F(500.0, "rate of the hydrodynamic forces [Hz], at most physics_hz",
                        gt=0.0)
    thruster_tau_s: float = F(0.0, "first-order thruster lag [s]; 0: none", ge=0.0)


@dataclass(frozen=True, config=_STRICT)
class Hydrodynamics:
    """Overrides of :class:`usm_qp.simulation.HydroParams` (docs/hydrodynamics.md)."""

    cb_offset: float = F(0.02, "centre of buoyancy above the centre of gravity [m]", ge=0.0)
    skin_friction: float = F(0.006, "axial skin-friction coefficient C_f [-]", ge=0.0)
    cross_flow: float = F(1.1, "cross-flow drag coefficient C_d [-]", ge=0.0)
    nose_drag: float = F(0.3, "nose drag coefficient C_n of the leading end [-]", ge=0.0)
    roll_damping: float = F(0.1, "linear roll damping per metre [N m s/rad/m]", ge=0.0)


@dataclass(frozen=True, config=_STRICT)
class Current:
    """Uniform ocean current, world frame; ``table`` rows [t, vx, vy, vz] make it vary."""

    velocity: Vec3 = F((0.0, 0.0, 0.0), "water velocity [m/s]")
    table: tuple[tuple[float, ...], ...] = F((), "rows [t [s], vx, vy, vz [m/s]]")


@dataclass(frozen=True, config=_STRICT)
class PoseGains:
    """Station-keeping pose loop (V_r = gain log6(T_b^-1 T_d)) and its target."""

    gain: Vec6 = F((0.5,) * 6, "pose loop gains [1/s]")
    v_max: float = F(0.5, "linear velocity limit [m/s]", gt=0.0)
    w_max: float = F(0.5, "angular velocity limit [rad/s]", gt=0.0)
    target_position: tuple[float, ...] = F((), "target position [m]; empty: the initial one")
    target_rpy_deg: tuple[float, ...] = F((), "target attitude [deg]; empty: the initial one")


@dataclass(frozen=True, config=_STRICT)
class DynamicGains:
    """Dynamic controller, thesis eq. 3.6-3.7 (stabilising sign)."""

    kp: Vec6 = F((1.0,) * 6, "K_p per [surge, sway, heave, roll, pitch, yaw] [1/s]")
    ki: Vec6 = F((0.25,) * 6, "K_I per axis [1/s^2]")
    integral_limit: float = F(1.0, "bound of each integrated velocity error [m, rad]", gt=0.0)


@dataclass(frozen=True, config=_STRICT)
class Guidance:
    """WLOS path following (thesis eq. 4.1-4.6): the path and the guidance parameters.

    The path is ``waypoints``, or a generated one: ``path = "waypoint_course"`` (section
    5.3.2) or ``"spiral"`` (section 5.3.3: from ``spiral_start`` into a dock at the origin
    facing +x, z from ``spiral_z``).
    """

    path: str = F("", "generated path: waypoint_course or spiral; empty: use waypoints")
    waypoints: tuple[tuple[float, ...], ...] = F((), "rows [x, y, z] [m]")
    spiral_start: tuple[float, ...] = F((), "spiral start [x, y] [m]")
    spiral_z: tuple[float, ...] = F((), "[z_start, z_end] [m]; empty: planar at the start")
    spiral_waypoints: float = F(30.0, "waypoints sampled on the spiral [-]", ge=3.0, le=10_000)
    spiral_turns: float = F(0.0, "whole turns added to the spiral [-]", ge=0.0, le=100.0)
    course_depth: float = F(-10.0, "depth of waypoint_course [m]")
    lookahead: float = F(3.0, "look-ahead distance Delta [m]", gt=0.0)
    surge_speed: float = F(0.5, "constant surge reference u_r [m/s]", gt=0.0)
    switch_distance: float = F(1.0, "along-track acceptance before a waypoint [m]", ge=0.0)
    attitude_gain: float = F(1.0, "gain on the attitude error log3(R~) [1/s]", gt=0.0)
    stop_at_end: bool = F(True, "end the run once the last waypoint is passed")


@dataclass(frozen=True, config=_STRICT)
class Configuration:
    """Configuration controller (thesis eq. 4.7-4.15); off: the body is held straight."""

    enabled: bool = F(False, "bend the body towards the path")
    curve_factor: float = F(0.3, "curve factor c_f [-] (thesis: <= 0.5)", ge=0.0, le=1.0)
    gain: float = F(0.5, "K_IK of the front and rear position tasks [1/s]", ge=0.0)
    posture_gain: float = F(0.1, "gain of the lower posture level [1/s]", ge=0.0)
    front_length: float = F(0.0, "L_f [m]; 0: straight base-to-end-effector distance", ge=0.0)
    rear_length: float = F(0.0, "L_r [m]; 0: straight base-to-rear distance", ge=0.0)


@dataclass(frozen=True, config=_STRICT)
class Avoidance:
    """Collision avoidance towards a goal (thesis 4.2; velocity dampers beyond it)."""

    scene: str = F("", "obstacle scene MJCF (it includes the robot), relative to this file")
    goal: tuple[float, ...] = F((), "end-effector goal [x, y, z] [m]")
    form: str = F("", "tasks (thesis CA tasks) or damper (HQP); empty: by resolution")
    points: tuple[str, ...] = F(("cap_e", "cap_b", "cap_r"), "protected CAPs (or modules)",
                                min_length=1)
    radius: float = F(1.0, "R_o, desired minimum obstacle distance [m]", gt=0.0)
    ca_gain: float = F(1.0, "K_CA [1/s]", ge=0.0)
    directional_gain: float = F(1.0, "K_dir of the directional task [1/s]", ge=0.0)
    cruise_speed: float = F(0.5, "cap on the directional task's rate [m/s]", gt=0.0)
    whole_body: bool = F(False, "damper form: protect every module and CAP")
    influence: float = F(0.0, "damper influence distance d_i [m]; 0: R_o + 1 m", ge=0.0)
    safety: float = F(0.0, "damper safety distance d_s [m]; 0: R_o", ge=0.0)
    damper_gain: float = F(0.0, "damper xi [m/s]; 0: K_CA (d_i - d_s)", ge=0.0)
    orientation_gain: float = F(0.5, "gain of the heading level [1/s]", ge=0.0)
    posture_gain: float = F(0.2, "gain of the posture level [1/s]", ge=0.0)
    goal_tolerance: float = F(0.3, "end-effector distance that counts as arrived [m]", gt=0.0)
    stop_at_goal: bool = F(True, "end the run when the goal is reached")
    module_radius: float = F(0.25, "tasks form: R_o of module points (module_* in points) [m]",
                             gt=0.0)
    rear_joints_only: bool = F(False, "tasks form: thesis' joints-only rear problem (cap_r)")
    deadlock_time: float = F(8.0, "no progress for this long is a deadlock [s]; 0: off",
                             ge=0.0)
    deadlock_progress: float = F(0.25, "progress that resets the deadlock clock [m]", gt=0.0)
    escape_distance: float = F(1.5, "escape sub-goal offset beside the obstacle [m]", gt=0.0)
    escape_timeout: float = F(10.0, "longest pursuit of one escape sub-goal [s]", gt=0.0)


def damper_distances(a: Avoidance) -> tuple[float, float]:
    """(d_s, d_i) [m] of the velocity dampers: ``safety`` or R_o, ``influence`` or R_o + 1."""
    return (a.safety or a.radius), (a.influence or a.radius + 1.0)


@dataclass(frozen=True, config=_STRICT)
class Control:
    """What drives the thrusters."""

    mode: str = F("none", f"one of {', '.join(CONTROL_MODES)}")
    thrust: tuple[float, ...] = F((), "open loop: one thrust per thruster [N]")
    reuse_tol_rad: float = F(0.0, "reuse T(q), M11(q) while joints move less [rad]", ge=0.0)
    pose: PoseGains = field(default_factory=PoseGains)
    dynamic: DynamicGains = field(default_factory=DynamicGains)


@dataclass(frozen=True, config=_STRICT)
class Allocation:
    """Thrust allocation (thesis eq. 3.13 or the saturated QP)."""

    method: str = F("pinv", "pinv (damped pseudoinverse + clip) or qp (saturated QP)")
    solver: str = F("daqp", "QP back-end of the qp method")
    damping: float = F(0.05, "lambda of the damped pseudoinverse [-]", ge=0.0)
    weights: Vec6 = F((1.0,) * 6, "wrench weights W [-]")
    rate_limit: float = F(0.0, "max thrust change per control tick [N]; 0: none", ge=0.0)
    min_singular_value: float = F(0.0, "qp: drop demand along weaker directions of T; 0: exact",
                                  ge=0.0)


@dataclass(frozen=True, config=_STRICT)
class Faults:
    """Thruster failures (docs/reliability.md): the listed thrusters fail at ``time_s``.

    The simulator applies them physically (MuJoCo actuator at 0, or held at its thrust
    of that moment) and the allocator, told at once, removes them from T(q).
    """

    thrusters: tuple[int, ...] = F((), "failed thrusters, numbered 1..m as in SPEC 2 [-]")
    time_s: float = F(0.0, "when they fail [s]", ge=0.0)
    mode: str = F("zero", "zero (no force) or stuck (frozen at its thrust at time_s)")


@dataclass(frozen=True, config=_STRICT)
class Scenario:
    """One run: robot, duration, initial state, environment, controller, allocation."""

    name: str = F(..., "scenario name (the default output folder)")
    duration_s: float = F(..., "simulated time [s], at most a day", gt=0.0, le=86400.0)
    description: str = F("", "one line")
    robot: str = F("", "robot MJCF, relative to this file; empty: the Eely")
    resolution: str = F("srmtp", "srmtp, hqp or weighted (one QP)")
    resolution_solver: str = F("daqp", "QP back-end of the HQP / weighted QP")
    resolution_damping: float = F(0.05, "damping lambda of either resolution; 0: exact", ge=0.0)
    resolution_fallback: tuple[str, ...] = F(
        (), "hqp / weighted: back-ends (or srmtp, last) that answer when the solver fails")
    solver_time_budget_s: float = F(
        0.0, "hqp / weighted: an answer slower than this falls back; 0: no budget [s]", ge=0.0)
    initial: Initial = field(default_factory=Initial)
    simulation: Simulation = field(default_factory=Simulation)
    hydrodynamics: Hydrodynamics = field(default_factory=Hydrodynamics)
    current: Current = field(default_factory=Current)
    control: Control = field(default_factory=Control)
    allocation: Allocation = field(default_factory=Allocation)
    guidance: Guidance = field(default_factory=Guidance)
    configuration: Configuration = field(default_factory=Configuration)
    avoidance: Avoidance = field(default_factory=Avoidance)
    faults: Faults = field(default_factory=Faults)
    source: str = F("", "the file it came from (set by the loader)")

    def resolve(self, path: str) -> Path:
        """``path`` as written in the scenario file: relative to the file's folder (to the
        working folder for a scenario built in Python, without a source)."""
        base = Path(self.source).parent if self.source else Path.cwd()
        return (base / path).resolve()

    @property
    def robot_path(self) -> Path:
        """Absolute path of the robot MJCF (relative paths: from the scenario's folder)."""
        return DEFAULT_ROBOT if not self.robot else self.resolve(self.robot)

    @property
    def scene_path(self) -> Path | None:
        """Absolute path of the obstacle scene MJCF (it includes the robot), if any."""
        scene = self.avoidance.scene
        return self.resolve(scene) if scene else None
