"""The task abstraction (thesis eq. 3.1-3.2): a task variable's Jacobian and bounds on its rate.

A task contributes, at one tick, rows ``lower <= J zeta <= upper`` (:class:`TaskRows`):

* equality (CLIK, eq. 3.4): ``lower = upper = sigma_dot_d + K (sigma_d - sigma)``;
* inequality: ``A zeta <= b`` is ``lower = -inf, upper = b``;
* set-based: ``sigma_min <= sigma <= sigma_max`` as the velocity damper
  ``K (sigma_min - sigma) <= J zeta <= K (sigma_max - sigma)``.

A new task subclasses :class:`FeedbackTask` and gives ``value`` (sigma) and ``jacobian``
(J), or subclasses :class:`Task` and gives :meth:`Task.rows`; it never touches a
resolution (docs/architecture.md, "Add a task"). A :class:`TaskRows` may have zero rows
(``J`` of shape ``(0, nv)``): that is how a task says "inactive this tick".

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
tick and never recompute forward kinematics. ``rows(state)`` always takes the state; the
raw linear tasks ignore it (a stack of only those is evaluated with ``state=None``).
"""

from __future__ import annotations

import numbers
from abc import ABC, abstractmethod
from enum import StrEnum

import numpy as np

from usm_qp.checks import as_bool, as_int, as_name, as_nonnegative_vector, as_vector
from usm_qp.errors import TaskError
from usm_qp.kinematics import Robot


class TaskKind(StrEnum):
    """How a task's rows are read (see the module docstring for each resolution's rule)."""

    EQUALITY = "equality"
    INEQUALITY = "inequality"
    SET = "set"


class TaskRows:
    """A task's linear rows at one tick: ``lower <= J zeta <= upper`` (thesis eq. 3.2).

    ``J`` is (m, nv), ``lower`` and ``upper`` (m,) (-inf / +inf where unbounded), ``kind``
    a TaskKind and ``info`` task-specific diagnostics (e.g. distances). The constructor
    turns anything that is not an array into a float array and checks the shapes (a
    TaskError naming the task); the values (a finite J, no NaN bound, lower <= upper,
    finite equality targets) are checked once per tick for every task of a stack
    together, by :meth:`usm_qp.stack.Stack.evaluate`. Read-only by contract: a resolution
    never writes into the arrays.
    """

    __slots__ = ("name", "J", "lower", "upper", "kind", "info")

    def __init__(self, name: str, J: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 kind: TaskKind, info: dict | None = None):
        if type(J) is not np.ndarray or type(lower) is not np.ndarray \
                or type(upper) is not np.ndarray:
            J, lower, upper = _as_arrays(name, J=J, lower=lower, upper=upper)
        if J.ndim != 2 or lower.ndim != 1 or upper.ndim != 1 or len(lower) != len(J) \
                or len(upper) != len(J):
            raise TaskError(f"task {name!r}: J has shape {J.shape} but bounds lower and upper "
                            f"have shapes {lower.shape} and {upper.shape} (expected (m, nv), "
                            "(m,), (m,))")
        if type(kind) is not TaskKind or type(name) is not str or not name or \
                (info is not None and type(info) is not dict):
            raise _rows_error(name, kind, info)
        self.name, self.J, self.lower, self.upper, self.kind = name, J, lower, upper, kind
        self.info = {} if info is None else info

    def __repr__(self) -> str:
        return f"TaskRows({self.name!r}, {self.kind}, {self.dim} x {self.nv})"

    @classmethod
    def empty(cls, name: str, nv: int, kind: TaskKind, info: dict | None = None) -> TaskRows:
        """Zero rows (``J`` of shape ``(0, nv)``): an inactive task this tick."""
        if type(nv) is not int or nv < 1:  # the common case (robot.nv) without as_int
            nv = as_int(nv, f"task {name!r}: nv", ge=1, error=TaskError)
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


def _as_arrays(name: str, **values) -> tuple[np.ndarray, ...]:
    """The rows as float arrays, or a TaskError naming the task and the argument."""
    out = []
    for what, value in values.items():
        try:
            out.append(np.asarray(value, dtype=float))
        except (TypeError, ValueError) as e:
            raise TaskError(f"task {name!r}: {what} is not numeric ({e})") from None
    return tuple(out)


def _rows_error(name, kind, info) -> TaskError:
    """The TaskError of TaskRows' name, kind or info, naming the one that is wrong."""
    if type(name) is not str or not name:
        return TaskError(f"task rows: name must be a non-empty string, got {name!r}")
    if type(kind) is not TaskKind:
        return TaskError(f"task rows {name!r}: kind must be a TaskKind, got {kind!r}")
    return TaskError(f"task rows {name!r}: info must be a dict or None, got "
                     f"{type(info).__name__}")


