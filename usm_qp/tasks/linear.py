"""Raw linear tasks (thesis eq. 3.2 with a given Jacobian): no kinematic state needed."""

from __future__ import annotations

import numpy as np

from usm_qp.checks import as_matrix, as_vector
from usm_qp.errors import TaskError
from usm_qp.tasks.base import Task, TaskKind, TaskRows, check_vector, is_scalar


def _check_matrix(name: str, what: str, value) -> np.ndarray:
    """A finite m x nv matrix (nv >= 1), else a TaskError naming the task."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == 2 \
            and value.shape[1] and np.isfinite(value).all():
        return value.copy()  # the common case, without as_matrix's conversions
    M = as_matrix(value, f"task {name!r}: {what} (m x nv)", error=TaskError)
    if M.shape[1] == 0:
        raise TaskError(f"task {name!r}: {what} has no columns")
    return M


class LinearTask(Task):
    """A raw equality task ``J zeta = v`` (thesis eq. 3.2 with sigma_dot_d = v).

    ``J`` is m x nv, ``v`` has m entries; both finite. ``rows(state)`` ignores the state.
    """

    needs_state = False

    def __init__(self, J, v, name: str = "linear"):
        super().__init__(name, TaskKind.EQUALITY)
        self.J = _check_matrix(name, "J", J)
        self.v = check_vector(name, "v (one entry per row of J)", v, self.J.shape[0])
        self._rows = TaskRows(name, self.J, self.v, self.v, self.kind)

    @property
    def nv(self) -> int:
        """Number of columns of J (the size of zeta)."""
        return self.J.shape[1]

    def rows(self, state) -> TaskRows:
        """``J zeta = v``, the same at every state."""
        return self._rows


class LinearInequality(Task):
    """A raw inequality task ``A zeta <= b`` (thesis section 4.2 as a linear constraint).

    ``A`` is m x nv and finite; ``b`` has m entries, finite or +inf (no bound).
    ``rows(state)`` ignores the state.
    """

    needs_state = False

    def __init__(self, A, b, name: str = "linear_inequality"):
        super().__init__(name, TaskKind.INEQUALITY)
        self.A = _check_matrix(name, "A", A)
        if type(b) is np.ndarray and b.dtype == np.float64 and b.ndim == 1:
            b = b.copy()  # the common case, without as_vector's conversions
        else:
            b = as_vector([b] if is_scalar(b) else b, f"task {name!r}: b", error=TaskError,
                          allow_inf=True)
        if b.shape != (self.A.shape[0],):
            raise TaskError(f"task {name!r}: b has shape {b.shape}, expected "
                            f"({self.A.shape[0]},) (one entry per row of A)")
        if b.size and not b.min() > -np.inf:  # False for NaN too
            raise TaskError(f"task {name!r}: b contains NaN or -inf (no zeta meets it)")
        self.b = b
        self._rows = TaskRows(name, self.A, np.full_like(b, -np.inf), b, self.kind)

    @property
    def nv(self) -> int:
        """Number of columns of A (the size of zeta)."""
        return self.A.shape[1]

    def rows(self, state) -> TaskRows:
        """``-inf <= A zeta <= b``, the same at every state."""
        return self._rows
