"""Loading scenario files: TOML -> overrides -> validation -> a :class:`Scenario`.

Every failure is one :class:`~usm_qp.errors.ConfigError` naming the file, the line and
the key (``drift.toml:12: [control] thrust: expected 7 values, got 3``), or the CLI flag
(``--set avoidance.radius: ...``) when the value came from an override. The same
wording serves the checks that need the robot or the world, made when a scenario is
built (:meth:`Scenario.config_error`).
"""

from __future__ import annotations

import json
import tomllib
import types
import typing
from pathlib import Path

from pydantic import ValidationError

from usm_qp.errors import ConfigError
from usm_qp.params import Params
from usm_qp.scenarios.config import Scenario
from usm_qp.scenarios.modes import CONTROL_MODES
from usm_qp.scenarios.wording import key_error


def _table_class(annotation) -> type[Params] | None:
    """The Params class of a field annotation (``X`` or ``X | None``), else None."""
    if isinstance(annotation, type) and issubclass(annotation, Params):
        return annotation
    if isinstance(annotation, types.UnionType) or typing.get_origin(annotation) is typing.Union:
        tables = [t for t in typing.get_args(annotation) if _table_class(t)]
        return tables[0] if tables else None
    return None


def _keys_of(loc: tuple) -> tuple[str, ...]:
    """The schema keys that ``loc`` (a pydantic error location) passes through; list
    indices and union tags after the last key are dropped."""
    model, keys = Scenario, []
    for part in loc:
        field = model.model_fields.get(part) if isinstance(part, str) else None
        if field is None:
            break
        keys.append(part)
        model = _table_class(field.annotation)
        if model is None:
            break
    return tuple(keys)


def _holder_field(keys: list[str]):
    """The annotation of the field at ``keys``."""
    return _parent(keys).model_fields[keys[-1]].annotation


def _parent(keys) -> type[Params]:
    """The table class holding the key ``keys[-1]``."""
    model = Scenario
    for name in keys[:-1]:
        model = _table_class(model.model_fields[name].annotation)
    return model


def _blamed(keys: tuple[str, ...], message: str) -> tuple[tuple[str, ...], str]:
    """A check's message ``"key: ..."`` or ``"table.key: ..."`` (relative to the table at
    ``keys``) re-rooted onto that key; a message that opens with a key's name (``"u_min
    has ..."``) is put on that key as it is."""
    model = _table_class(_holder_field(list(keys))) if keys else Scenario
    head, sep, rest = message.partition(": ")
    if sep and " " not in head:
        path, inner = list(keys), model
        for name in head.split("."):
            if inner is None or name not in inner.model_fields:
                break
            path.append(name)
            inner = _table_class(inner.model_fields[name].annotation)
        else:
            return tuple(path), rest
    first = message.split(" ", 1)[0]
    if model is not None and first in model.model_fields:
        return (*keys, first), message
    return keys, message


def _count(value) -> int | None:
    return len(value) if isinstance(value, list | tuple) else None


def _entry_type(keys: tuple[str, ...], indices: tuple[int, ...]):
    """The annotation of the list entry at ``indices`` inside the field at ``keys``."""
    annotation = _holder_field(list(keys))
    for i in indices:
        options = (typing.get_args(annotation) if typing.get_origin(annotation) in
                   (typing.Union, types.UnionType) else (annotation,))
        tuples = [o for o in options if typing.get_origin(o) is tuple]
        if not tuples:
            return None
        args = typing.get_args(tuples[0])
        annotation = args[0] if Ellipsis in args else args[min(i, len(args) - 1)]
    return annotation


def _fixed_length(annotation) -> int | None:
    """n for ``tuple[T1, ..., Tn]`` (also inside ``X | None``), None otherwise."""
    options = (typing.get_args(annotation) if typing.get_origin(annotation) in
               (typing.Union, types.UnionType) else (annotation,))
    for option in options:
        args = typing.get_args(option) if typing.get_origin(option) is tuple else ()
        if args and Ellipsis not in args:
            return len(args)
    return None