class Task(ABC):
    """A control task: name, kind, and its rows at the current kinematic state.

    Subclasses call ``super().__init__(name, kind)``, which validates both, and implement
    :meth:`rows`.
    """

    name: str
    kind: TaskKind
    needs_state: bool = True  # False: rows() ignores the state (raw linear rows)

    def __init__(self, name: str, kind: TaskKind):
        self.name = as_name(name, "task name", error=TaskError)
        if not isinstance(kind, TaskKind):
            raise TaskError(f"task {name!r}: kind must be a TaskKind, got {kind!r}")
        self.kind = kind

    @abstractmethod
    def rows(self, state) -> TaskRows:
        """The task's rows ``lower <= J zeta <= upper`` at ``state`` (a KinematicState)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


def check_robot(name: str, robot) -> Robot:
    """``robot`` if it is a :class:`~usm_qp.kinematics.Robot`, else a TaskError."""
    if not isinstance(robot, Robot):
        raise TaskError(f"task {name!r}: robot must be a usm_qp.Robot, got "
                        f"{type(robot).__name__}")
    return robot


def check_gain(name: str, gain, dim: int, positive: bool = False) -> np.ndarray:
    """A task gain K (scalar or one per row) as a (dim,) array, finite and >= 0 (> 0 when
    ``positive``, as a set-based task needs); a TaskError naming the task otherwise."""
    dim = as_int(dim, f"task {name!r}: dim (rows of the gain)", ge=1, error=TaskError)
    positive = as_bool(positive, f"task {name!r}: positive", error=TaskError)
    K = as_nonnegative_vector(gain, f"task {name!r}: gain", dim, error=TaskError)
    if positive and np.any(K <= 0):
        raise TaskError(f"task {name!r}: a set-based task needs a positive gain, got {gain!r}")
    return K


def is_scalar(value) -> bool:
    """A real number (not a bool): a vector of one entry, or one value for every row."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def check_vector(name: str, what: str, value, dim: int | None = None) -> np.ndarray:
    """A finite float vector (of length ``dim`` if given; a scalar is one entry), else a
    TaskError naming the task and the argument."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == 1 \
            and (dim is None or len(value) == dim) and np.isfinite(value).all():
        return value.copy()  # the common case, without as_vector's conversions
    if is_scalar(value):
        value = [value]
    v = as_vector(value, f"task {name!r}: {what}", error=TaskError)
    if dim is not None and v.shape != (dim,):
        raise TaskError(f"task {name!r}: {what} has shape {v.shape}, expected ({dim},)")
    return v


class FeedbackTask(Task):
    """A task variable sigma with CLIK feedback (thesis eq. 3.2 and 3.4).

    Subclasses call ``super().__init__(name, dim, gain=..., ...)`` and give
    ``value(state)`` (sigma) and ``jacobian(state)`` (J_T, sigma_dot = J_T zeta); this
    class turns them into rows. EQUALITY: ``J zeta = sigma_dot_d + K (sigma_d - sigma)``
    with ``desired`` sigma_d and ``rate`` sigma_dot_d. SET (``lower <= sigma <= upper``,
    either side may be inf): the velocity damper ``K (lower - sigma) <= J zeta <=
    K (upper - sigma)``, with a positive gain.
    """

    def __init__(self, name: str, dim: int, *, gain=1.0, kind: TaskKind = TaskKind.EQUALITY,
                 desired=None, rate=None, lower=None, upper=None):
        super().__init__(name, kind)
        self.dim = as_int(dim, f"task {name!r}: dimension", ge=1, error=TaskError)
        if kind is TaskKind.INEQUALITY:
            raise TaskError(f"task {name!r}: the kind of a feedback task is EQUALITY or SET "
                            "(one-sided bounds are a SET with an infinite side)")
        self.gain = check_gain(name, gain, self.dim, positive=kind is TaskKind.SET)
        zeros = np.zeros(self.dim)
        self.desired = zeros if desired is None else check_vector(name, "desired value",
                                                                  desired, self.dim)
        self.rate = zeros.copy() if rate is None else check_vector(name, "rate", rate,
                                                                   self.dim)
        if kind is TaskKind.SET:
            self.set_bounds(-np.inf if lower is None else lower,
                            np.inf if upper is None else upper)

    def set_bounds(self, lower, upper) -> None:
        """New set bounds sigma_min, sigma_max (scalars or one per row; inf = no bound)."""
        lo, hi = (as_vector(np.full(self.dim, float(v)) if is_scalar(v) else v,
                            f"task {self.name!r}: {what}", self.dim, error=TaskError,
                            allow_inf=True)
                  for v, what in ((lower, "lower bound"), (upper, "upper bound")))
        if np.any(lo > hi):
            raise TaskError(f"task {self.name!r}: a lower bound exceeds its upper bound")
        self.lower_bound, self.upper_bound = lo, hi

    @abstractmethod
    def value(self, state) -> np.ndarray:
        """The task variable sigma at ``state``."""

    @abstractmethod
    def jacobian(self, state) -> np.ndarray:
        """The task Jacobian J_T (m x nv) with sigma_dot = J_T zeta (eq. 3.2)."""

    def error(self, state) -> np.ndarray:
        """sigma_d - sigma (equality tasks); subclasses on manifolds override it."""
        return self.desired - self.value(state)

    def rows(self, state) -> TaskRows:
        """The rows of eq. 3.4 (equality) or of the set-based velocity damper."""
        J = self.jacobian(state)
        if self.kind is TaskKind.EQUALITY:
            v = self.rate + self.gain * self.error(state)
            return TaskRows(self.name, J, v, v, self.kind)
        sigma = self.value(state)
        lower = self.gain * (self.lower_bound - sigma)
        upper = self.gain * (self.upper_bound - sigma)
        return TaskRows(self.name, J, lower, upper, self.kind)
