"""The registry of control modes: what ``[control] mode`` may name and how each is built.

A mode is a name, a one-line description and a builder
``build(robot, scenario, q0) -> Controller`` (the controller protocol of
:mod:`usm_qp.control.controllers`). The built-in modes (``none``, ``open_loop``,
``station_keeping``, ``path_following``, ``collision_avoidance``) are registered by
:mod:`usm_qp.scenarios.runner`; :func:`register_control_mode` adds another, which scenario
files can then name (docs/architecture.md, "Add a controller mode"). Validation of a
scenario refuses a name that is not registered and lists the ones that are.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from usm_qp.checks import as_name
from usm_qp.errors import ConfigError


@dataclass(frozen=True)
class ControlMode:
    """A registered control mode: its name, what it does, and its builder."""

    name: str
    description: str
    build: Callable  # (robot, scenario, q0) -> Controller


CONTROL_MODES: dict[str, ControlMode] = {}


def register_control_mode(name: str, build: Callable, description: str) -> ControlMode:
    """Register ``build(robot, scenario, q0) -> Controller`` as ``[control] mode = name``.

    An existing name is replaced (so a user can override a built-in mode). Returns the
    :class:`ControlMode`.
    """
    name = as_name(name, "register_control_mode: name", error=ConfigError)
    if not callable(build):
        raise ConfigError(f"register_control_mode: build must be callable, got {build!r}")
    description = as_name(description, "register_control_mode: description",
                          error=ConfigError)
    mode = CONTROL_MODES[name] = ControlMode(name, description, build)
    return mode


def check_control_mode(name: str) -> str:
    """``name`` if it is a registered mode; ValueError (for the schema) listing them."""
    if name not in CONTROL_MODES:
        raise ValueError(f"must be one of {', '.join(CONTROL_MODES)}, got {name!r}")
    return name
