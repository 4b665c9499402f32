"""Scenario files (``tasks/*.toml``): a frozen dataclass tree validated by pydantic.

Every table maps onto one dataclass whose fields carry a default, a description with the
unit, and bounds; pydantic validates strictly (no unknown keys, no coercion of a string
or a bool into a number, no NaN/inf). Every error is a :class:`~usm_qp.errors.ConfigError`
naming the file, the line and the key (``drift.toml:12: [control] thrust: expected 7
numbers, got 3``). ``--set section.key=value`` overrides apply before validation, so
they are checked exactly like the file. :func:`schema_markdown` renders the reference
(docs/scenario_reference.md).
"""

from __future__ import annotations

import json
import tomllib
import typing
from dataclasses import field
from pathlib import Path

from pydantic import ConfigDict, Field, TypeAdapter, ValidationError
from pydantic.dataclasses import dataclass

from usm_qp.control.allocation import check_solver
from usm_qp.errors import ConfigError, SolverNotFound
from usm_qp.paths import DEFAULT_ROBOT, PROJECT_ROOT
from usm_qp.simulation.faults import FAULT_MODES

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

    scene: str = F("", "obstacle scene MJCF (it includes the robot), relative to the project")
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
    robot: str = F("", "robot MJCF, relative to the project; empty: the Eely")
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

    @property
    def robot_path(self) -> Path:
        """Absolute path of the robot MJCF."""
        return DEFAULT_ROBOT if not self.robot else (PROJECT_ROOT / self.robot).resolve()

    @property
    def scene_path(self) -> Path | None:
        """Absolute path of the obstacle scene MJCF (it includes the robot), if any."""
        scene = self.avoidance.scene
        return (PROJECT_ROOT / scene).resolve() if scene else None


_ADAPTER = TypeAdapter(Scenario)


def _display(path: tuple) -> str:
    """``('control', 'dynamic', 'kp')`` -> ``[control.dynamic] kp``; top level: ``kp``."""
    names = [str(p) for p in path if not isinstance(p, int)]
    if len(names) <= 1:
        return names[0] if names else "(file)"
    return f"[{'.'.join(names[:-1])}] {names[-1]}"


def _line_of(text: str, path: tuple) -> int | None:
    """Line (1-based) of the key at ``path`` in a TOML text, or of its table's header."""
    names = [str(p) for p in path if not isinstance(p, int)]
    table, key = ".".join(names[:-1]), names[-1] if names else ""
    current, header_line = "", None
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line.startswith("[") and not line.startswith("[["):
            current = line.strip("[]").strip()
            if current == ".".join(names) or current == table:
                header_line = header_line or number
            continue
        if current == table and line.split("=")[0].strip() == key and "=" in line:
            return number
    return header_line


class _Source:
    """Where a scenario came from: the file name, its text, and the --set overrides."""

    def __init__(self, name: str, text: str, overridden: dict[tuple, str] | None = None):
        self.name, self.text, self.overridden = name, text, overridden or {}

    def error(self, path: tuple, message: str) -> ConfigError:
        keys = tuple(p for p in path if not isinstance(p, int))
        if keys in self.overridden:
            return ConfigError(f"{self.overridden[keys]}: {message}")
        line = _line_of(self.text, keys) if keys else None
        where = f"{self.name}:{line}" if line else self.name
        return ConfigError(f"{where}: {_display(keys)}: {message}")


def _field_type(path: tuple):
    """The annotated type of the key at ``path`` (None when it is not a schema key)."""
    node, hint = Scenario, None
    for name in path:
        fields = getattr(node, "__dataclass_fields__", {})
        if name not in fields:
            return None
        hint = typing.get_type_hints(node)[name]
        node = hint
    return hint


def _message(error: dict, table: dict) -> str:
    """One readable line for one pydantic error."""
    kind, value, loc = error["type"], error.get("input"), tuple(error["loc"])
    if kind == "unexpected_keyword_argument":
        return "unknown key"
    if kind == "missing" and not (loc and isinstance(loc[-1], int)):
        return "missing required key"
    if kind in ("missing", "too_long", "too_short"):  # a fixed-length list of the wrong size
        keys = tuple(p for p in loc if not isinstance(p, int))
        args = typing.get_args(_field_type(keys))
        given = table
        for name in keys:
            given = given.get(name, []) if isinstance(given, dict) else []
        return f"expected {len(args)} values, got {len(given)}"
    msg = error["msg"][0].lower() + error["msg"][1:]
    return f"{msg}, got {value!r}"


