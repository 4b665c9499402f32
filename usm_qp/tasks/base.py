"""The task abstraction (thesis eq. 3.1-3.2): a task variable's Jacobian and bounds on its rate.

A task contributes, at one tick, rows ``lower <= J zeta <= upper`` (:class:`TaskRows`):

* equality (CLIK, eq. 3.4): ``lower = upper = sigma_dot_d + K (sigma_d - sigma)``;
* inequality: ``A zeta <= b`` is ``lower = -inf, upper = b``;
* set-based: ``sigma_min <= sigma <= sigma_max`` as the velocity damper
  ``K (sigma_min - sigma) <= J zeta <= K (sigma_max - sigma)``.

A new task subclasses :class:`Task` and implements :meth:`Task.rows`; it never touches a
resolution. Tasks read kinematics from the shared :class:`~usm_qp.kinematics.KinematicState`
of the tick and never recompute forward kinematics.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from usm_qp.errors import TaskError


class TaskKind(str, Enum):
    EQUALITY = "equality"
    INEQUALITY = "inequality"
    SET = "set"


@dataclass(frozen=True)
class TaskRows:
    """A task's linear rows at one tick: ``lower <= J zeta <= upper`` (thesis eq. 3.2)."""

    name: str
    J: np.ndarray  # (m, nv)
    lower: np.ndarray  # (m,), -inf where unbounded below
    upper: np.ndarray  # (m,), +inf where unbounded above
    kind: TaskKind
    info: dict = field(default_factory=dict)  # task-specific diagnostics (e.g. distances)

    def __post_init__(self) -> None:
        J = np.atleast_2d(np.asarray(self.J, dtype=float))
        lower = np.atleast_1d(np.asarray(self.lower, dtype=float))
        upper = np.atleast_1d(np.asarray(self.upper, dtype=float))
        if lower.shape != (J.shape[0],) or upper.shape != (J.shape[0],):
            raise TaskError(
                f"task {self.name!r}: J has {J.shape[0]} rows but bounds have shapes "
                f"{lower.shape} and {upper.shape}"
            )
        if not np.all(np.isfinite(J)):
            raise TaskError(f"task {self.name!r}: Jacobian contains NaN or inf")
        if np.any(np.isnan(lower)) or np.any(np.isnan(upper)):
            raise TaskError(f"task {self.name!r}: bounds contain NaN")
        if np.any(lower > upper):
            raise TaskError(f"task {self.name!r}: a lower bound exceeds its upper bound")
        if self.kind is TaskKind.EQUALITY and not np.all(np.isfinite(lower)):
            raise TaskError(f"task {self.name!r}: desired rate contains inf")
        object.__setattr__(self, "J", J)
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    @property
    def dim(self) -> int:
        return self.J.shape[0]

    @property
    def target(self) -> np.ndarray:
        """Desired rate of an equality task (eq. 3.4's sigma_dot_d + K sigma_tilde)."""
        return self.lower


class Task(ABC):
    """A control task: name, kind, and its rows at the current kinematic state."""

    name: str
    kind: TaskKind

    @abstractmethod
    def rows(self, state=None) -> TaskRows:
        """The task's rows ``lower <= J zeta <= upper`` at ``state`` (a KinematicState)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


def check_gain(name: str, gain, dim: int) -> np.ndarray:
    """Validate a task gain (scalar or per-row) at construction time; returns a (dim,) array."""
    K = np.broadcast_to(np.asarray(gain, dtype=float), (dim,)).copy() if np.ndim(gain) == 0 \
        else np.asarray(gain, dtype=float)
    if K.shape != (dim,):
        raise TaskError(f"task {name!r}: gain has shape {K.shape}, expected scalar or ({dim},)")
    if not np.all(np.isfinite(K)) or np.any(K < 0):
        raise TaskError(f"task {name!r}: gain must be finite and non-negative, got {gain!r}")
    return K
