"""What every resolution returns: zeta and per-level diagnostics (STYLE rule 6).

Solver faults (docs/reliability.md): a resolution may carry a fallback chain of other
resolutions (:meth:`Resolution.set_fallback`). A tick then tries them in order: an
attempt whose back-end raises :class:`~usm_qp.solvers.QPSolveError` ("error" or "no
solution") or whose answer takes longer than ``time_budget_s`` ("over budget") is
recorded and the next one solves the same levels; the last one always answers. The
result's ``info["fallbacks"]`` lists ``(back-end, reason)`` per rejected attempt and
``info["solved_by"]`` the one that produced zeta. Without a chain the hot path is the
plain ``_solve``.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from usm_qp.errors import TaskError
from usm_qp.solvers import QPSolveError
from usm_qp.stack import LevelRows, Stack


@dataclass(frozen=True)
class LevelReport:
    """Diagnostics of one priority level after the solve.

    ``residual``: norm of the level's equality error and inequality violation at the
    returned zeta. ``active``: indices (in the level's stacked rows) of inequality rows
    at or beyond a bound. ``rank``: degrees of freedom the level used (rank of its
    equality / activated rows projected into the null space the levels above left).
    ``slacked``: the level could not be met exactly (residual > tolerance), e.g. an
    infeasible or conflicting level. ``status``: "ok", "slacked" or "solver_failed".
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


class Solution:
    """A resolution's output: reference system velocity zeta_r and per-level reports.

    ``levels`` (one :class:`LevelReport` per level) is computed on first access, so a
    control loop that only reads ``zeta`` does not pay for the diagnostics.
    """

    def __init__(self, zeta: np.ndarray, levels, resolution: str, time_s: float,
                 info: dict | None = None):
        self.zeta = zeta  # (nv,) = [v_b^b; w_b^b; qdot]
        self._levels = levels  # list[LevelReport] or a callable returning it
        self.resolution = resolution
        self.time_s = time_s  # solve time [s], without building the rows or the reports
        self.info = {} if info is None else info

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


def active_rows(level: LevelRows, zeta: np.ndarray, tol: float) -> tuple[int, ...]:
    """Inequality rows of ``level`` at or beyond a bound at zeta (within ``tol``)."""
    if not level.in_index.size:
        return ()
    Jz = level.J_in @ zeta
    hit = (Jz >= level.u_in - tol) | (Jz <= level.l_in + tol)
    return tuple(level.in_index[hit].tolist())


class Resolution(ABC):
    """Turns a stack into a reference zeta (thesis eq. 3.5 or a QP cascade)."""

    name: str = "resolution"
    tol: float = 1e-6  # a level with a larger residual is reported as slacked
    _chain: tuple = ()  # fallback resolutions, tried in order (set_fallback)
    time_budget_s: float | None = None  # an answer slower than this is rejected [s]
    strict: bool = False  # raise QPSolveError instead of reporting a failed level

    @property
    def label(self) -> str:
        """The name a fallback record uses: the QP back-end, or the resolution's name."""
        return getattr(self, "solver", self.name)

    def set_fallback(self, chain, time_budget_s: float | None = None) -> None:
        """Fall back along ``chain`` (resolutions) on a solver fault or a slow answer.

        Every attempt but the last becomes ``strict`` (a failed QP raises instead of
        being reported as a ``solver_failed`` level), so that the next one can answer.
        ``time_budget_s`` [s] (None: no budget) applies to each attempt on its own.
        """
        chain = tuple(chain)
        if time_budget_s is not None and not (np.isfinite(time_budget_s) and time_budget_s > 0):
            raise TaskError(f"{self.name}: time_budget_s must be > 0 or None, "
                            f"got {time_budget_s}")
        for res in chain:
            if not isinstance(res, Resolution) or res._chain or res is self:
                raise TaskError(f"{self.name}: fallback entries must be plain resolutions, "
                                f"got {res!r}")
        self._chain, self.time_budget_s = chain, time_budget_s
        self.strict = bool(chain)
        for k, res in enumerate(chain):
            res.strict = k < len(chain) - 1
        self.fallback_counts: Counter = Counter()  # (back-end, reason) -> rejected attempts
        self.solved_by: Counter = Counter()  # back-end -> ticks it answered

    def solve(self, stack: Stack, state=None, nv: int | None = None) -> Solution:
        """Evaluate ``stack`` at ``state`` (None for raw-linear stacks) and solve it."""
        if not isinstance(stack, Stack):
            raise TaskError(f"solve() needs a Stack, got {type(stack).__name__}")
        return self.solve_levels(stack.evaluate(state, nv))

    def solve_levels(self, levels: list[LevelRows]) -> Solution:
        """Solve already evaluated levels (``Stack.evaluate``'s output)."""
        if self._chain or self.time_budget_s is not None:
            return self._solve_with_fallback(levels)
        t0 = time.perf_counter()
        zeta, reports, info = self._solve(levels)
        return Solution(zeta, reports, self.name, time.perf_counter() - t0, info)

    def _solve_with_fallback(self, levels: list[LevelRows]) -> Solution:
        """Try self, then the chain; the first answer that is neither a fault nor late."""
        t0 = time.perf_counter()
        attempts = (self, *self._chain)
        fallbacks = []
        for k, res in enumerate(attempts):
            last = k == len(attempts) - 1
            start = time.perf_counter()
            try:
                zeta, reports, info = res._solve(levels)
            except QPSolveError as e:
                if last:  # only a strict last attempt raises: nothing left to try
                    raise
                fallbacks.append((res.label, e.reason))
                continue
            late = (self.time_budget_s is not None
                    and time.perf_counter() - start > self.time_budget_s)
            if late and not last:
                fallbacks.append((res.label, "over budget"))
                continue
            break
        label = res.label
        if fallbacks:
            self.fallback_counts.update(fallbacks)
        self.solved_by[label] += 1
        info["fallbacks"], info["solved_by"], info["over_budget"] = fallbacks, label, late
        return Solution(zeta, reports, self.name, time.perf_counter() - t0, info)

    @abstractmethod
    def _solve(self, levels: list[LevelRows]) -> tuple[np.ndarray, Callable, dict]:
        """zeta, a callable returning one LevelReport per level, extra info (a new dict)."""

    def _report(self, level: LevelRows, zeta, rank: int, time_s: float,
                active=None, failed: bool = False) -> LevelReport:
        if level.dim:
            Jz = level.J @ zeta
            viol = np.maximum(Jz - level.upper, 0.0) + np.maximum(level.lower - Jz, 0.0)
            residual = float(np.sqrt(viol @ viol))
        else:
            residual = 0.0
        scale = 1.0 + (float(np.abs(level.v_eq).max()) if level.v_eq.size else 0.0)
        slacked = failed or residual > self.tol * scale
        status = "solver_failed" if failed else ("slacked" if slacked else "ok")
        if active is None:
            active = active_rows(level, zeta, 1e3 * self.tol)
        return LevelReport(level.name, level.dim, residual, tuple(active), rank, time_s,
                           slacked, status)