def _unknown_key_hint(path: tuple) -> str:
    """The valid keys of the table that holds ``path`` (for an unknown-key message)."""
    node = Scenario
    for name in path[:-1]:
        hint = node.__dataclass_fields__.get(name)
        if hint is None or not hasattr(hint.default_factory, "__dataclass_fields__"):
            return ""
        node = hint.default_factory
    keys = [k for k in node.__dataclass_fields__ if k != "source"]
    return f"; valid keys: {', '.join(keys)}"


def _validate(table: dict, source: _Source) -> Scenario:
    try:
        return _ADAPTER.validate_json(json.dumps(table), strict=True)
    except ValidationError as e:
        error = e.errors()[0]
        path = tuple(error["loc"])
        message = _message(error, table)
        if error["type"] == "unexpected_keyword_argument":
            message += _unknown_key_hint(path)
        raise source.error(path, message) from None
    except ValueError as e:  # json.dumps of a TOML date or time
        raise ConfigError(f"{source.name}: unsupported value ({e})") from None


def _check(s: Scenario, source: _Source) -> None:
    """Checks across fields and against the installed world (solvers, files)."""
    def need(ok: bool, key: str, message: str):
        if not ok:
            raise source.error(tuple(key.split(".")), message)

    sim = s.simulation
    need(sim.control_hz <= sim.physics_hz, "simulation.control_hz", "must be <= physics_hz")
    need(sim.hydro_hz <= sim.physics_hz, "simulation.hydro_hz", "must be <= physics_hz")
    need(all(len(row) == 4 for row in s.current.table), "current.table",
         "rows must be [t, vx, vy, vz]")
    need(s.control.mode in CONTROL_MODES, "control.mode",
         f"must be one of {', '.join(CONTROL_MODES)}, not {s.control.mode!r}")
    need(s.allocation.method in ALLOCATIONS, "allocation.method",
         f"must be one of {', '.join(ALLOCATIONS)}, not {s.allocation.method!r}")
    need(s.resolution in RESOLUTIONS, "resolution",
         f"must be one of {', '.join(RESOLUTIONS)}, not {s.resolution!r}")
    for key, solver in (("allocation.solver", s.allocation.solver),
                        ("resolution_solver", s.resolution_solver)):
        try:
            check_solver(solver)
        except SolverNotFound as e:
            raise source.error(tuple(key.split(".")), str(e)) from e
    _check_guidance(s, need)
    _check_avoidance(s, need)
    _check_faults(s, need)
    need(not s.robot or s.robot_path.is_file(), "robot", f"file not found: {s.robot_path}")
    for key in ("target_position", "target_rpy_deg"):
        value = getattr(s.control.pose, key)
        need(len(value) in (0, 3), f"control.pose.{key}", "expected 3 numbers")


def _check_guidance(s: Scenario, need) -> None:
    g = s.guidance
    need(g.path in PATHS, "guidance.path", f"must be one of {PATHS}, not {g.path!r}")
    need(all(len(w) == 3 for w in g.waypoints), "guidance.waypoints", "rows must be [x, y, z]")
    if s.control.mode == "path_following":
        need(bool(g.waypoints) != bool(g.path), "guidance.waypoints",
             "give either waypoints or a generated path, not both or neither")
    if g.path == "spiral":
        need(len(g.spiral_start) == 2, "guidance.spiral_start", "expected [x, y]")
        need(len(g.spiral_z) in (0, 2), "guidance.spiral_z", "expected [z_start, z_end]")
        need(g.spiral_turns == int(g.spiral_turns), "guidance.spiral_turns",
             "must be a whole number")


def _check_faults(s: Scenario, need) -> None:
    """Fallback chain and thruster failures (the thruster count is checked with the robot)."""
    chain = s.resolution_fallback
    for k, name in enumerate(chain):
        if name == "srmtp":
            need(k == len(chain) - 1, "resolution_fallback", "srmtp must come last")
            continue
        try:
            check_solver(name)
        except SolverNotFound as e:  # need() raises the ConfigError, e as its context
            need(False, "resolution_fallback", str(e))
    f = s.faults
    need(f.mode in FAULT_MODES, "faults.mode",
         f"must be one of {', '.join(FAULT_MODES)}, not {f.mode!r}")
    need(all(j >= 1 for j in f.thrusters), "faults.thrusters",
         "thrusters are numbered from 1")
    need(len(set(f.thrusters)) == len(f.thrusters), "faults.thrusters", "repeated thruster")


