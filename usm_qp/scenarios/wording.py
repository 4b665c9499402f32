"""How scenario errors are worded: ``file:line: [table] key: message``, or the CLI flag
that set the key (``--set avoidance.radius: message``), for the loader's own checks and for
the ones made when a scenario is built (:meth:`Scenario.config_error`)."""

from __future__ import annotations

from pathlib import Path

from usm_qp.errors import ConfigError


def _display(keys: tuple[str, ...]) -> str:
    """``('control', 'dynamic', 'kp')`` -> ``[control.dynamic] kp``; top level: ``kp``."""
    if len(keys) <= 1:
        return keys[0] if keys else "(file)"
    return f"[{'.'.join(keys[:-1])}] {keys[-1]}"


def _line_of(text: str, keys: tuple[str, ...]) -> int | None:
    """Line (1-based) of the key at ``keys`` in a TOML text, or of its table's header."""
    table, key = ".".join(keys[:-1]), keys[-1] if keys else ""
    current, header_line = "", None
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line.startswith("[") and not line.startswith("[["):
            current = line.strip("[]").strip()
            if current == ".".join(keys) or current == table:
                header_line = header_line or number
            continue
        if current == table and line.split("=")[0].strip() == key and "=" in line:
            return number
    return header_line


def key_error(scenario, keys: tuple[str, ...], message: str,
              text: str | None = None) -> ConfigError:
    """``file:line: [table] key: message``, or ``FLAG: message`` for a key set on the
    command line; ``text`` is the file's text (read from ``scenario.source`` if None).

    ``scenario`` is a Scenario, or anything with its ``name``, ``source`` and
    ``_overridden`` (the key paths set on the command line, with their flags)."""
    if keys in scenario._overridden:
        return ConfigError(f"{scenario._overridden[keys]}: {message}")
    source = Path(scenario.source) if scenario.source else None
    if source is None:
        return ConfigError(f"scenario {scenario.name!r}: {_display(keys)}: {message}")
    if text is None:
        try:
            text = source.read_text()
        except (OSError, UnicodeDecodeError):
            text = ""
    line = _line_of(text, keys) if keys else None
    where = f"{source.name}:{line}" if line else source.name
    return ConfigError(f"{where}: {_display(keys)}: {message}")
