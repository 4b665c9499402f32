"""Raw linear tasks (thesis eq. 3.2 with a given Jacobian): no kinematic state needed."""

from __future__ import annotations

import numpy as np

from usm_qp.errors import TaskError
from usm_qp.tasks.base import Task, TaskKind, TaskRows, check_vector


def _check_matrix(name: str, what: str, value) -> np.ndarray:
    try:
        M = np.array(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise TaskError(f"task {name!r}: {what} is not numeric ({e})") from e
    if M.ndim != 2:
        raise TaskError(f"task {name!r}: {what} must be 2-D (m x nv), got shape {M.shape}")
    if M.shape[1] == 0:
        raise TaskError(f"task {name!r}: {what} has no columns")
    if not np.isfinite(M).all():
        raise TaskError(f"task {name!r}: {what} contains NaN or inf")
    return M


class LinearTask(Task):
    """A raw equality task ``J zeta = v`` (thesis eq. 3.2 with sigma_dot_d = v).

    ``J`` is m x nv, ``v`` has m entries; both finite. ``rows()`` needs no state.
    """

    kind = TaskKind.EQUALITY

    def __init__(self, J, v, name: str = "linear"):
        self.name = name
        self.J = _check_matrix(name, "J", J)
        self.v = check_vector(name, "v", v, self.J.shape[0])
        self._rows = TaskRows.trusted(name, self.J, self.v, self.v, self.kind)

    @property
    def nv(self) -> int:
        """Number of columns of J (the size of zeta)."""
        return self.J.shape[1]

    def rows(self, state=None) -> TaskRows:
        """``J zeta = v``, the same at every state."""
        return self._rows


class LinearInequality(Task):
    """A raw inequality task ``A zeta <= b`` (thesis section 4.2 as a linear constraint).

    ``A`` is m x nv and finite; ``b`` has m entries, finite or +inf (no bound).
    ``rows()`` needs no state.
    """

    kind = TaskKind.INEQUALITY

    def __init__(self, A, b, name: str = "linear_inequality"):
        self.name = name
        self.A = _check_matrix(name, "A", A)
        try:
            b = np.array(b, dtype=float)
        except (TypeError, ValueError) as e:
            raise TaskError(f"task {name!r}: b is not numeric ({e})") from e
        b = b.reshape(-1) if b.ndim <= 1 else b
        if b.shape != (self.A.shape[0],):
            raise TaskError(
                f"task {name!r}: b has shape {np.shape(b)}, expected ({self.A.shape[0]},)"
            )
        if not (b > -np.inf).all():  # also False for NaN
            raise TaskError(f"task {name!r}: b contains NaN or -inf")
        self.b = b
        self._rows = TaskRows.trusted(name, self.A, np.full_like(b, -np.inf), b, self.kind)

    @property
    def nv(self) -> int:
        """Number of columns of A (the size of zeta)."""
        return self.A.shape[1]

    def rows(self, state=None) -> TaskRows:
        """``-inf <= A zeta <= b``, the same at every state."""
        return self._rows