def _check_avoidance(s: Scenario, need) -> None:
    a = s.avoidance
    need(a.form in AVOIDANCE_FORMS, "avoidance.form",
         f"must be one of tasks, damper (or empty), not {a.form!r}")
    need((a.safety or a.radius) < (a.influence or a.radius + 1.0), "avoidance.influence",
         "must exceed the safety distance (safety, or radius when safety = 0)")
    if s.control.mode == "collision_avoidance":
        need(bool(a.scene), "avoidance.scene", "missing: the obstacle scene MJCF")
        need(len(a.goal) == 3, "avoidance.goal", "expected [x, y, z]")
    if a.scene:
        need(s.scene_path.is_file(), "avoidance.scene", f"file not found: {s.scene_path}")


def parse_override(text: str) -> tuple[tuple[str, ...], object]:
    """``"control.dynamic.kp=[1,1,1,1,1,1]"`` -> (key path, value); the value is read as TOML
    (numbers, booleans, lists, quoted strings), or taken as a bare string."""
    key, sep, raw = text.partition("=")
    path = tuple(k.strip() for k in key.strip().split("."))
    if not sep or not all(path):
        raise ConfigError(f"--set {text!r}: expected section.key=value")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return path, value


def _apply(table: dict, path: tuple[str, ...], value) -> None:
    node = table
    for name in path[:-1]:
        child = node.setdefault(name, {})
        if not isinstance(child, dict):
            raise ConfigError(f"--set {'.'.join(path)}: {name} is not a table")
        node = child
    node[path[-1]] = value


# keyword overrides of the CLI: the key they set and the flag that names them in errors
CLI_SHORTHANDS = {
    "allocation_method": ("allocation.method", "--allocation"),
    "allocation_solver": ("allocation.solver", "--solver"),
    "resolution_solver": ("resolution_solver", "--solver"),
    "resolution": ("resolution", "--resolution"),
    "duration_s": ("duration_s", "duration_s"),
}


def load_scenario(path: str | Path, sets=(), **overrides) -> Scenario:
    """Read and validate a scenario TOML.

    ``sets`` are ``section.key=value`` strings (the CLI's ``--set``); ``overrides`` are
    dotted keys with values (``{"allocation.method": "qp"}``; None is ignored), with the
    CLI shorthands ``allocation_method`` / ``allocation_solver``. Both are applied to the
    file's table before validation, so they are checked like the file itself.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: scenario file not found")
    try:
        text = path.read_text()
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path.name}: malformed TOML ({e})") from e
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path.name}: not a text file ({e.reason})") from e
    labels = {}
    for item in sets:
        key, value = parse_override(item)
        _apply(table, key, value)
        labels[key] = f"--set {'.'.join(key)}"
    for name, value in overrides.items():
        if value is not None:
            key = tuple(CLI_SHORTHANDS.get(name, (name,))[0].split("."))
            _apply(table, key, value)
            labels[key] = CLI_SHORTHANDS.get(name, (name, f"--set {name}"))[1]
    table["source"] = str(path)
    source = _Source(path.name, text, labels)
    scenario = _validate(table, source)
    _check(scenario, source)
    return scenario


def schema_markdown() -> str:
    """The scenario-file reference (every table and key, type, default, description)."""
    schema = _ADAPTER.json_schema()
    defs = schema.get("$defs", {})
    lines = ["# Scenario file reference", "",
             "Generated from the schema in `usm_qp/scenarios/config.py` by "
             "`python -m usm_qp.scenarios.reference > docs/scenario_reference.md`; "
             "a test keeps it current.", ""]

    def table(name: str, node: dict, prefix: str) -> None:
        lines.extend([f"## `{prefix or 'top level'}`", "", node.get("description", ""), "",
                      "| key | type | default | description |", "|---|---|---|---|"])
        subtables = []
        for key, prop in node["properties"].items():
            if key == "source":
                continue
            ref = prop.get("$ref") or (prop.get("allOf") or [{}])[0].get("$ref")
            if ref:
                subtables.append((key, defs[ref.split("/")[-1]]))
                continue
            kind = prop.get("type", "")
            default = f"`{json.dumps(prop['default'])}`" if "default" in prop else "required"
            lines.append(f"| `{key}` | {kind} | {default} | {prop.get('description', '')} |")
        lines.append("")
        for key, sub in subtables:
            table(key, sub, f"{prefix}.{key}" if prefix else key)

    table("Scenario", schema, "")
    return "\n".join(lines) + "\n"

