"""The shipped scenarios, by name: ``usm-qp run ca_single_tb`` from any folder.

The scenario files that come with the package live in ``usm_qp/data/tasks``
(:data:`usm_qp.paths.TASKS_DIR`, found with :mod:`importlib.resources`, so a wheel
installed anywhere has them; in a checkout the top-level ``tasks/`` is a link to it).
A scenario is named by its file stem. :func:`find_scenario` turns what a user typed into
a file: a bare name (no folder, no ``.toml``) is a shipped scenario, anything else a path
(``tasks/ca_single_tb.toml``, ``~/cases/my_usm.toml``).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from usm_qp.errors import ConfigError
from usm_qp.paths import TASKS_DIR


@dataclass(frozen=True)
class ShippedScenario:
    """A scenario file of the package: its name (the file stem), path and description."""

    name: str
    path: Path
    description: str


def _description(path: Path) -> str:
    try:
        return str(tomllib.loads(path.read_text()).get("description", ""))
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):
        return ""  # a shipped file that does not parse is reported when it is run


def shipped_scenarios() -> tuple[ShippedScenario, ...]:
    """Every shipped scenario, sorted by name, with the ``description`` line of its file."""
    return tuple(ShippedScenario(p.stem, p, _description(p))
                 for p in sorted(TASKS_DIR.glob("*.toml")))


def _looks_like_a_path(text: str) -> bool:
    return text.endswith(".toml") or "/" in text or "\\" in text or text.startswith(("~", "."))


def find_scenario(name_or_path: str | Path) -> Path:
    """The scenario file meant by ``name_or_path``: a shipped scenario's name or a path.

    A :class:`~pathlib.Path`, or a string with a folder or a ``.toml`` suffix, is a file
    that must exist; a bare word is a shipped scenario's name (or, failing that, a file
    of that name). Anything else raises :class:`~usm_qp.errors.ConfigError` listing the
    shipped names.
    """
    shipped = {s.name: s.path for s in shipped_scenarios()}
    names = ", ".join(shipped)
    if isinstance(name_or_path, Path) or _looks_like_a_path(str(name_or_path)):
        path = Path(name_or_path).expanduser()
        if path.is_file():
            return path
        raise ConfigError(f"{name_or_path}: scenario file not found (shipped scenarios: "
                          f"{names})")
    name = str(name_or_path)
    if name in shipped:
        return shipped[name]
    if Path(name).is_file():
        return Path(name)
    raise ConfigError(f"unknown scenario {name!r}: neither a file nor a shipped scenario "
                      f"(shipped: {names})")
