"""A priority stack of tasks (thesis eq. 3.5's ordering), built apart from its solution.

``Stack(levels)`` holds an ordered list of priority levels, level 0 first (the thesis'
task 1); each level is one task or a list of tasks of equal priority. ``evaluate(state)``
returns :class:`StackRows`: a sequence with one :class:`LevelRows` per level (built on
first access) that also holds every row packed in priority order (:func:`packed`), the
form the compiled resolutions read.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from usm_qp.errors import TaskError
from usm_qp.tasks.base import Task, TaskKind, TaskRows


@dataclass(eq=False)
class LevelRows:
    """One priority level's stacked rows ``lower <= J zeta <= upper`` (read-only by contract;
    not frozen because building it is on every tick's hot path).

    ``equality[i]`` is True for rows from EQUALITY-kind task rows (``lower == upper``);
    the others are inequality / set rows. ``slices`` maps each task name to its rows.
    The partition is precomputed for the resolutions: ``J_eq zeta = v_eq`` (rows
    ``eq_index``) and ``l_in <= J_in zeta <= u_in`` (rows ``in_index``).
    """

    name: str
    J: np.ndarray  # (m, nv)
    lower: np.ndarray  # (m,)
    upper: np.ndarray  # (m,)
    equality: np.ndarray  # (m,) bool
    slices: dict[str, slice]
    tasks: tuple[TaskRows, ...]
    J_eq: np.ndarray = field(repr=False, default=None)
    v_eq: np.ndarray = field(repr=False, default=None)
    J_in: np.ndarray = field(repr=False, default=None)
    l_in: np.ndarray = field(repr=False, default=None)
    u_in: np.ndarray = field(repr=False, default=None)
    eq_index: np.ndarray = field(repr=False, default=None)
    in_index: np.ndarray = field(repr=False, default=None)

    def __post_init__(self) -> None:
        if self.J_eq is None:  # built by hand: derive the partition
            E = np.asarray(self.equality, dtype=bool)
            for key, value in (("J_eq", self.J[E]), ("v_eq", self.lower[E]),
                               ("J_in", self.J[~E]), ("l_in", self.lower[~E]),
                               ("u_in", self.upper[~E]), ("eq_index", np.flatnonzero(E)),
                               ("in_index", np.flatnonzero(~E))):
                setattr(self, key, value)

    @property
    def dim(self) -> int:
        """Number of rows m."""
        return self.J.shape[0]

    @property
    def nv(self) -> int:
        """Size of zeta."""
        return self.J.shape[1]

    def violation(self, zeta: np.ndarray) -> np.ndarray:
        """Per row, the distance of J zeta to [lower, upper] (0 where satisfied)."""
        Jz = self.J @ zeta
        return np.maximum(Jz - self.upper, 0.0) + np.maximum(self.lower - Jz, 0.0)

    def residual(self, zeta: np.ndarray) -> float:
        """Norm of the level's equality and inequality violation at zeta."""
        return float(np.linalg.norm(self.violation(zeta)))


def _cat(arrays: list[np.ndarray], empty: np.ndarray) -> np.ndarray:
    if not arrays:
        return empty
    return arrays[0] if len(arrays) == 1 else np.concatenate(arrays)


@lru_cache(maxsize=256)
def _constants(m: int, nv: int):
    """Read-only arrays shared by every level of this size (no per-tick allocation)."""
    arrays = (np.zeros((0, nv)), np.zeros(0), np.zeros(0, dtype=np.intp), np.arange(m),
              np.ones(m, dtype=bool), np.zeros(m, dtype=bool))
    for a in arrays:
        a.setflags(write=False)
    return arrays