def _length_message(error: dict, keys: tuple[str, ...]) -> str | None:
    """"expected n values, got m" for a list of the wrong length (None if it is not)."""
    kind, ctx, value = error["type"], error.get("ctx", {}), error.get("input")
    indices = tuple(p for p in error["loc"][len(keys):] if isinstance(p, int))
    if kind == "missing" and indices:  # a fixed-length list too short: loc ends at the gap
        container, n = indices[:-1], _fixed_length(_entry_type(keys, indices[:-1]))
    elif kind in ("too_short", "too_long"):
        container, n = indices, _fixed_length(_entry_type(keys, indices))
        value = ctx.get("actual_length", _count(value))
    else:
        return None
    got = value if isinstance(value, int) else _count(value)
    if n is None:
        bound = ctx.get("min_length" if kind == "too_short" else "max_length")
        n = f"at {'least' if kind == 'too_short' else 'most'} {bound}"
    where = f"entry {container[-1]}: " if container else ""
    return f"{where}expected {n} value{'' if n == 'at least 1' else 's'}, got {got}"


def _message(error: dict, keys: tuple[str, ...]) -> str:
    """One readable line for one pydantic error at the schema key ``keys``."""
    kind, value, ctx = error["type"], error.get("input"), error.get("ctx", {})
    if kind == "extra_forbidden":
        valid = [k for k in _parent(keys).model_fields if k != "source"]
        return f"unknown key; valid keys: {', '.join(valid)}"
    if kind == "missing" and not isinstance(error["loc"][-1], int):
        return "missing required key"
    length = _length_message(error, keys)
    if length is not None:
        return length
    if kind == "value_error":
        return str(ctx.get("error", error["msg"]))
    msg = error["msg"][0].lower() + error["msg"][1:]
    return f"{msg}, got {value!r}"


class _Unvalidated:
    """What :func:`key_error` needs of a scenario that did not validate."""

    def __init__(self, source: str, overridden: dict):
        self.source, self._overridden, self.name = source, overridden, Path(source).stem


def _validate(table: dict, path: Path, text: str, labels: dict) -> Scenario:
    try:
        scenario = Scenario.model_validate(table)
    except ValidationError as e:
        error = e.errors()[0]
        loc = tuple(error["loc"])
        keys = _keys_of(loc)
        if error["type"] == "extra_forbidden":  # the unknown key itself
            keys = (*keys, str(loc[len(keys)]))
        message = _message(error, keys)
        if error["type"] == "value_error":
            keys, message = _blamed(keys, message)
        raise key_error(_Unvalidated(str(path), labels), keys, message, text) from None
    scenario._overridden = labels
    return scenario


UNSET = object()  # an override that removes a key: ``--set guidance.path=`` (or ``=""``)


def parse_override(text: str) -> tuple[tuple[str, ...], object]:
    """``"control.dynamic.kp=[1,1,1,1,1,1]"`` -> (key path, value); the value is read as TOML
    (numbers, booleans, lists, quoted strings), or taken as a bare string. An empty value
    (``key=`` or ``key=""``) is :data:`UNSET`: the key is removed, so its default applies
    (TOML has no null, so this is how an optional key is unset from the command line)."""
    key, sep, raw = text.partition("=")
    path = tuple(k.strip() for k in key.strip().split("."))
    if not sep or not all(path):
        raise ConfigError(f"--set {text!r}: expected section.key=value")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return path, UNSET if value == "" else value


def _apply(table: dict, path: tuple[str, ...], value) -> None:
    node = table
    for name in path[:-1]:
        child = node.setdefault(name, {})
        if not isinstance(child, dict):
            raise ConfigError(f"--set {'.'.join(path)}: {name} is not a table")
        node = child
    if value is UNSET:
        node.pop(path[-1], None)
    else:
        node[path[-1]] = value


# keyword overrides of the CLI: the key they set and the flag that names them in errors
CLI_SHORTHANDS = {
    "allocation_method": ("allocation.method", "--allocation"),
    "allocation_solver": ("allocation.solver", "--solver"),
    "resolution_solver": ("resolution_solver", "--solver"),
    "resolution": ("resolution", "--resolution"),
    "duration_s": ("duration_s", "duration_s"),
}


def _read(path: Path) -> tuple[str, dict]:
    if not path.is_file():
        raise ConfigError(f"{path}: scenario file not found")
    try:
        text = path.read_text()
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path.name}: malformed TOML ({e})") from e
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path.name}: not a text file ({e.reason})") from e


