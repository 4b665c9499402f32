"""Parameter objects: one validated, frozen pydantic model per component.

A component that has parameters (the thrust allocator, the collision-avoidance
controller, the hydrodynamics, ...) declares them once, as a subclass of :class:`Params`
in its own module, and takes an instance of it. The scenario schema
(:mod:`usm_qp.scenarios.config`) uses the same classes as its tables, so a table *is*
the parameter object of its component: no second copy, one set of bounds, one place for
the checks across fields.

Validation is strict: no unknown keys, no string or bool taken for a number, no NaN or
inf, modes as ``Literal`` values, optional values as ``None`` (never "0 means default").
Lists, numpy arrays and numpy scalars are accepted where the field is a tuple or a
number. Built from Python, a bad value raises the model's ``error`` class (a
:class:`~usm_qp.errors.UsmQpError` subclass) naming the field; read from a scenario file,
the loader turns pydantic's errors into ``file:line: [table] key: message``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from usm_qp.errors import ParameterError, UsmQpError

STRICT = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False,
                    validate_default=True)


def F(default: Any, description: str, **constraints) -> Any:  # noqa: N802 - like Field
    """A parameter field: default, description with its unit, optional bounds
    (``gt``, ``ge``, ``lt``, ``le``, ``min_length``, ...)."""
    return Field(default=default, description=description, **constraints)


def _plain(value: Any) -> Any:
    """numpy arrays and lists as tuples (nested too), numpy scalars as Python numbers."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, list | tuple):
        return tuple(_plain(v) for v in value)
    if isinstance(value, np.generic):
        return value.item()
    return value


def validation_message(error: dict) -> str:
    """One pydantic error as ``key: message, got VALUE``."""
    where = ".".join(str(p) for p in error["loc"]) or "(value)"
    if error["type"] == "extra_forbidden":
        return f"{where}: unknown parameter"
    if error["type"] == "missing":
        return f"{where}: missing required parameter"
    if error["type"] == "value_error":  # a validator's own message: no "got" dump
        message = str(error.get("ctx", {}).get("error", error["msg"]))
        return message if where == "(value)" else f"{where}: {message}"
    message = error["msg"][0].lower() + error["msg"][1:]
    return f"{where}: {message}, got {error.get('input')!r}"


class _ParamsMeta(type(BaseModel)):
    """Turns pydantic's ValidationError into the model's ``error`` when a user builds a
    parameter object (``AvoidanceParams(radius=-1)``); nested validation (a scenario
    file's tables) does not pass through here and keeps pydantic's error locations."""

    def __call__(cls, *args: Any, **kwargs: Any):
        try:
            return super().__call__(*args, **kwargs)
        except ValidationError as e:
            raise cls.error(f"{cls.__name__}: {validation_message(e.errors()[0])}") from None


class Params(BaseModel, metaclass=_ParamsMeta):
    """Base of every parameter object: strict, frozen, errors in the project's words.

    Subclasses set ``error`` (the UsmQpError subclass their component raises) and declare
    fields with :func:`F`. Cross-field checks are ``@model_validator(mode="after")``
    methods that raise ``ValueError``; they then apply to Python and scenario files alike.
    """

    model_config = STRICT
    error: ClassVar[type[UsmQpError]] = ParameterError

    @model_validator(mode="before")
    @classmethod
    def _normalise(cls, data: Any) -> Any:
        if isinstance(data, dict):
            return {k: _plain(v) for k, v in data.items()}
        return data

    def replace(self, **changes: Any) -> Params:
        """A copy with ``changes`` applied and validated again."""
        return type(self)(**{**self.model_dump(), **changes})