def _single(name: str, rows: TaskRows, nv: int) -> LevelRows:
    """A one-task level without copies."""
    if rows.nv != nv:
        raise TaskError(f"task {rows.name!r}: J has {rows.nv} columns, expected nv = {nv}")
    m = rows.J.shape[0]
    e0, e1, i0, everything, yes, no = _constants(m, nv)
    level = object.__new__(LevelRows)  # the fields of LevelRows, without __init__'s checks
    if rows.kind is TaskKind.EQUALITY:
        level.__dict__.update(name=name, J=rows.J, lower=rows.lower, upper=rows.upper,
                              equality=yes, slices={rows.name: slice(0, m)}, tasks=(rows,),
                              J_eq=rows.J, v_eq=rows.lower, J_in=e0, l_in=e1, u_in=e1,
                              eq_index=everything, in_index=i0)
    else:
        level.__dict__.update(name=name, J=rows.J, lower=rows.lower, upper=rows.upper,
                              equality=no, slices={rows.name: slice(0, m)}, tasks=(rows,),
                              J_eq=e0, v_eq=e1, J_in=rows.J, l_in=rows.lower,
                              u_in=rows.upper, eq_index=i0, in_index=everything)
    return level


def _stack_rows(name: str, parts: list[TaskRows], nv: int) -> LevelRows:
    if len(parts) == 1:
        return _single(name, parts[0], nv)
    slices, start = {}, 0
    eq_parts, in_parts, eq_idx, in_idx = [], [], [], []
    for rows in parts:
        if rows.nv != nv:
            raise TaskError(f"task {rows.name!r}: J has {rows.nv} columns, expected nv = {nv}")
        slices[rows.name] = slice(start, start + rows.dim)
        if rows.kind is TaskKind.EQUALITY:
            eq_parts.append(rows)
            eq_idx.append(np.arange(start, start + rows.dim))
        else:
            in_parts.append(rows)
            in_idx.append(np.arange(start, start + rows.dim))
        start += rows.dim
    e0, e1, i0 = np.zeros((0, nv)), np.zeros(0), np.zeros(0, dtype=np.intp)
    J = _cat([r.J for r in parts], e0)
    lower = _cat([r.lower for r in parts], e1)
    upper = _cat([r.upper for r in parts], e1)
    eq = np.zeros(start, dtype=bool)
    eq_index = _cat(eq_idx, i0)
    eq[eq_index] = True
    return LevelRows(
        name, J, lower, upper, eq, slices, tuple(parts),
        J_eq=_cat([r.J for r in eq_parts], e0), v_eq=_cat([r.lower for r in eq_parts], e1),
        J_in=_cat([r.J for r in in_parts], e0), l_in=_cat([r.lower for r in in_parts], e1),
        u_in=_cat([r.upper for r in in_parts], e1), eq_index=eq_index,
        in_index=_cat(in_idx, i0),
    )


class StackRows(Sequence):
    """One tick's rows of a stack: ``rows[k]`` is level k's :class:`LevelRows` (built on
    first access), :attr:`packed` every row in priority order.

    ``packed`` = (J (m, nv), lower (m,), upper (m,), equality (m,) bool, offsets (L+1,)):
    level k owns rows ``offsets[k]:offsets[k+1]``, in the order of its LevelRows.
    """

    def __init__(self, names: list[str], starts: list[int], flat: list[TaskRows], nv: int,
                 packed):
        self._names, self._starts, self._flat, self.nv = names, starts, flat, nv
        self.packed = packed
        self._levels: list[LevelRows | None] = [None] * len(names)

    def __len__(self) -> int:
        return len(self._names)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        level = self._levels[k]
        if level is None:
            parts = self._flat[self._starts[k]:self._starts[k + 1]]
            level = self._levels[k] = _stack_rows(self._names[k], parts, self.nv)
        return level


