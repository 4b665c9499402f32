"""Fallback chains of resolutions for solver faults (docs/reliability.md).

``fallback`` entries name what solves the tick when the back-end before it fails, finds
no solution or answers too late (:meth:`~usm_qp.resolutions.base.Resolution.set_fallback`):
a QP back-end name (the same resolution, same damping, on that back-end), ``"srmtp"``
(thesis eq. 3.5, closed form: it never fails) or a ready :class:`Resolution`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from usm_qp.errors import TaskError
from usm_qp.resolutions.base import Resolution
from usm_qp.resolutions.srmtp import SRMTP

SRMTP_DAMPING = 1e-3  # lambda of an "srmtp" fallback when the resolution's damping is 0


def build_chain(owner: str, entries: Iterable, make: Callable[[str], Resolution],
                damping: float) -> tuple[Resolution, ...]:
    """The resolutions of a ``fallback`` list; ``make(solver)`` builds a QP entry.

    ``"srmtp"`` may only come last (nothing after it would ever run).
    """
    if isinstance(entries, str):
        entries = (entries,)
    entries = tuple(entries)
    chain = []
    for k, entry in enumerate(entries):
        if isinstance(entry, Resolution):
            chain.append(entry)
        elif entry == "srmtp":
            if k != len(entries) - 1:
                raise TaskError(f"{owner}: fallback 'srmtp' must come last (it never fails), "
                                f"got {list(entries)}")
            chain.append(SRMTP(damping=damping or SRMTP_DAMPING))
        elif isinstance(entry, str):
            chain.append(make(entry))  # SolverNotFound for an unknown back-end, now
        else:
            raise TaskError(f"{owner}: fallback entries are back-end names, 'srmtp' or "
                            f"resolutions, got {entry!r}")
    return tuple(chain)
