"""Loading scenario files: TOML -> overrides -> pydantic validation -> cross-checks.

Every failure is one :class:`~usm_qp.errors.ConfigError` naming the file, the line and
the key (``drift.toml:12: [control] thrust: expected 7 values, got 3``), or the CLI flag
(``--set avoidance.radius: ...``) when the value came from an override.
"""

from __future__ import annotations

import json
import tomllib
import typing
from pathlib import Path

from pydantic import TypeAdapter, ValidationError

from usm_qp.control.allocation import check_solver
from usm_qp.errors import ConfigError, SolverNotFound
from usm_qp.scenarios.config import (
    ALLOCATIONS,
    AVOIDANCE_FORMS,
    CONTROL_MODES,
    PATHS,
    RESOLUTIONS,
    Scenario,
    damper_distances,
)
from usm_qp.simulation.faults import FAULT_MODES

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
    safety, influence = damper_distances(a)
    need(safety < influence, "avoidance.influence",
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

