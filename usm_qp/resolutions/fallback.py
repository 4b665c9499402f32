"""A fallback chain of resolutions, itself a resolution (docs/solvers.md, "Faults").

``Fallback([HQP("daqp"), HQP("proxqp"), SRMTP()], budget_s=2e-3)`` solves a tick with
its first entry; when that raises a back-end fault (a level QP that its back-end and the
back-end's cold retry did not solve) or answers later than ``budget_s`` [s], the next
entry solves the same rows, and so on. The last entry always answers: with its own
recovery (docs/solvers.md), and a late answer is kept and flagged. Every rejected
attempt is a :class:`~usm_qp.resolutions.base.Degradation` of the tick and is counted
in :meth:`Fallback.diagnostics`.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Sequence

from usm_qp.checks import as_optional_float
from usm_qp.errors import QPSolveError, ResolutionError
from usm_qp.resolutions.base import Degradation, LevelQPError, Resolution, Solution
from usm_qp.resolutions.srmtp import SRMTP
from usm_qp.stack import StackRows

SRMTP_DAMPING = 1e-3  # lambda of an "srmtp" entry of fallback_chain when damping is 0


class Fallback(Resolution):
    """Try ``resolutions`` in order on a solver fault or an over-budget answer.

    ``budget_s`` [s] (None: no budget) applies to each attempt on its own, measured
    around its solve.
    """

    name = "fallback"

    def __init__(self, resolutions: Sequence[Resolution], budget_s: float | None = None):
        super().__init__()
        if isinstance(resolutions, Resolution | str | bytes) or \
                not isinstance(resolutions, Sequence):
            raise ResolutionError(f"Fallback: resolutions must be a list of resolutions, "
                                  f"got {resolutions!r}")
        self.resolutions = tuple(resolutions)
        if not self.resolutions:
            raise ResolutionError("Fallback: resolutions needs at least one resolution")
        for k, res in enumerate(self.resolutions):
            if not isinstance(res, Resolution):
                raise ResolutionError(f"Fallback: resolutions entry {k} is not a Resolution: "
                                      f"{res!r}")
            if any(res is other for other in self.resolutions[:k]):
                raise ResolutionError(f"Fallback: resolutions entry {k} ({res.label}) is "
                                      "listed twice")
            if isinstance(res, SRMTP) and k < len(self.resolutions) - 1:
                raise ResolutionError("Fallback: an srmtp entry of resolutions must come last "
                                      "(it never fails, so nothing after it would run)")
        self.budget_s = as_optional_float(budget_s, "Fallback: budget_s", gt=0.0,
                                          error=ResolutionError)
        self._answered_by: Counter = Counter()  # label -> ticks it answered
        self._fallbacks: Counter = Counter()  # (label, reason) -> rejected attempts

    @property
    def label(self) -> str:
        """The entries' labels, in order: "daqp>proxqp>srmtp"."""
        return ">".join(res.label for res in self.resolutions)

    def _solve(self, rows: StackRows, recover: bool):
        rejected: list[Degradation] = []
        last = len(self.resolutions) - 1
        for k, res in enumerate(self.resolutions):
            start = time.perf_counter()
            try:
                solution = res.solve_levels(rows, recover=recover and k == last)
            except QPSolveError as e:
                if k == last:  # recover=False was asked of this chain too
                    raise
                rejected.append(_rejection(res, e, self.resolutions[k + 1]))
                continue
            late = self.budget_s is not None and time.perf_counter() - start > self.budget_s
            if late and k < last:
                rejected.append(Degradation(None, "", res.label, "over budget",
                                            self.resolutions[k + 1].label))
                continue
            break
        self._answered_by[res.label] += 1
        self._fallbacks.update((d.backend, d.reason) for d in rejected)
        info = {**solution.info, "fallbacks": [(d.backend, d.reason) for d in rejected],
                "solved_by": res.label, "over_budget": late}
        return (solution.zeta, lambda: solution.levels, info,
                tuple(rejected) + solution.degraded)

    def solve_levels(self, rows: StackRows, *, recover: bool = True) -> Solution:
        """:meth:`Resolution.solve_levels`; ``Solution.resolution`` is the answering
        entry's name."""
        solution = super().solve_levels(rows, recover=recover)
        solution.resolution = f"{self.name}:{solution.info['solved_by']}"
        return solution

    def diagnostics(self) -> dict:
        """:meth:`Resolution.diagnostics` plus ``answered_by`` (ticks per entry label),
        ``fallbacks`` (rejected attempts per label and reason) and ``entries`` (each
        entry's own diagnostics)."""
        fallbacks: dict[str, dict[str, int]] = {}
        for (label, reason), n in sorted(self._fallbacks.items()):
            fallbacks.setdefault(label, {})[reason] = n
        return {**super().diagnostics(), "answered_by": dict(sorted(self._answered_by.items())),
                "fallbacks": fallbacks,
                "entries": [res.diagnostics() for res in self.resolutions]}


def _rejection(res: Resolution, error: QPSolveError, after: Resolution) -> Degradation:
    level, name = (error.level, error.name) if isinstance(error, LevelQPError) else (None, "")
    return Degradation(level, name, res.label, error.reason, after.label)


def fallback_chain(first: Resolution, entries: Sequence[str],
                   make: Callable[[str], Resolution], damping: float = 0.0,
                   budget_s: float | None = None) -> Resolution:
    """``first``, or ``Fallback([first, ...])`` with one entry per name of ``entries``: a
    back-end name (``make(name)``: the same resolution on that back-end) or ``"srmtp"``
    (last; ``SRMTP(damping or SRMTP_DAMPING)``). The form of a scenario's
    ``resolution_fallback`` / ``solver_time_budget_s``."""
    if isinstance(entries, str) or not all(isinstance(e, str) for e in entries):
        raise ResolutionError(f"fallback entries must be a list of back-end names or "
                              f"'srmtp', got {entries!r}")
    if not entries and budget_s is None:
        return first
    chain = [SRMTP(damping=damping or SRMTP_DAMPING) if name == "srmtp" else make(name)
             for name in entries]
    return Fallback([first, *chain], budget_s=budget_s)
