"""Argument checks for every public constructor and call: one place, one message style.

Each function returns the value in its canonical form (a float, an int, a float array)
or raises the given :class:`~usm_qp.errors.UsmQpError` subclass with a message that
names the argument and the problem::

    as_float(-1.0, "ThrustAllocator: damping", ge=0.0, error=AllocationError)
    # AllocationError: ThrustAllocator: damping must be >= 0, got -1.0

``what`` is the argument's name as a user reads it (``"HQP: damping"``, ``"task 'x':
gain"``). These checks run at construction time and at API boundaries, never on a
control tick's hot path (checks in constructors, trusted data below them). The one
per-tick function here, :func:`clip_into`, checks nothing: it keeps trusted arrays within
their limits (joint references, thrust commands, integrators).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Sequence

import numpy as np

from usm_qp.errors import ParameterError, UsmQpError

Error = type[UsmQpError]


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def as_float(value, what: str, *, error: Error = ParameterError, gt: float | None = None,
             ge: float | None = None, le: float | None = None, lt: float | None = None,
             allow_inf: bool = False) -> float:
    """A real number (not a bool or a string), finite unless ``allow_inf``, within the
    bounds given (``gt``/``ge`` below, ``lt``/``le`` above)."""
    if not _is_number(value):
        raise error(f"{what} must be a number, got {value!r}")
    x = float(value)
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise error(f"{what} must be finite, got {value!r}")
    for bound, ok, word in ((gt, lambda b: x > b, ">"), (ge, lambda b: x >= b, ">="),
                            (lt, lambda b: x < b, "<"), (le, lambda b: x <= b, "<=")):
        if bound is not None and not ok(bound):
            raise error(f"{what} must be {word} {bound:g}, got {value!r}")
    return x


def as_optional_float(value, what: str, **kwargs) -> float | None:
    """None, or :func:`as_float` of ``value``."""
    return None if value is None else as_float(value, what, **kwargs)


def as_int(value, what: str, *, error: Error = ParameterError, ge: int | None = None,
           lt: int | None = None) -> int:
    """An integer (Python or numpy, not a bool or a float), ``ge <= value < lt``."""
    if not isinstance(value, numbers.Integral) or isinstance(value, bool | np.bool_):
        raise error(f"{what} must be an integer, got {value!r}")
    n = int(value)
    if ge is not None and n < ge:
        raise error(f"{what} must be >= {ge}, got {n}")
    if lt is not None and n >= lt:
        raise error(f"{what} must be < {lt}, got {n}")
    return n


def as_bool(value, what: str, *, error: Error = ParameterError) -> bool:
    """True or False (Python or numpy bools only: 0, 1 and strings are refused)."""
    if not isinstance(value, bool | np.bool_):
        raise error(f"{what} must be true or false, got {value!r}")
    return bool(value)


def as_choice(value, what: str, choices: Iterable[str], *,
              error: Error = ParameterError) -> str:
    """One of ``choices`` (strings), else an error listing them."""
    choices = tuple(choices)
    if not isinstance(value, str) or value not in choices:
        raise error(f"{what} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


def as_name(value, what: str, *, error: Error = ParameterError) -> str:
    """A non-empty string."""
    if not isinstance(value, str) or not value:
        raise error(f"{what} must be a non-empty string, got {value!r}")
    return value


def _numeric_array(value, what: str, error: Error) -> np.ndarray:
    """``value`` as a float array; strings, bools, None and ragged nests are refused."""
    if value is None or isinstance(value, str | bytes | bool | np.bool_):
        raise error(f"{what} must be numeric, got {value!r}")
    try:
        a = np.asarray(value)
    except (TypeError, ValueError) as e:  # ragged nests
        raise error(f"{what} is not a numeric array ({e})") from None
    if a.dtype.kind not in "iuf":  # bool, complex, object, str arrays
        raise error(f"{what} must hold real numbers, got {a.dtype} values")
    return a.astype(float, copy=True)


def _check_finite(a: np.ndarray, what: str, error: Error, allow_inf: bool) -> None:
    if np.isnan(a).any() or (not allow_inf and np.isinf(a).any()):
        raise error(f"{what} contains {'NaN' if allow_inf else 'NaN or inf'}")


def as_vector(value, what: str, dim: int | None = None, *, error: Error = ParameterError,
              broadcast: bool = False, allow_inf: bool = False) -> np.ndarray:
    """A 1-D float array (a new copy) of length ``dim`` (any when None).

    ``broadcast``: a scalar is repeated ``dim`` times (gains given as one number).
    """
    a = _numeric_array(value, what, error)
    if a.ndim == 0 and broadcast and dim is not None:
        a = np.full(dim, float(a))
    if a.ndim != 1:
        raise error(f"{what} must be a vector, got shape {a.shape}")
    if dim is not None and a.shape != (dim,):
        expected = f"{dim} numbers" + (" or one" if broadcast else "")
        raise error(f"{what} must have {expected}, got {a.shape[0]}")
    _check_finite(a, what, error, allow_inf)
    return a


def as_matrix(value, what: str, shape: Sequence[int | None] = (None, None), *,
              error: Error = ParameterError, allow_inf: bool = False) -> np.ndarray:
    """A 2-D float array (a new copy); ``shape`` entries that are None are free."""
    a = _numeric_array(value, what, error)
    if a.ndim != 2:
        raise error(f"{what} must be a 2-D array, got shape {a.shape}")
    if any(want is not None and got != want for got, want in zip(a.shape, shape, strict=True)):
        expected = " x ".join("any" if s is None else str(s) for s in shape)
        raise error(f"{what} must be {expected}, got {a.shape[0]} x {a.shape[1]}")
    _check_finite(a, what, error, allow_inf)
    return a


def as_nonnegative_vector(value, what: str, dim: int | None = None, *,
                          error: Error = ParameterError, broadcast: bool = True,
                          allow_inf: bool = False) -> np.ndarray:
    """:func:`as_vector` whose entries are all >= 0 (gains, limits)."""
    a = as_vector(value, what, dim, error=error, broadcast=broadcast, allow_inf=allow_inf)
    if (a < 0).any():
        raise error(f"{what} must be >= 0, got {value!r}")
    return a


def clip_into(x: np.ndarray, lower, upper, out: np.ndarray | None = None) -> np.ndarray:
    """min(max(x, lower), upper) elementwise into ``out`` (default: x itself, in place),
    returned: np.clip's numbers (NaN stays NaN) without its wrapper's ~1 us a call, for
    the per-tick limits of the closed loop. Trusts its arguments (no checks)."""
    out = x if out is None else out
    return np.minimum(np.maximum(x, lower, out=out), upper, out=out)