def packed(levels) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(J, lower, upper, equality, offsets) of :class:`StackRows` or a list of LevelRows
    (C-contiguous float64 / bool / int64: the layouts the compiled kernels take)."""
    if isinstance(levels, StackRows):
        return levels.packed
    offsets = np.zeros(len(levels) + 1, dtype=np.int64)
    np.cumsum([lv.J.shape[0] for lv in levels], out=offsets[1:])
    return (np.ascontiguousarray(np.concatenate([lv.J for lv in levels]), dtype=np.float64),
            np.ascontiguousarray(np.concatenate([lv.lower for lv in levels]),
                                 dtype=np.float64),
            np.ascontiguousarray(np.concatenate([lv.upper for lv in levels]),
                                 dtype=np.float64),
            np.concatenate([lv.equality for lv in levels]).astype(np.bool_, copy=False),
            offsets)


class Stack:
    """Priority levels of tasks (thesis eq. 3.5: level 0 has the highest priority).

    ``levels`` is a sequence whose items are a :class:`~usm_qp.tasks.Task` or a list of
    tasks of equal priority. Task names must be unique within the stack.
    """

    def __init__(self, levels: Sequence[Task | Sequence[Task]]):
        if isinstance(levels, Task):
            levels = [levels]
        self.levels: list[tuple[Task, ...]] = []
        names: set[str] = set()
        for i, level in enumerate(levels):
            tasks = (level,) if isinstance(level, Task) else tuple(level)
            if not tasks:
                raise TaskError(f"stack level {i} is empty")
            for task in tasks:
                if not isinstance(task, Task):
                    raise TaskError(f"stack level {i}: {task!r} is not a Task")
                if task.name in names:
                    raise TaskError(f"stack: two tasks are named {task.name!r}")
                names.add(task.name)
            self.levels.append(tasks)
        if not self.levels:
            raise TaskError("a stack needs at least one level")
        self._names = self.level_names()
        self._tasks = [task for level in self.levels for task in level]
        self._starts = [0]  # level k's tasks are _tasks[_starts[k]:_starts[k + 1]]
        for level in self.levels:
            self._starts.append(self._starts[-1] + len(level))
        self._layouts: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}

    def __len__(self) -> int:
        return len(self.levels)

    def __repr__(self) -> str:
        return "Stack([" + ", ".join(
            "[" + ", ".join(t.name for t in lv) + "]" for lv in self.levels
        ) + "])"

    def level_names(self) -> list[str]:
        """One name per level: its task names joined by '+'."""
        return ["+".join(t.name for t in lv) for lv in self.levels]

    def evaluate(self, state=None, nv: int | None = None) -> StackRows:
        """Each level's rows at ``state`` (a KinematicState; None for raw tasks).

        ``nv`` (the size of zeta) comes from ``state.robot.nv``, else from ``nv``, else
        from the tasks' Jacobians, which must all agree.
        """
        flat = [task.rows(state) for task in self._tasks]
        if state is not None:
            nv = state.robot.nv
        elif nv is None:
            widths = {r.J.shape[1] for r in flat}
            if len(widths) != 1:
                raise TaskError(f"stack: task Jacobians have different widths {sorted(widths)}")
            nv = widths.pop()
        key = tuple([(r.J.shape, r.kind) for r in flat])
        layout = self._layouts.get(key)
        if layout is None:
            layout = self._layout(flat, nv, key)
        if len(flat) == 1:
            r = flat[0]
            J, lower, upper = (np.array(r.J, dtype=np.float64, order="C"),  # writable
                               np.array(r.lower, dtype=np.float64),
                               np.array(r.upper, dtype=np.float64))
        else:  # TaskRows hold float64 arrays: the concatenations are C-contiguous float64
            J = np.concatenate([r.J for r in flat])
            bounds = np.concatenate([r.lower for r in flat] + [r.upper for r in flat])
            m = J.shape[0]
            lower, upper = bounds[:m], bounds[m:]
        return StackRows(self._names, self._starts, flat, nv, (J, lower, upper, *layout))

    def _layout(self, flat, nv: int, key) -> tuple[np.ndarray, np.ndarray]:
        """(equality, offsets) of one shape of the stack's rows, checked and cached.

        Every array a kernel reads stays writable: numba compiles read-only arrays as
        another type (a second compilation)."""
        for r in flat:
            if r.J.shape[1] != nv:
                raise TaskError(f"task {r.name!r}: J has {r.J.shape[1]} columns, "
                                f"expected nv = {nv}")
        equality = np.array([r.kind is TaskKind.EQUALITY for r in flat for _ in
                             range(r.J.shape[0])], dtype=np.bool_)
        offsets = np.zeros(len(self._starts), dtype=np.int64)
        np.cumsum([sum(r.J.shape[0] for r in flat[a:b]) for a, b in
                   zip(self._starts, self._starts[1:], strict=False)], out=offsets[1:])
        if len(self._layouts) >= 64:  # tasks that switch rows on and off: keep it bounded
            self._layouts.clear()
        self._layouts[key] = (equality, offsets)
        return equality, offsets
