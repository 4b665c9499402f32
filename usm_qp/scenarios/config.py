"""Scenario files (``tasks/*.toml``): a small dataclass tree, strictly validated.

Every table maps onto one frozen dataclass; unknown keys, wrong types, wrong lengths and
missing files raise :class:`~usm_qp.errors.ConfigError` naming the file and the key
(``drift.toml: [control] thrust: expected 7 numbers, got 3``). A later issue replaces
this hand-written check with a pydantic schema over the same tree.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path

from usm_qp.control.allocation import check_solver
from usm_qp.errors import ConfigError, SolverNotFound
from usm_qp.paths import DEFAULT_ROBOT, PROJECT_ROOT

CONTROL_MODES = ("none", "open_loop", "station_keeping", "path_following",
                 "collision_avoidance")
PATHS = ("", "waypoint_course", "spiral")
AVOIDANCE_FORMS = ("", "tasks", "damper")
ALLOCATIONS = ("pinv", "qp")
RESOLUTIONS = ("srmtp", "hqp")
Vec3 = tuple[float, float, float]
Vec6 = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class Initial:
    """Initial base pose (world, z up) relative to upright, and joint angles."""

    position: Vec3 = (0.0, 0.0, -5.0)  # [m]
    rpy_deg: Vec3 = (0.0, 0.0, 0.0)  # roll, pitch, yaw of the body relative to upright [deg]
    joints_deg: tuple[float, ...] = ()  # one per joint, or empty for straight [deg]


@dataclass(frozen=True)
class Simulation:
    """Rates and actuator dynamics."""

    physics_hz: float = 500.0  # MuJoCo step rate
    control_hz: float = 100.0  # controller rate
    hydro_hz: float = 500.0  # rate at which the hydrodynamic forces are recomputed
    thruster_tau_s: float = 0.0  # first-order thruster lag [s] (0: none)


@dataclass(frozen=True)
class Hydrodynamics:
    """Overrides of :class:`usm_qp.simulation.HydroParams` (docs/hydrodynamics.md)."""

    cb_offset: float = 0.02
    skin_friction: float = 0.006
    cross_flow: float = 1.1
    nose_drag: float = 0.3
    roll_damping: float = 0.1


@dataclass(frozen=True)
class Current:
    """Uniform ocean current [m/s], world frame; ``table`` rows [t, vx, vy, vz] make it vary."""

    velocity: Vec3 = (0.0, 0.0, 0.0)
    table: tuple[tuple[float, ...], ...] = ()


@dataclass(frozen=True)
class PoseGains:
    """Station-keeping pose loop (V_r = gain log6(T_b^-1 T_d)) and its target."""

    gain: Vec6 = (0.5, 0.5, 0.5, 0.5, 0.5, 0.5)  # [1/s]
    v_max: float = 0.5  # [m/s]
    w_max: float = 0.5  # [rad/s]
    target_position: tuple[float, ...] = ()  # [m]; empty: the initial position
    target_rpy_deg: tuple[float, ...] = ()  # [deg]; empty: the initial attitude


@dataclass(frozen=True)
class DynamicGains:
    """Dynamic controller, thesis eq. 3.6-3.7 (stabilising sign)."""

    kp: Vec6 = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)  # [1/s]
    ki: Vec6 = (0.25, 0.25, 0.25, 0.25, 0.25, 0.25)  # [1/s^2]
    integral_limit: float = 1.0  # [m, rad]


@dataclass(frozen=True)
class Guidance:
    """WLOS path following (thesis eq. 4.1-4.6): the path and the guidance parameters.

    The path is ``waypoints`` (rows [x, y, z] [m]), or a generated one: ``path =
    "waypoint_course"`` (section 5.3.2) or ``"spiral"`` (section 5.3.3, from
    ``spiral_start`` [x, y] into a dock at the origin facing +x, z from ``spiral_z``).
    """

    path: str = ""
    waypoints: tuple[tuple[float, ...], ...] = ()  # [m]
    spiral_start: tuple[float, ...] = ()  # [x, y] [m]
    spiral_z: tuple[float, ...] = ()  # [z_start, z_end] [m]; empty: planar at the start depth
    spiral_waypoints: float = 30.0
    spiral_turns: float = 0.0  # whole turns added to the spiral
    course_depth: float = -10.0  # [m], waypoint_course only
    lookahead: float = 3.0  # Delta [m]
    surge_speed: float = 0.5  # u_r [m/s]
    switch_distance: float = 1.0  # along-track acceptance before a waypoint [m]
    attitude_gain: float = 1.0  # [1/s]
    stop_at_end: bool = True  # end the run once the last waypoint is passed


@dataclass(frozen=True)
class Configuration:
    """Configuration controller (thesis eq. 4.7-4.15); off: the body is held straight."""

    enabled: bool = False
    curve_factor: float = 0.3  # c_f
    gain: float = 0.5  # K_IK [1/s]
    posture_gain: float = 0.1  # [1/s]
    front_length: float = 0.0  # L_f [m]; 0: straight base-to-end-effector distance
    rear_length: float = 0.0  # L_r [m]; 0: straight base-to-rear distance


@dataclass(frozen=True)
class Avoidance:
    """Collision avoidance towards a goal (thesis 4.2; velocity dampers beyond it).

    ``form``: "tasks" (thesis CA tasks, eq. 4.19-4.20), "damper" (HQP inequalities) or
    empty (tasks for srmtp, damper for hqp).
    """

    scene: str = ""  # MJCF with the obstacles, including the robot, relative to the project
    goal: tuple[float, ...] = ()  # end-effector goal [m]
    form: str = ""
    points: tuple[str, ...] = ("cap_e", "cap_b", "cap_r")
    radius: float = 1.0  # R_o [m]
    ca_gain: float = 1.0  # K_CA [1/s]
    directional_gain: float = 1.0  # K_dir [1/s]
    cruise_speed: float = 0.5  # cap on the directional rate [m/s]
    whole_body: bool = False  # damper form: every module and CAP
    influence: float = 0.0  # d_i [m]; 0: R_o + 1 m
    safety: float = 0.0  # d_s [m]; 0: R_o
    damper_gain: float = 0.0  # xi [m/s]; 0: K_CA (d_i - d_s), i.e. d_dot >= -K_CA (d - d_s)
    orientation_gain: float = 0.5  # [1/s]
    posture_gain: float = 0.2  # [1/s]
    goal_tolerance: float = 0.3  # [m]
    stop_at_goal: bool = True


@dataclass(frozen=True)
class Control:
    """What drives the thrusters: nothing, constant thrust, or station keeping."""

    mode: str = "none"
    thrust: tuple[float, ...] = ()  # open loop, one per thruster [N]
    reuse_tol_rad: float = 0.0  # reuse T(q), M11(q) while joints move less than this [rad]
    pose: PoseGains = field(default_factory=PoseGains)
    dynamic: DynamicGains = field(default_factory=DynamicGains)


@dataclass(frozen=True)
class Allocation:
    """Thrust allocation (thesis eq. 3.13 or the saturated QP)."""

    method: str = "pinv"
    solver: str = "daqp"
    damping: float = 0.05
    weights: Vec6 = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    rate_limit: float = 0.0  # [N per control tick]; 0: none
    min_singular_value: float = 0.0  # QP: drop demand along weaker directions of T; 0: exact


@dataclass(frozen=True)
class Scenario:
    """One run: robot, duration, initial state, environment, controller, allocation."""

    name: str
    duration_s: float
    description: str = ""
    robot: str = ""  # MJCF path, relative to the project root; empty: the default robot
    resolution: str = "srmtp"  # srmtp or hqp, for task-stack scenarios
    resolution_solver: str = "daqp"  # QP back-end of the HQP
    resolution_damping: float = 0.05  # damping lambda of either resolution (0: exact)
    initial: Initial = field(default_factory=Initial)
    simulation: Simulation = field(default_factory=Simulation)
    hydrodynamics: Hydrodynamics = field(default_factory=Hydrodynamics)
    current: Current = field(default_factory=Current)
    control: Control = field(default_factory=Control)
    allocation: Allocation = field(default_factory=Allocation)
    guidance: Guidance = field(default_factory=Guidance)
    configuration: Configuration = field(default_factory=Configuration)
    avoidance: Avoidance = field(default_factory=Avoidance)
    source: str = ""  # the file it came from (set by the loader)

    @property
    def robot_path(self) -> Path:
        """Absolute path of the robot MJCF."""
        return DEFAULT_ROBOT if not self.robot else (PROJECT_ROOT / self.robot).resolve()

    @property
    def scene_path(self) -> Path | None:
        """Absolute path of the obstacle scene MJCF (it includes the robot), if any."""
        scene = self.avoidance.scene
        return (PROJECT_ROOT / scene).resolve() if scene else None


def _fail(where: str, key: str, message: str) -> ConfigError:
    return ConfigError(f"{where}: {key}: {message}")


def _convert(value, hint, where: str, key: str):
    """Check one value against a type hint (float, str, tuples of them)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is bool:
        if not isinstance(value, bool):
            raise _fail(where, key, f"expected true or false, got {type(value).__name__} "
                                    f"{value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise _fail(where, key, f"expected a number, got {type(value).__name__} {value!r}")
        if not math.isfinite(value):
            raise _fail(where, key, f"must be a finite number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise _fail(where, key, f"expected a string, got {type(value).__name__} {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, list):
            raise _fail(where, key, f"expected a list, got {type(value).__name__} {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], where, key) for v in value)
        if len(value) != len(args):
            raise _fail(where, key, f"expected {len(args)} numbers, got {len(value)}")
        return tuple(_convert(v, a, where, key) for v, a in zip(value, args, strict=True))
    raise TypeError(f"unsupported config type {hint!r}")  # a bug in the schema, not input


def _build(cls, table: dict, where: str, section: str):
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)} - {"source"}
    unknown = sorted(set(table) - names)
    if unknown:
        raise _fail(where, f"{section} {unknown[0]}".strip(),
                    f"unknown key; valid keys: {', '.join(sorted(names))}")
    kwargs = {}
    for name, value in table.items():
        key = f"{section} {name}".strip()
        if not dataclasses.is_dataclass(hints[name]):
            kwargs[name] = _convert(value, hints[name], where, key)
        elif not isinstance(value, dict):
            raise _fail(where, key, f"expected a table, got {type(value).__name__}")
        else:
            sub = f"{section.strip('[]')}.{name}" if section else name
            kwargs[name] = _build(hints[name], value, where, f"[{sub}]")
    missing = [f.name for f in dataclasses.fields(cls) if f.name not in kwargs
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
               and f.name != "source"]
    if missing:
        raise _fail(where, f"{section} {missing[0]}".strip(), "missing required key")
    return cls(**kwargs)


def _check(s: Scenario, where: str) -> None:
    def need(ok: bool, key: str, message: str):
        if not ok:
            raise _fail(where, key, message)

    need(s.duration_s > 0.0, "duration_s", "must be > 0")
    sim = s.simulation
    need(sim.physics_hz >= 500.0, "[simulation] physics_hz", "must be >= 500")
    need(0.0 < sim.control_hz <= sim.physics_hz, "[simulation] control_hz",
         "must be in (0, physics_hz]")
    need(0.0 < sim.hydro_hz <= sim.physics_hz, "[simulation] hydro_hz",
         "must be in (0, physics_hz]")
    need(sim.thruster_tau_s >= 0.0, "[simulation] thruster_tau_s", "must be >= 0")
    for name in ("cb_offset", "skin_friction", "cross_flow", "nose_drag", "roll_damping"):
        need(getattr(s.hydrodynamics, name) >= 0.0, f"[hydrodynamics] {name}", "must be >= 0")
    need(all(len(row) == 4 for row in s.current.table), "[current] table",
         "rows must be [t, vx, vy, vz]")
    need(s.control.mode in CONTROL_MODES, "[control] mode",
         f"must be one of {', '.join(CONTROL_MODES)}, not {s.control.mode!r}")
    need(s.allocation.method in ALLOCATIONS, "[allocation] method",
         f"must be one of {', '.join(ALLOCATIONS)}, not {s.allocation.method!r}")
    need(s.resolution in RESOLUTIONS, "resolution",
         f"must be one of {', '.join(RESOLUTIONS)}, not {s.resolution!r}")
    need(s.control.reuse_tol_rad >= 0.0, "[control] reuse_tol_rad", "must be >= 0")
    need(s.allocation.rate_limit >= 0.0, "[allocation] rate_limit", "must be >= 0")
    need(s.allocation.min_singular_value >= 0.0, "[allocation] min_singular_value",
         "must be >= 0")
    for key, solver in (("[allocation] solver", s.allocation.solver),
                        ("resolution_solver", s.resolution_solver)):
        try:
            check_solver(solver)
        except SolverNotFound as e:
            raise _fail(where, key, str(e)) from e
    need(s.resolution_damping >= 0.0, "resolution_damping", "must be >= 0")
    _check_guidance(s, need)
    _check_avoidance(s, need)
    need(not s.robot or s.robot_path.is_file(), "robot", f"file not found: {s.robot_path}")
    if s.control.pose.target_position:
        need(len(s.control.pose.target_position) == 3, "[control.pose] target_position",
             "expected 3 numbers")
    if s.control.pose.target_rpy_deg:
        need(len(s.control.pose.target_rpy_deg) == 3, "[control.pose] target_rpy_deg",
             "expected 3 numbers")


def _check_guidance(s: Scenario, need) -> None:
    g, c = s.guidance, s.configuration
    need(g.path in PATHS, "[guidance] path", f"must be one of {PATHS}, not {g.path!r}")
    for name in ("lookahead", "surge_speed", "attitude_gain"):
        need(getattr(g, name) > 0.0, f"[guidance] {name}", "must be > 0")
    need(g.switch_distance >= 0.0, "[guidance] switch_distance", "must be >= 0")
    need(all(len(w) == 3 for w in g.waypoints), "[guidance] waypoints", "rows must be [x, y, z]")
    if s.control.mode == "path_following":
        need(bool(g.waypoints) != bool(g.path), "[guidance]",
             "give either waypoints or a generated path, not both or neither")
    if g.path == "spiral":
        need(len(g.spiral_start) == 2, "[guidance] spiral_start", "expected [x, y]")
        need(len(g.spiral_z) in (0, 2), "[guidance] spiral_z", "expected [z_start, z_end]")
        need(g.spiral_waypoints >= 3, "[guidance] spiral_waypoints", "must be >= 3")
        need(g.spiral_turns >= 0 and g.spiral_turns == int(g.spiral_turns),
             "[guidance] spiral_turns", "must be a whole number >= 0")
    need(0.0 <= c.curve_factor <= 1.0, "[configuration] curve_factor", "must be in [0, 1]")
    for name in ("gain", "posture_gain", "front_length", "rear_length"):
        need(getattr(c, name) >= 0.0, f"[configuration] {name}", "must be >= 0")


def _check_avoidance(s: Scenario, need) -> None:
    a = s.avoidance
    need(a.form in AVOIDANCE_FORMS, "[avoidance] form",
         f"must be one of tasks, damper (or empty), not {a.form!r}")
    for name in ("radius", "cruise_speed", "goal_tolerance"):
        need(getattr(a, name) > 0.0, f"[avoidance] {name}", "must be > 0")
    for name in ("ca_gain", "directional_gain", "safety", "orientation_gain", "posture_gain",
                 "influence", "damper_gain"):
        need(getattr(a, name) >= 0.0, f"[avoidance] {name}", "must be >= 0")
    need((a.safety or a.radius) < (a.influence or a.radius + 1.0), "[avoidance] influence",
         "must exceed the safety distance (safety, or radius when safety = 0)")
    if s.control.mode == "collision_avoidance":
        need(bool(a.scene), "[avoidance] scene", "missing: the obstacle scene MJCF")
        need(len(a.goal) == 3, "[avoidance] goal", "expected [x, y, z]")
    if a.scene:
        need(s.scene_path.is_file(), "[avoidance] scene", f"file not found: {s.scene_path}")


def load_scenario(path: str | Path, **overrides) -> Scenario:
    """Read and validate a scenario TOML; ``overrides`` replace top-level or
    ``allocation_method``/``allocation_solver`` values (from the CLI)."""
    path = Path(path)
    where = path.name
    if not path.is_file():
        raise ConfigError(f"{path}: scenario file not found")
    try:
        table = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{where}: malformed TOML ({e})") from e
    except UnicodeDecodeError as e:
        raise ConfigError(f"{where}: not a text file ({e.reason})") from e
    scenario = _build(Scenario, table, where, "")
    alloc = scenario.allocation
    alloc = dataclasses.replace(
        alloc,
        method=overrides.pop("allocation_method", None) or alloc.method,
        solver=overrides.pop("allocation_solver", None) or alloc.solver,
    )
    changes = {k: v for k, v in overrides.items() if v is not None}
    scenario = dataclasses.replace(scenario, allocation=alloc, source=str(path), **changes)
    _check(scenario, where)
    return scenario
