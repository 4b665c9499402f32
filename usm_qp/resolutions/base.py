"""What every resolution is and returns: zeta, per-level diagnostics, counters.

A :class:`Resolution` turns a stack's rows (:class:`~usm_qp.stack.StackRows`) into a
reference velocity zeta (thesis eq. 3.5 or a QP cascade) and returns a
:class:`Solution`: zeta, one :class:`LevelReport` per level, and the levels whose QP the
back-end did not solve with what answered them instead (:class:`Degradation`). Every
resolution also counts what happened since it was built, read with
:meth:`Resolution.diagnostics` (the one interface metrics read).

Adding a resolution (docs/architecture.md): subclass Resolution, call
``super().__init__()``, give ``name`` and implement :meth:`Resolution._solve`.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from usm_qp.errors import QPSolveError, ResolutionError, TaskError
from usm_qp.stack import Stack, StackRows


@dataclass(frozen=True)
class LevelReport:
    """Diagnostics of one priority level after the solve.

    ``residual``: norm of the level's equality error and inequality violation at the
    returned zeta. ``active``: indices (in the level's stacked rows) of inequality rows
    at or beyond a bound. ``rank``: degrees of freedom the level used (rank of its
    equality / activated rows projected into the null space the levels above left).
    ``slacked``: the level could not be met exactly (residual > tolerance), e.g. an
    infeasible or conflicting level. ``status``: "ok", "slacked", or "recovered" (the
    back-end did not solve the level's QP: :attr:`Solution.degraded` says what did).
    """

    name: str
    dim: int
    residual: float
    active: tuple[int, ...]
    rank: int
    time_s: float
    slacked: bool
    status: str = "ok"

    @property
    def infeasible(self) -> bool:
        """Same as ``slacked``: the level as posed could not be met."""
        return self.slacked


@dataclass(frozen=True)
class Degradation:
    """A level (or a whole attempt) that its back-end did not solve, and what did.

    ``level``: the level's index (None: the whole attempt, e.g. "over budget");
    ``backend``: the back-end (or resolution label) that failed; ``reason``: "error",
    "no solution", "invalid answer" (NaN, or a point violating its own constraints) or
    "over budget"; ``recovery``: what answered instead ("cold retry", another back-end's
    name, "activation" for the thesis' eq. 4.19 rule on the level's QP, or the next
    entry of a :class:`~usm_qp.resolutions.fallback.Fallback`).
    """

    level: int | None
    name: str
    backend: str
    reason: str
    recovery: str


class LevelQPError(QPSolveError):
    """A level's QP that its back-end failed, raised instead of recovering
    (``solve_levels(..., recover=False)``, as a Fallback chain asks)."""

    def __init__(self, message: str, reason: str, level: int, name: str):
        super().__init__(message, reason)
        self.level, self.name = level, name


class Solution:
    """A resolution's output: reference system velocity zeta_r and per-level reports.

    ``levels`` (one :class:`LevelReport` per level) is computed on first access, so a
    control loop that only reads ``zeta`` does not pay for the diagnostics. ``degraded``
    lists the levels whose QP the back-end did not solve (empty: none).
    """

    def __init__(self, zeta: np.ndarray, levels, resolution: str, time_s: float,
                 info: dict | None = None, degraded: tuple[Degradation, ...] = ()):
        self.zeta = zeta  # (nv,) = [v_b^b; w_b^b; qdot]
        self._levels = levels  # list[LevelReport] or a callable returning it
        self.resolution = resolution
        self.time_s = time_s  # solve time [s], without building the rows or the reports
        self.info = {} if info is None else info
        self.degraded = degraded

    @property
    def levels(self) -> list[LevelReport]:
        """Per-level diagnostics, highest priority first."""
        if callable(self._levels):
            self._levels = self._levels()
        return self._levels

    @property
    def residuals(self) -> np.ndarray:
        """Per-level residuals, highest priority first."""
        return np.array([lv.residual for lv in self.levels])

    def __repr__(self) -> str:
        return f"Solution({self.resolution}, zeta={np.array2string(self.zeta, precision=4)})"


class Resolution(ABC):
    """Turns a stack into a reference zeta (thesis eq. 3.5 or a QP cascade).

    Subclasses call ``super().__init__()`` and implement :meth:`_solve`.
    """

    name: str = "resolution"
    tol: float = 1e-6  # a level with a larger residual is reported as slacked

    def __init__(self) -> None:
        self._ticks = 0
        self._degraded_ticks = 0
        self._degraded_by_reason: Counter = Counter()  # reason -> ticks
        self._recovered_by: Counter = Counter()  # recovery -> levels

    @property
    def label(self) -> str:
        """The name fallback records and diagnostics use (QP resolutions: the back-end)."""
        return self.name

    def solve(self, stack: Stack, state) -> Solution:
        """Evaluate ``stack`` at ``state`` (a KinematicState; None for a stack of raw
        linear tasks) and solve it."""
        if not isinstance(stack, Stack):
            raise TaskError(f"{self.name}: solve() needs a Stack, got {type(stack).__name__}")
        return self.solve_levels(stack.evaluate(state))

    def solve_levels(self, rows: StackRows, *, recover: bool = True) -> Solution:
        """Solve already evaluated rows (``Stack.evaluate``'s output).

        ``recover``: a level whose QP the back-end fails is answered by the documented
        recovery (docs/solvers.md) and listed in ``Solution.degraded``; with False it
        raises :class:`LevelQPError` instead (what a Fallback chain asks of its entries
        but the last).
        """
        if not isinstance(rows, StackRows):
            raise TaskError(f"{self.name}: solve_levels() needs the StackRows of "
                            f"Stack.evaluate, got {type(rows).__name__}")
        if recover is not True and recover is not False:
            raise ResolutionError(f"{self.name}: recover must be True or False, got "
                                  f"{recover!r}")
        t0 = time.perf_counter()
        zeta, reports, info, degraded = self._solve(rows, recover)
        solution = Solution(zeta, reports, self.name, time.perf_counter() - t0, info,
                            degraded)
        self._count(solution)
        return solution

    def _count(self, solution: Solution) -> None:
        self._ticks += 1
        if solution.degraded:
            self._degraded_ticks += 1
            self._degraded_by_reason.update({d.reason for d in solution.degraded})
            self._recovered_by.update(d.recovery for d in solution.degraded)

    def diagnostics(self) -> dict:
        """Counters since construction, JSON-ready (str keys, int values).

        ``resolution`` and ``label``: what this is; ``ticks``: solves answered;
        ``degraded_ticks``: ticks with at least one :class:`Degradation`;
        ``degraded_by_reason``: such ticks per reason (a tick counts once per reason);
        ``recovered_by``: degraded levels per recovery that answered them. QP resolutions
        add ``qps`` (QPs sent to a back-end); a Fallback adds ``answered_by``,
        ``fallbacks`` and its entries' own diagnostics.
        """
        return {"resolution": self.name, "label": self.label, "ticks": self._ticks,
                "degraded_ticks": self._degraded_ticks,
                "degraded_by_reason": dict(sorted(self._degraded_by_reason.items())),
                "recovered_by": dict(sorted(self._recovered_by.items()))}

    @abstractmethod
    def _solve(self, rows: StackRows, recover: bool
               ) -> tuple[np.ndarray, Callable[[], list[LevelReport]], dict,
                          tuple[Degradation, ...]]:
        """zeta, a callable returning one LevelReport per level, extra info (a new dict),
        and the degradations of this tick."""

    def _reports(self, rows: StackRows, zeta: np.ndarray, ranks, times, active=None,
                 recovered=()) -> list[LevelReport]:
        """One LevelReport per level of ``rows`` at zeta (all levels in one pass).

        ``ranks``, ``times``: per level; ``active``: a per-row mask of the rows to report
        as active (default: inequality rows at or beyond a bound, within 1e3 tol);
        ``recovered``: the levels whose QP the back-end did not solve.
        """
        Jz = rows.J @ zeta
        violation = np.maximum(Jz - rows.upper, 0.0) + np.maximum(rows.lower - Jz, 0.0)
        targets = np.where(rows.equality, np.abs(rows.lower), 0.0)
        if active is None:
            tol = 1e3 * self.tol
            active = ~rows.equality & ((Jz >= rows.upper - tol) | (Jz <= rows.lower + tol))
        hits, offsets, out = np.flatnonzero(active).tolist(), rows.offsets.tolist(), []
        for k, name in enumerate(rows.names):
            a, b = offsets[k], offsets[k + 1]
            v = violation[a:b]
            residual = float(np.sqrt(v @ v))
            slacked = residual > self.tol * (1.0 + float(targets[a:b].max(initial=0.0)))
            status = "recovered" if k in recovered else ("slacked" if slacked else "ok")
            out.append(LevelReport(name, b - a, residual,
                                   tuple(i - a for i in hits if a <= i < b), int(ranks[k]),
                                   float(times[k]), slacked, status))
        return out
