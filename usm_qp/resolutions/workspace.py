"""One level's QP solver on the IK hot path: ``lower <= C x <= upper``, checked answers.

Measured on the HQP levels (benchmarks/micro.py): the back-ends' own APIs beat
qpsolvers' generic conversion for small dense QPs, so :class:`QPWorkspace` calls

* ``proxqp``: a proxsuite dense ``QP``, kept while the problem size stays the same and
  warm-started from its previous solution (``update`` + ``solve``);
* ``daqp``: ``daqp.solve`` with two-sided rows natively;
* ``quadprog``: ``quadprog.solve_qp`` with the rows split into ``C^T x >= b``;
* any other back-end: :func:`usm_qp.solvers.solve_qp`'s path (qpsolvers), ``G x <= h``.

Options other than the registry's force the qpsolvers path (they are its kwargs). Every
answer is checked (:func:`usm_qp.solvers.checked`).
"""

from __future__ import annotations

import numpy as np

from usm_qp.errors import QPSolveError
from usm_qp.solvers import QPProblem, checked, get_backend, max_violation, solve_once

_PROXQP_INF = 1e20  # proxsuite's infinity


class QPWorkspace:
    """min 1/2 x^T H x + c^T x s.t. lower <= C x <= upper (inf = no bound) with back-end
    ``solver``, reused across ticks (one per HQP level)."""

    def __init__(self, solver: str, **options):
        self.backend = get_backend(solver)
        self.solver = solver
        self.options = options
        self._proxqp = None  # the proxsuite QP of the last problem size, warm-started
        native = {"proxqp": self._proxqp_warm, "daqp": self._daqp,
                  "quadprog": self._quadprog}
        self._native = None if options else native.get(solver)

    def __getstate__(self) -> dict:
        """Pickles and copies leave the proxsuite object behind (the next solve starts
        cold)."""
        return {**self.__dict__, "_proxqp": None}

    def solve(self, H, c, C, lower, upper) -> np.ndarray:
        """x with the back-end's settings (warm-started where it supports it)."""
        return self._run(self._native, self.backend.options, H, c, C, lower, upper)

    def solve_cold(self, H, c, C, lower, upper) -> np.ndarray:
        """x with the back-end's cold-retry settings, without a warm start; QPSolveError
        with reason "no retry" for a back-end without them (deterministic ones)."""
        if self.backend.retry is None:
            raise QPSolveError(f"QP solver {self.solver!r} has no retry settings", "no retry")
        self._proxqp = None
        native = None if self.options else {"proxqp": self._proxqp_cold,
                                            "daqp": self._daqp}.get(self.solver)
        return self._run(native, self.backend.retry, H, c, C, lower, upper)

    def _run(self, native, settings: dict, H, c, C, lower, upper) -> np.ndarray:
        if native is None:
            up, lo = np.isfinite(upper), np.isfinite(lower)
            G, h = np.vstack([C[up], -C[lo]]), np.concatenate([upper[up], -lower[lo]])
            problem = QPProblem(H, c, G, h) if h.size else QPProblem(H, c)
            return solve_once(problem, self.backend, {**settings, **self.options})
        try:
            x = native(settings, H, c, C, lower, upper)
        except QPSolveError:
            raise
        except Exception as e:  # the native APIs raise their own types on bad input
            raise QPSolveError(f"QP solver {self.solver!r} failed: {e}", "error") from e
        return checked(x, self.solver, lambda v: max_violation(C, lower, upper, v))

    @staticmethod
    def _daqp(settings, H, c, C, lower, upper):
        import daqp

        x, _, exitflag, _ = daqp.solve(H, c, C, upper, lower, **settings)  # inf: no bound
        if exitflag < 1:
            raise QPSolveError(f"QP solver 'daqp' found no solution (exit flag {exitflag})")
        return x

    @staticmethod
    def _quadprog(settings, H, c, C, lower, upper):
        import quadprog

        up, lo = np.isfinite(upper), np.isfinite(lower)
        Cq = np.vstack([-C[up], C[lo]]).T
        b = np.concatenate([-upper[up], lower[lo]])
        try:
            return quadprog.solve_qp(H, -c, Cq, b, 0)[0]
        except ValueError as e:  # "constraints are inconsistent" or a bad H
            reason = "no solution" if "inconsistent" in str(e) else "error"
            raise QPSolveError(f"QP solver 'quadprog' failed: {e}", reason) from e

    def _proxqp_warm(self, settings, H, c, C, lower, upper):
        import proxsuite

        lower, upper = np.maximum(lower, -_PROXQP_INF), np.minimum(upper, _PROXQP_INF)
        qp = self._proxqp
        if qp is None or (qp.model.dim, qp.model.n_in) != (H.shape[0], C.shape[0]):
            qp = self._proxqp = _proxqp_new(settings, H, c, C, lower, upper)
            qp.settings.initial_guess = (
                proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT)
        else:
            qp.update(H=H, g=c, C=C, l=lower, u=upper)
            qp.solve()
        return _proxqp_answer(qp)

    def _proxqp_cold(self, settings, H, c, C, lower, upper):
        lower, upper = np.maximum(lower, -_PROXQP_INF), np.minimum(upper, _PROXQP_INF)
        return _proxqp_answer(_proxqp_new(settings, H, c, C, lower, upper))


def _proxqp_new(settings: dict, H, c, C, lower, upper):
    """A proxsuite dense QP with ``settings``, solved once cold."""
    import proxsuite

    qp = proxsuite.proxqp.dense.QP(H.shape[0], 0, C.shape[0])
    for key, value in settings.items():  # qpsolvers' names; its "rho" is the initial one
        setattr(qp.settings, "default_rho" if key == "rho" else key, value)
    qp.settings.verbose = False
    qp.init(H, c, None, None, C, lower, upper)
    qp.solve()  # cold: warm-starting before a first result crashes proxsuite
    return qp


def _proxqp_answer(qp) -> np.ndarray:
    import proxsuite

    status = qp.results.info.status
    if status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
        raise QPSolveError(f"QP solver 'proxqp' found no solution ({status})")
    return np.array(qp.results.x)
