"""The task abstraction (thesis eq. 3.1-3.2): a task variable's Jacobian and bounds on its rate.

A task contributes, at one tick, rows ``lower <= J zeta <= upper`` (:class:`TaskRows`):

* equality (CLIK, eq. 3.4): ``lower = upper = sigma_dot_d + K (sigma_d - sigma)``;
* inequality: ``A zeta <= b`` is ``lower = -inf, upper = b``;
* set-based: ``sigma_min <= sigma <= sigma_max`` as the velocity damper
  ``K (sigma_min - sigma) <= J zeta <= K (sigma_max - sigma)``.

A new task subclasses :class:`Task` and implements :meth:`Task.rows` (or, for a task
variable with a feedback law, :class:`FeedbackTask`'s ``value`` and ``jacobian``); it never
touches a resolution. A :class:`TaskRows` may have zero rows (``J`` of shape ``(0, nv)``):
that is how a task says "inactive this tick".

How the resolutions read the rows (the contract with every task, collision avoidance
included):

* **EQUALITY** rows (from EQUALITY-kind TaskRows, ``lower == upper``) are always
  enforced at their level: SRMTP inverts them (thesis eq. 3.5), HQP minimises
  ``||J zeta - target||^2`` at that level.
* **INEQUALITY / SET** rows (``lower <= J zeta <= upper``, either side may be inf):
  HQP keeps them as linear inequalities with one slack per row, at any level, and holds
  every lower level to the slack it reached. SRMTP has no inequalities, so it uses the
  activation rule of thesis eq. 4.19 at velocity level: every row starts the tick
  inactive; eq. 3.5 is accumulated level by level and after each level k the inactive
  rows of levels 1..k are checked against the zeta so far. Rows that it violates by more
  than ``SRMTP(activation_tol=...)`` (on the highest such level) are activated: they
  enter eq. 3.5 as equalities at the violated bound, the solution is recomputed from
  that level down, and they stay active for the rest of the tick. The returned zeta
  violates no inactive row; an active row holds exactly on level 1 and as well as eq. 3.5
  solves its level below. Each tick starts afresh (no memory, so no hysteresis).
* A **stateful** task that wants the thesis' own hysteresis (eq. 4.19-4.20: activate when
  ``sigma < R_o``, deactivate when ``sigma >= R_o`` and the obstacle is no longer in the
  way) decides activation itself in :meth:`Task.rows`: when active it returns
  EQUALITY-kind rows (the position-norm CLIK ``J_n zeta = K (R_o - sigma)``), when
  inactive it returns zero rows. Both resolutions then treat it identically. A task that
  prefers HQP's native handling returns INEQUALITY rows (e.g. the velocity damper
  ``-n^T J zeta <= xi (d - d_s) / (d_i - d_s)``); under SRMTP those follow the rule above.

Tasks read kinematics from the shared :class:`~usm_qp.kinematics.KinematicState` of the
tick and never recompute forward kinematics.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from usm_qp.errors import TaskError


class TaskKind(StrEnum):
    """How a task's rows are read (see the module docstring for each resolution's rule)."""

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

    @classmethod
    def trusted(cls, name: str, J: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                kind: TaskKind, info: dict | None = None) -> TaskRows:
        """Rows without the constructor's checks, for a task's hot path.

        The caller guarantees float arrays of shapes (m, nv), (m,), (m,), a finite J and
        no NaN bound (e.g. a Jacobian from Pinocchio and targets checked when set).
        """
        rows = object.__new__(cls)
        rows.__dict__.update(name=name, J=J, lower=lower, upper=upper, kind=kind,
                             info={} if info is None else info)  # frozen: bypass __setattr__
        return rows

    @classmethod
    def empty(cls, name: str, nv: int, kind: TaskKind, info: dict | None = None) -> TaskRows:
        """Zero rows (``J`` of shape ``(0, nv)``): an inactive task this tick."""
        return cls(name, np.zeros((0, nv)), np.zeros(0), np.zeros(0), kind, dict(info or {}))

    @property
    def dim(self) -> int:
        """Number of rows m."""
        return self.J.shape[0]

    @property
    def nv(self) -> int:
        """Number of columns: the size of zeta."""
        return self.J.shape[1]

    @property
    def target(self) -> np.ndarray:
        """Desired rate of an equality task (eq. 3.4's sigma_dot_d + K sigma_tilde)."""
        return self.lower


class Task(ABC):
    """A control task: name, kind, and its rows at the current kinematic state.

    Subclasses call ``super().__init__(name, kind)``, which validates both.
    """

    name: str
    kind: TaskKind

    def __init__(self, name: str, kind: TaskKind):
        if not isinstance(name, str) or not name:
            raise TaskError(f"task name must be a non-empty string, got {name!r}")
        if not isinstance(kind, TaskKind):
            raise TaskError(f"task {name!r}: kind must be a TaskKind, got {kind!r}")
        self.name = name
        self.kind = kind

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


def require_state(name: str, state):
    """Return ``state`` or raise a TaskError naming a task that needs kinematics."""
    if state is None:
        raise TaskError(f"task {name!r} needs a KinematicState (call rows(robot.state(q)))")
    return state


def check_vector(name: str, what: str, value, dim: int | None = None) -> np.ndarray:
    """A finite float vector (of length ``dim`` if given), else a TaskError naming the task."""
    try:
        v = np.array(value, dtype=float).reshape(-1) if np.ndim(value) <= 1 else None
    except (TypeError, ValueError) as e:
        raise TaskError(f"task {name!r}: {what} is not numeric ({e})") from e
    if v is None:
        raise TaskError(f"task {name!r}: {what} must be a vector, got shape {np.shape(value)}")
    if dim is not None and v.shape != (dim,):
        raise TaskError(f"task {name!r}: {what} has shape {v.shape}, expected ({dim},)")
    if not np.all(np.isfinite(v)):
        raise TaskError(f"task {name!r}: {what} contains NaN or inf")
    return v


class FeedbackTask(Task):
    """A task variable sigma with CLIK feedback (thesis eq. 3.2 and 3.4).

    Subclasses give ``value(state)`` (sigma) and ``jacobian(state)`` (J_T, sigma_dot =
    J_T zeta); this class turns them into rows. EQUALITY: ``J zeta = sigma_dot_d +
    K (sigma_d - sigma)``. SET (``sigma_min <= sigma <= sigma_max``): the velocity damper
    ``K (sigma_min - sigma) <= J zeta <= K (sigma_max - sigma)``.
    """

    kind = TaskKind.EQUALITY
    desired: np.ndarray  # sigma_d (equality)
    rate: np.ndarray  # sigma_dot_d (equality feed-forward)
    gain: np.ndarray  # K, one entry per row
    lower_bound: np.ndarray  # sigma_min (set)
    upper_bound: np.ndarray  # sigma_max (set)

    @abstractmethod
    def value(self, state) -> np.ndarray:
        """The task variable sigma at ``state``."""

    @abstractmethod
    def jacobian(self, state) -> np.ndarray:
        """The task Jacobian J_T (m x nv) with sigma_dot = J_T zeta (eq. 3.2)."""

    def error(self, state) -> np.ndarray:
        """sigma_d - sigma (equality tasks); subclasses on manifolds override it."""
        return self.desired - self.value(state)

    def rows(self, state=None) -> TaskRows:
        """The rows of eq. 3.4 (equality) or of the set-based velocity damper."""
        state = require_state(self.name, state)
        J = self.jacobian(state)
        if self.kind is TaskKind.EQUALITY:
            v = self.rate + self.gain * self.error(state)
            return TaskRows.trusted(self.name, J, v, v, self.kind)
        sigma = self.value(state)
        lower = self.gain * (self.lower_bound - sigma)
        upper = self.gain * (self.upper_bound - sigma)
        return TaskRows.trusted(self.name, J, lower, upper, self.kind)
