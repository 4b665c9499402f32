"""Argument checks of the kinematics API: configurations, velocities, Jacobian requests.

:func:`checked_vector` runs on every state update (thesis eq. 2.4's q and zeta), so its
common case, a float64 array of the right length, costs one type test, one shape test
and one dot product; anything else is converted or refused with a
:class:`~usm_qp.errors.StateError` naming the argument.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from usm_qp.errors import FrameNotFound, ParameterError, StateError


def checked_vector(x, size: int, what: str) -> np.ndarray:
    """``x`` as a float vector of ``size`` finite entries, else StateError naming ``what``."""
    if type(x) is not np.ndarray or x.dtype.char != "d":  # not yet a float array
        if isinstance(x, str | bytes | bool | np.bool_) or x is None or (
                isinstance(x, np.ndarray) and x.dtype.kind not in "iuf"):
            raise StateError(f"{what} is not a numeric array of shape ({size},): got {x!r}")
        try:
            x = np.asarray(x, dtype=float)
        except (TypeError, ValueError) as e:
            raise StateError(f"{what} is not a numeric array ({e})") from None
    if x.shape != (size,):
        raise StateError(f"{what} has shape {x.shape}, expected ({size},)")
    # x @ x is finite iff every entry is (unless it overflows: then check each entry)
    if not math.isfinite(x @ x) and not np.all(np.isfinite(x)):
        raise StateError(f"{what} contains NaN or inf")
    return x


def check_frame_request(frame_id, reference, references: Mapping, n_frames: int) -> None:
    """A Jacobian request: ``reference`` one of ``references`` (ParameterError) and
    ``frame_id`` a frame index 0..n_frames-1, not a bool (FrameNotFound)."""
    if not isinstance(reference, str) or reference not in references:
        raise ParameterError(f"reference must be 'local' or 'world', not {reference!r}")
    if not isinstance(frame_id, int | np.integer) or isinstance(frame_id, bool) \
            or not 0 <= frame_id < n_frames:
        raise FrameNotFound(frame_id, [f"indices 0..{n_frames - 1}"])
