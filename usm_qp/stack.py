"""A priority stack of tasks (thesis eq. 3.5's ordering), built apart from its solution.

``Stack(levels)`` holds an ordered list of priority levels, level 0 first (the thesis'
task 1); each level is one task or a list of tasks of equal priority.
``evaluate(state)`` returns the tick's :class:`StackRows`: every task's rows stacked in
priority order, ``lower <= J zeta <= upper``, with a per-row equality flag and the
offsets of the levels. It is the one form every resolution reads; level k is
``rows.level(k)`` (or ``rows[k]``), a StackRows of that level alone (views, no copy).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np

from usm_qp.checks import as_vector
from usm_qp.errors import StateError, TaskError
from usm_qp.jit import jit
from usm_qp.kinematics import KinematicState
from usm_qp.tasks.base import Task, TaskKind, TaskRows


class StackRows:
    """One tick's rows ``lower <= J zeta <= upper`` of a stack (or of one of its levels).

    ``J`` (m, nv), ``lower``, ``upper`` (m,): every task's rows in priority order;
    ``equality`` (m,) bool: rows of EQUALITY-kind tasks (``lower == upper``), the others
    are inequality / set rows; ``offsets`` (L+1,): level k owns rows
    ``offsets[k]:offsets[k+1]``; ``names``: one name per level; ``tasks``: every task's
    :class:`TaskRows` in the same order, level k's being ``tasks[starts[k]:starts[k+1]]``.
    The arrays are C-contiguous float64 / bool / int64 (the layouts the compiled
    resolutions take) and read-only by contract.

    Built by :meth:`Stack.evaluate`, which checks the values once for all tasks (finite
    J, no NaN bound, lower <= upper, finite equality targets; a TaskError naming the task
    otherwise), and by :meth:`level` (views of checked rows).
    """

    __slots__ = ("names", "tasks", "starts", "J", "lower", "upper", "equality", "offsets")

    def __init__(self, names: tuple[str, ...], tasks: tuple[TaskRows, ...],
                 starts: tuple[int, ...], J: np.ndarray, lower: np.ndarray,
                 upper: np.ndarray, equality: np.ndarray, offsets: np.ndarray):
        self.names, self.tasks, self.starts = names, tasks, starts
        self.J, self.lower, self.upper = J, lower, upper
        self.equality, self.offsets = equality, offsets

    def __len__(self) -> int:
        """Number of levels L."""
        return len(self.names)

    def __getitem__(self, k: int) -> StackRows:
        return self.level(k)

    def __iter__(self) -> Iterator[StackRows]:
        return (self.level(k) for k in range(len(self.names)))

    @property
    def nv(self) -> int:
        """Size of zeta."""
        return self.J.shape[1]

    @property
    def dim(self) -> int:
        """Number of rows m."""
        return self.J.shape[0]

    @property
    def name(self) -> str:
        """The level names joined by ', ' (one level: its name)."""
        return ", ".join(self.names)

    @property
    def slices(self) -> dict[str, slice]:
        """Each task's rows: ``J[slices[name]]``."""
        out, start = {}, 0
        for rows in self.tasks:
            out[rows.name] = slice(start, start + rows.dim)
            start += rows.dim
        return out

    def level(self, k: int) -> StackRows:
        """Level k's rows alone (views of these arrays)."""
        L = len(self.names)
        if not isinstance(k, int | np.integer) or isinstance(k, bool) or not -L <= k < L:
            raise TaskError(f"stack rows: no level {k!r} in a stack of {L} levels")
        k = int(k) % L
        a, b = int(self.offsets[k]), int(self.offsets[k + 1])
        tasks = self.tasks[self.starts[k]:self.starts[k + 1]]
        return StackRows((self.names[k],), tasks, (0, len(tasks)), self.J[a:b],
                         self.lower[a:b], self.upper[a:b], self.equality[a:b],
                         np.array([0, b - a], dtype=np.int64))

    def violation(self, zeta: np.ndarray) -> np.ndarray:
        """Per row, the distance of J zeta to [lower, upper] (0 where satisfied)."""
        zeta = as_vector(zeta, "stack rows: zeta", self.nv, error=StateError)
        Jz = self.J @ zeta
        return np.maximum(Jz - self.upper, 0.0) + np.maximum(self.lower - Jz, 0.0)

    def residual(self, zeta: np.ndarray) -> float:
        """Norm of the rows' equality error and inequality violation at zeta."""
        return float(np.linalg.norm(self.violation(zeta)))