def load_scenario(path: str | Path, sets=(), **overrides) -> Scenario:
    """Read and validate a scenario TOML.

    ``sets`` are ``section.key=value`` strings (the CLI's ``--set``); ``overrides`` are
    dotted keys with values (``{"allocation.method": "qp"}``; None is ignored), with the
    CLI shorthands ``allocation_method`` / ``allocation_solver``. Both are applied to the
    file's table before validation, so they are checked like the file itself.
    """
    if not isinstance(path, str | Path) or not str(path):
        raise ConfigError(f"load_scenario: path must be a file path, got {path!r}")
    if isinstance(sets, str) or not isinstance(sets, list | tuple) or not all(
            isinstance(item, str) for item in sets):
        raise ConfigError(f"load_scenario: sets must be a list of 'table.key=value' strings, "
                          f"got {sets!r}")
    path = Path(path)
    text, table = _read(path)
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
    return _validate(table, path, text, labels)


def _type_name(prop: dict) -> str:
    """A JSON-schema property's type, in words (``number``, ``array``, ``string or
    unset``)."""
    if "anyOf" in prop:
        kinds = [_type_name(p) for p in prop["anyOf"] if p.get("type") != "null"]
        optional = any(p.get("type") == "null" for p in prop["anyOf"])
        return " or ".join(kinds) + (" (optional)" if optional else "")
    if "enum" in prop:
        return " / ".join(f"`{v}`" for v in prop["enum"])
    return prop.get("type", "")


def _origin(table: type[Params]) -> str:
    """Which component's parameter class a table is (``usm_qp.control.dynamic.DynamicParams``,
    possibly extended by scenario keys), or that it is a scenario table."""
    if table.__module__ != Scenario.__module__:
        return f"The parameter object `{table.__module__}.{table.__qualname__}`."
    components = [c for c in table.__bases__ if issubclass(c, Params) and c is not Params]
    if not components:
        return "A scenario table."
    own = [k for k in table.model_fields if not any(k in c.model_fields for c in components)]
    names = " + ".join(f"`{c.__module__}.{c.__qualname__}`" for c in components)
    extra = f" + the scenario's {', '.join(f'`{k}`' for k in own)}" if own else ""
    return f"The parameter object {names}{extra}."


def _schema_table(lines: list[str], table: type[Params], node: dict, defs: dict,
                  prefix: str) -> None:
    lines.extend([f"## `{prefix or 'top level'}`", "", node.get("description", ""), "",
                  _origin(table) if prefix else "", "",
                  "| key | type | default | description |", "|---|---|---|---|"])
    subtables = []
    for key, prop in node["properties"].items():
        if key == "source":
            continue
        ref = prop.get("$ref") or (prop.get("allOf") or [{}])[0].get("$ref")
        if ref:
            inner = _table_class(table.model_fields[key].annotation)
            subtables.append((key, inner, defs[ref.split("/")[-1]]))
            continue
        default = f"`{json.dumps(prop['default'])}`" if "default" in prop else "required"
        if prop.get("default", 0) is None:
            default = "unset"
        lines.append(f"| `{key}` | {_type_name(prop)} | {default} | "
                     f"{prop.get('description', '')} |")
    lines.append("")
    for key, inner, sub in subtables:
        _schema_table(lines, inner, sub, defs, f"{prefix}.{key}" if prefix else key)


def schema_markdown() -> str:
    """The scenario-file reference (every table and key, type, default, description, and
    the registered control modes)."""
    schema = Scenario.model_json_schema()
    lines = ["# Scenario file reference", "",
             "Generated from the parameter classes that the tables are (see "
             "`usm_qp/scenarios/config.py`) by "
             "`python -m usm_qp.scenarios.reference > docs/scenario_reference.md`; "
             "a test keeps it current. A key left out takes its default; an *unset* "
             "default means the key is optional and its description says what applies "
             "without it.", "", "## Control modes (`[control] mode`)", "",
             "| mode | what it runs |", "|---|---|"]
    lines += [f"| `{m.name}` | {m.description} |" for m in CONTROL_MODES.values()]
    lines.append("")
    _schema_table(lines, Scenario, schema, schema.get("$defs", {}), "")
    return "\n".join(lines) + "\n"
