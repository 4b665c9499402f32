"""Scenario files (``tasks/*.toml``): a small dataclass tree, strictly validated.

Every table maps onto one frozen dataclass; unknown keys, wrong types, wrong lengths and
missing files raise :class:`~usm_qp.errors.ConfigError` naming the file and the key
(``drift.toml: [control] thrust: expected 7 numbers, got 3``). A later issue replaces
this hand-written check with a pydantic schema over the same tree.
"""

from __future__ import annotations

import dataclasses
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path

from usm_qp.control.allocation import check_solver
from usm_qp.errors import ConfigError, SolverNotFound
from usm_qp.paths import DEFAULT_ROBOT, PROJECT_ROOT

CONTROL_MODES = ("none", "open_loop", "station_keeping")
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


@dataclass(frozen=True)
class Scenario:
    """One run: robot, duration, initial state, environment, controller, allocation."""

    name: str
    duration_s: float
    description: str = ""
    robot: str = ""  # MJCF path, relative to the project root; empty: the default robot
    resolution: str = "srmtp"  # for task-stack scenarios (later issues)
    initial: Initial = field(default_factory=Initial)
    simulation: Simulation = field(default_factory=Simulation)
    hydrodynamics: Hydrodynamics = field(default_factory=Hydrodynamics)
    current: Current = field(default_factory=Current)
    control: Control = field(default_factory=Control)
    allocation: Allocation = field(default_factory=Allocation)
    source: str = ""  # the file it came from (set by the loader)

    @property
    def robot_path(self) -> Path:
        """Absolute path of the robot MJCF."""
        return DEFAULT_ROBOT if not self.robot else (PROJECT_ROOT / self.robot).resolve()


def _fail(where: str, key: str, message: str) -> ConfigError:
    return ConfigError(f"{where}: {key}: {message}")


def _convert(value, hint, where: str, key: str):
    """Check one value against a type hint (float, str, tuples of them)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise _fail(where, key, f"expected a number, got {type(value).__name__} {value!r}")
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
    try:
        check_solver(s.allocation.solver)
    except SolverNotFound as e:
        raise _fail(where, "[allocation] solver", str(e)) from e
    need(not s.robot or s.robot_path.is_file(), "robot", f"file not found: {s.robot_path}")
    if s.control.pose.target_position:
        need(len(s.control.pose.target_position) == 3, "[control.pose] target_position",
             "expected 3 numbers")
    if s.control.pose.target_rpy_deg:
        need(len(s.control.pose.target_rpy_deg) == 3, "[control.pose] target_rpy_deg",
             "expected 3 numbers")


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