@jit
def _first_bad_row(J, lower, upper, equality):
    """The first row with a non-finite J entry, a NaN bound, lower > upper or an infinite
    equality target; -1 when every row is good."""
    for i in range(J.shape[0]):
        for j in range(J.shape[1]):
            if not np.isfinite(J[i, j]):
                return i
        lo, hi = lower[i], upper[i]
        if np.isnan(lo) or np.isnan(hi) or lo > hi:
            return i
        if equality[i] and not (np.isfinite(lo) and lo == hi):
            return i
    return -1


def _row_error(rows: StackRows, bad: int) -> TaskError:
    """A TaskError naming the task of row ``bad`` and what is wrong with it."""
    start = 0
    for task in rows.tasks:
        if start + task.dim > bad:
            break
        start += task.dim
    i = bad - start
    if not np.all(np.isfinite(task.J[i])):
        problem = "Jacobian contains NaN or inf"
    elif np.isnan(task.lower[i]) or np.isnan(task.upper[i]):
        problem = "bounds contain NaN"
    elif task.lower[i] > task.upper[i]:
        problem = "a lower bound exceeds its upper bound"
    else:
        problem = "desired rate is not finite (or lower != upper on an equality row)"
    return TaskError(f"task {task.name!r}: row {i}: {problem}")


