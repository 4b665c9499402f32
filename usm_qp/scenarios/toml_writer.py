"""TOML text of a scenario's values: the inverse of :func:`tomllib.loads` for what a
scenario holds (tables of strings, booleans, numbers and nested lists of them).

Lists are written inline (``kp = [2.0, 2.0, 2.0, 1.0, 1.0, 1.0]``), tables as dotted
headers (``[control.dynamic]``), numbers by ``repr`` (the shortest text that reads back
to the same float), strings as basic strings with every character TOML does not allow
raw escaped. ``None`` has no TOML form: a key whose value is None is left out (for a
scenario that is what unsets an optional key). tests/test_results.py checks the round
trip through :mod:`tomllib` on every shipped scenario and on adversarial strings.
"""

from __future__ import annotations

import math
import re

from usm_qp.errors import ResultsError

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
            "\r": "\\r"}


def _string(text: str) -> str:
    """A TOML basic string: quote, backslash and control characters escaped."""
    out = []
    for ch in text:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else _string(key)


def _value(value, where: str) -> str:
    """One TOML value (a list inline, recursively)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ResultsError(f"{where}: {value} has no place in a scenario file")
        return repr(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v, where) for v in value) + "]"
    raise ResultsError(f"{where}: cannot write a {type(value).__name__} as TOML")


def _table(lines: list[str], table: dict, path: tuple[str, ...]) -> None:
    """Append ``table``'s plain keys, then each sub-table under its dotted header."""
    subtables = []
    for key, value in table.items():
        if value is None:
            continue
        if isinstance(value, dict):
            subtables.append((key, value))
        else:
            lines.append(f"{_key(key)} = {_value(value, '.'.join((*path, key)))}")
    for key, value in subtables:
        header = ".".join(_key(k) for k in (*path, key))
        lines.extend(["", f"[{header}]"])
        _table(lines, value, (*path, key))


def toml_text(data: dict, comment: str = "") -> str:
    """``data`` (nested dicts of TOML values; None left out) as TOML text, after
    ``comment`` (each line prefixed with ``#``)."""
    lines = [f"# {line}".rstrip() for line in comment.splitlines()]
    _table(lines, data, ())
    return "\n".join(lines).lstrip("\n") + "\n"