class Stack:
    """Priority levels of tasks (thesis eq. 3.5: level 0 has the highest priority).

    ``levels`` is a sequence whose items are a :class:`~usm_qp.tasks.Task` or a
    sequence of tasks of equal priority. Task names must be unique within the stack.
    """

    def __init__(self, levels: Sequence[Task | Sequence[Task]]):
        if isinstance(levels, Task):
            levels = [levels]
        if not isinstance(levels, Sequence) or isinstance(levels, str | bytes):
            raise TaskError(f"Stack: levels must be a list of tasks or of lists of tasks, "
                            f"got {levels!r}")
        self.levels: list[tuple[Task, ...]] = [_level(i, lv) for i, lv in enumerate(levels)]
        if not self.levels:
            raise TaskError("a stack needs at least one level")
        self._tasks = tuple(task for level in self.levels for task in level)
        names = [task.name for task in self._tasks]
        for name in names:
            if names.count(name) > 1:
                raise TaskError(f"stack: two tasks are named {name!r}")
        self._names = tuple(self.level_names())
        starts = [0]  # level k's tasks are _tasks[starts[k]:starts[k + 1]]
        for level in self.levels:
            starts.append(starts[-1] + len(level))
        self._starts = tuple(starts)
        self._equality = [task.kind is TaskKind.EQUALITY for task in self._tasks]
        self._need_state = [task.name for task in self._tasks if task.needs_state]
        self._robot = _one_robot(self._tasks)  # the robot its tasks read (None: none)
        self._layout: tuple = ((), None)  # last tick's (rows per task, (equality, offsets)):
        # reused while every task returns as many rows as then

    def __len__(self) -> int:
        return len(self.levels)

    def __repr__(self) -> str:
        return "Stack([" + ", ".join(
            "[" + ", ".join(t.name for t in lv) + "]" for lv in self.levels
        ) + "])"

    def level_names(self) -> list[str]:
        """One name per level: its task names joined by '+'."""
        return ["+".join(t.name for t in lv) for lv in self.levels]

    def evaluate(self, state: KinematicState | None, nv: int | None = None) -> StackRows:
        """Every task's rows at ``state``, stacked (:class:`StackRows`).

        ``state`` is the tick's KinematicState, or None when every task is a raw linear
        one. ``nv`` (the size of zeta) comes from ``state.robot.nv``, else from ``nv``,
        else from the tasks' Jacobians, which must all agree.
        """
        self._check_state(state, nv)
        flat = tuple([task.rows(state) for task in self._tasks])
        nv = state.robot.nv if state is not None else self._width(flat, nv)
        counts = tuple([len(r.lower) for r in flat])
        if counts != self._layout[0]:  # new row counts: check the kinds, new layout
            self._check_kinds(flat)
            self._layout = (counts, self._new_layout(counts))
        equality, offsets = self._layout[1]
        try:
            J = np.concatenate([r.J for r in flat], dtype=np.float64)
            bounds = np.concatenate([r.lower for r in flat] + [r.upper for r in flat],
                                    dtype=np.float64)
        except ValueError:  # a task's J of another width (its bounds are checked already)
            raise self._width_error(flat, nv) from None
        if J.shape[1] != nv:
            raise self._width_error(flat, nv)
        m = J.shape[0]
        rows = StackRows(self._names, flat, self._starts, J, bounds[:m], bounds[m:],
                         equality, offsets)
        bad = _first_bad_row(J, rows.lower, rows.upper, equality)
        if bad >= 0:
            raise _row_error(rows, bad)
        return rows

    def _check_kinds(self, flat: tuple[TaskRows, ...]) -> None:
        """Every task returned rows of its own kind (the equality flags come from the
        tasks' kinds; checked whenever the row counts change)."""
        for task, r in zip(self._tasks, flat, strict=True):
            if r.kind is not task.kind:
                raise TaskError(f"task {task.name!r} is {task.kind} but returned "
                                f"{r.kind} rows")

    def _check_state(self, state, nv) -> None:
        """A KinematicState, or None when no task reads one; an nv that agrees with it."""
        if state is None:
            if self._need_state:
                names = ", ".join(map(repr, self._need_state))
                raise TaskError(f"stack: task {names} needs a KinematicState "
                                "(evaluate(robot.state(q)))")
        elif not isinstance(state, KinematicState):
            raise StateError(f"stack: state must be a KinematicState (robot.state(q)) or "
                             f"None, got {type(state).__name__}")
        elif self._robot is not None and state.robot is not self._robot \
                and not _same_robot(state.robot, self._robot):
            raise StateError(f"stack: state is a KinematicState of another robot "
                             f"({state.robot.path.name}) than the one its tasks were built "
                             f"for ({self._robot.path.name})")
        if nv is not None and self._width((), nv) != (nv if state is None else state.robot.nv):
            raise TaskError(f"stack: nv = {nv!r} but the state's robot has nv = "
                            f"{state.robot.nv}")

    @staticmethod
    def _width(flat: tuple[TaskRows, ...], nv) -> int:
        """nv of a stack evaluated without a state: the argument, else the Jacobians'."""
        if nv is None:
            widths = {r.J.shape[1] for r in flat}
            if len(widths) != 1:
                raise TaskError(f"stack: task Jacobians have different widths "
                                f"{sorted(widths)}")
            return widths.pop()
        if not isinstance(nv, int | np.integer) or isinstance(nv, bool) or nv < 1:
            raise TaskError(f"stack: nv must be a positive integer, got {nv!r}")
        return int(nv)

    def _new_layout(self, counts: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """(equality, offsets) for tasks with these row counts."""
        equality = np.repeat(np.array(self._equality, dtype=np.bool_), counts)
        starts = self._starts
        per_level = [sum(counts[starts[k]:starts[k + 1]]) for k in range(len(self.levels))]
        offsets = np.zeros(len(self.levels) + 1, dtype=np.int64)
        np.cumsum(per_level, out=offsets[1:])
        return equality, offsets

    def _width_error(self, flat: tuple[TaskRows, ...], nv: int) -> TaskError:
        for r in flat:
            if r.J.shape[1] != nv:
                return TaskError(f"task {r.name!r}: J has {r.J.shape[1]} columns, "
                                 f"expected nv = {nv}")
        return TaskError(f"stack: rows of width {nv} expected")  # pragma: no cover


def _same_robot(a, b) -> bool:
    """Two Robot objects read from the same description (same file, sizes, frames)."""
    return a.path == b.path and a.nq == b.nq and a.frame_names == b.frame_names


def _one_robot(tasks: tuple[Task, ...]):
    """The robot the tasks read (their ``robot`` attribute), None when none has one; a
    TaskError when two tasks were built for different robots."""
    robots = {id(r): (r, t.name) for t in tasks if (r := getattr(t, "robot", None)) is not None}
    first = next(iter(robots.values()), (None, ""))
    for robot, name in robots.values():
        if not _same_robot(robot, first[0]):
            raise TaskError(f"stack: task {first[1]!r} was built for {first[0].path.name} "
                            f"but task {name!r} for {robot.path.name}")
    return first[0]


def _level(i: int, level) -> tuple[Task, ...]:
    """Level i as a tuple of tasks (one task, or a non-empty sequence of them)."""
    if isinstance(level, Task):
        return (level,)
    if not isinstance(level, Sequence) or isinstance(level, str | bytes):
        raise TaskError(f"stack level {i}: {level!r} is not a Task")
    tasks = tuple(level)
    if not tasks:
        raise TaskError(f"stack level {i} is empty")
    for task in tasks:
        if not isinstance(task, Task):
            raise TaskError(f"stack level {i}: {task!r} is not a Task")
    return tasks
