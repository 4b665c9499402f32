"""QP back-ends chosen by name, through qpsolvers (SPEC section 5; STYLE rule 3).

One registry maps a name to a qpsolvers back-end, its pip extra and the options usm-qp
uses (tight tolerances so that back-ends agree). :func:`solve_qp` solves

    minimise 1/2 x^T H x + c^T x  s.t.  G x <= h,  A x = b,  lb <= x <= ub

and returns x or raises :class:`QPSolveError`; it is shared by the IK resolutions and the
thrust allocator. Names are never picked silently: an unknown or missing back-end raises
:class:`~usm_qp.errors.SolverNotFound` listing the installed ones.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import qpsolvers
import scipy.sparse as spa

from usm_qp.errors import QPSolveError, SolverNotFound


@dataclass(frozen=True)
class Backend:
    """A registered QP back-end: qpsolvers name, pip extra and default options."""

    name: str
    extra: str
    options: dict = field(default_factory=dict)
    sparse: bool = False  # the back-end wants scipy.sparse CSC matrices
    fallback: dict | None = None  # looser options retried once if the tight ones fail
    # a custom back-end: function(problem: QPProblem, initvals, **options) -> x, or None
    # for "no solution"; it may raise (reported as "error"). None: qpsolvers' back-end
    function: Callable | None = None


_TIGHT = {"eps_abs": 1e-10, "eps_rel": 0.0}
BACKENDS: dict[str, Backend] = {
    b.name: b
    for b in (
        Backend("proxqp", "proxqp", dict(_TIGHT), fallback={"eps_abs": 1e-8, "eps_rel": 0.0}),
        Backend("osqp", "osqp", {"eps_abs": 1e-8, "eps_rel": 0.0, "polishing": True,
                                 "max_iter": 100_000}, True,
                fallback={"eps_abs": 1e-6, "eps_rel": 0.0, "polishing": True}),
        Backend("daqp", "daqp"),
        Backend("quadprog", "quadprog"),
        Backend("clarabel", "clarabel",
                {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9}, True,
                {"tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7, "tol_feas": 1e-7}),
        Backend("piqp", "piqp", dict(_TIGHT), fallback={"eps_abs": 1e-8, "eps_rel": 0.0}),
        Backend("cvxopt", "cvxopt"),
        Backend("ecos", "ecos", sparse=True),
        Backend("highs", "highs", sparse=True),
        Backend("qpalm", "qpalm", sparse=True),
        Backend("qpoases", "qpoases"),
        Backend("scs", "scs", sparse=True),
        Backend("hpipm", "hpipm"),
        Backend("gurobi", "gurobi"),
        Backend("mosek", "mosek"),
    )
}


def register_backend(name: str, function: Callable, options: dict | None = None) -> Backend:
    """Register ``function(problem, initvals, **options) -> x | None`` as back-end ``name``.

    It is then chosen by name like any qpsolvers back-end (resolutions, allocator,
    scenario files). Returns the :class:`Backend`; an existing name is replaced.
    """
    if not isinstance(name, str) or not name or not callable(function):
        raise ValueError("register_backend needs a name and a callable")
    backend = BACKENDS[name] = Backend(name, "", dict(options or {}), function=function)
    return backend


def available_solvers() -> list[str]:
    """Registered back-ends that are installed (or custom functions), in registry order."""
    installed = set(qpsolvers.available_solvers)
    return [name for name, b in BACKENDS.items() if b.function is not None or name in installed]


def get_backend(name: str) -> Backend:
    """The registered, installed back-end called ``name``; SolverNotFound otherwise."""
    installed = ", ".join(available_solvers()) or "none"
    backend = BACKENDS.get(name) if isinstance(name, str) else None
    if backend is None:
        raise SolverNotFound(
            f"unknown QP solver {name!r}; installed: {installed}; known: "
            f"{', '.join(BACKENDS)} (install one with: pip install qpsolvers[NAME])"
        )
    if backend.function is None and name not in qpsolvers.available_solvers:
        raise SolverNotFound(
            f"QP solver {name!r} is not installed (installed: {installed}); "
            f"install it with: pip install qpsolvers[{backend.extra}]"
        )
    return backend


@dataclass(frozen=True)
class QPProblem:
    """minimise 1/2 x^T H x + c^T x s.t. G x <= h, A x = b, lb <= x <= ub (dense)."""

    H: np.ndarray
    c: np.ndarray
    G: np.ndarray | None = None
    h: np.ndarray | None = None
    A: np.ndarray | None = None
    b: np.ndarray | None = None
    lb: np.ndarray | None = None
    ub: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.c)
        if np.shape(self.H) != (n, n):
            raise ValueError(f"QP: H has shape {np.shape(self.H)}, expected ({n}, {n})")
        for M, v, what in ((self.G, self.h, "G/h"), (self.A, self.b, "A/b")):
            if (M is None) != (v is None):
                raise ValueError(f"QP: {what} must be given together")
            if M is not None and (np.shape(M) != (len(v), n)):
                raise ValueError(f"QP: {what} shapes {np.shape(M)} / {np.shape(v)} disagree")


def _finite_rows(G, h):
    """Drop rows ``G x <= +inf`` (not every back-end accepts inf)."""
    if G is None:
        return None, None
    keep = np.isfinite(h)
    if not np.any(keep):
        return None, None
    return (G, h) if np.all(keep) else (G[keep], h[keep])


def solve_qp(problem: QPProblem, solver: str, initvals: np.ndarray | None = None,
             **options) -> np.ndarray:
    """Solve ``problem`` with the back-end ``solver``; returns x, raises QPSolveError.

    ``options`` override the registry's defaults for that back-end; if the tight
    defaults fail, the back-end's looser ``fallback`` options are tried once.
    """
    backend = get_backend(solver)
    try:
        return _solve(problem, backend, initvals, {**backend.options, **options})
    except QPSolveError:
        if backend.fallback is None:
            raise
    return _solve(problem, backend, initvals, {**backend.fallback, **options})


def _solve(problem: QPProblem, backend: Backend, initvals, kwargs: dict) -> np.ndarray:
    solver = backend.name
    if backend.function is not None:
        return _solve_custom(problem, backend, initvals, kwargs)
    G, h = _finite_rows(problem.G, problem.h)
    H, A = problem.H, problem.A
    if backend.sparse:
        H = spa.csc_matrix(H)
        G = None if G is None else spa.csc_matrix(G)
        A = None if A is None else spa.csc_matrix(A)
    try:
        x = qpsolvers.solve_qp(
            H, problem.c, G, h, A, problem.b, problem.lb, problem.ub,
            solver=backend.name, initvals=initvals, **kwargs,
        )
    except Exception as e:  # back-ends raise their own types on bad problems
        raise QPSolveError(f"QP solver {solver!r} failed: {e}", reason="error") from e
    if x is None or not np.all(np.isfinite(x)):
        raise QPSolveError(f"QP solver {solver!r} found no solution (infeasible or failed)")
    return np.asarray(x, dtype=float)


def _solve_custom(problem: QPProblem, backend: Backend, initvals, kwargs: dict) -> np.ndarray:
    """A registered function back-end: its exceptions and None become QPSolveError."""
    try:
        x = backend.function(problem, initvals, **kwargs)
    except QPSolveError:
        raise
    except Exception as e:  # a custom back-end may raise anything
        raise QPSolveError(f"QP solver {backend.name!r} failed: {e}", reason="error") from e
    if x is None or not np.all(np.isfinite(x)):
        raise QPSolveError(f"QP solver {backend.name!r} found no solution")
    return np.asarray(x, dtype=float)


_DAQP_INF = 1e30  # daqp reads |bound| >= 1e30 as no bound
_PROXQP_INF = 1e20  # proxsuite's infinity


class QPWorkspace:
    """A reusable solver for the IK hot path: min 1/2 x^T H x + c^T x, lower <= C x <= upper.

    Measured on the HQP levels (benchmarks/micro.py): the back-ends' own APIs beat
    qpsolvers' generic conversion for small dense QPs, so

    * ``proxqp``: one proxsuite dense ``QP`` per problem size, updated in place
      (``update`` + ``solve``) and warm-started from its previous solution;
    * ``daqp``: ``daqp.solve`` with two-sided rows natively;
    * ``quadprog``: ``quadprog.solve_qp`` with the rows split into ``C^T x >= b``;
    * any other back-end: :func:`solve_qp` (qpsolvers), ``G x <= h`` form.

    ``options`` other than the defaults force the qpsolvers path (they are its kwargs).
    """

    def __init__(self, solver: str, **options):
        self.backend = get_backend(solver)
        self.solver = solver
        self.options = options
        self._proxqp: dict[tuple[int, int], object] = {}
        native = {"proxqp": self._solve_proxqp, "daqp": self._solve_daqp,
                  "quadprog": self._solve_quadprog}
        self._native = None if options else native.get(solver)

    def solve(self, H: np.ndarray, c: np.ndarray, C: np.ndarray, lower: np.ndarray,
              upper: np.ndarray) -> np.ndarray:
        """x, or QPSolveError naming the back-end."""
        if self._native is not None:
            try:
                return self._native(H, c, C, lower, upper)
            except QPSolveError:
                raise
            except Exception as e:  # the native APIs raise their own types on bad input
                raise QPSolveError(f"QP solver {self.solver!r} failed: {e}",
                                   reason="error") from e
        up, lo = np.isfinite(upper), np.isfinite(lower)
        G = np.vstack([C[up], -C[lo]])
        h = np.concatenate([upper[up], -lower[lo]])
        problem = QPProblem(H, c, G, h) if len(h) else QPProblem(H, c)
        return solve_qp(problem, self.solver, **self.options)

    def _solve_daqp(self, H, c, C, lower, upper):
        import daqp

        x, _, exitflag, _ = daqp.solve(
            H, c, C, np.minimum(upper, _DAQP_INF), np.maximum(lower, -_DAQP_INF),
            primal_tol=1e-9,
        )
        if exitflag < 1:
            raise QPSolveError(f"QP solver 'daqp' found no solution (exit flag {exitflag})")
        return np.asarray(x, dtype=float)

    def _solve_quadprog(self, H, c, C, lower, upper):
        import quadprog

        up, lo = np.isfinite(upper), np.isfinite(lower)
        Cq = np.vstack([-C[up], C[lo]]).T
        b = np.concatenate([-upper[up], lower[lo]])
        try:
            return quadprog.solve_qp(H, -c, Cq, b, 0)[0]
        except ValueError as e:  # "constraints are inconsistent" or a bad H
            reason = "no solution" if "inconsistent" in str(e) else "error"
            raise QPSolveError(f"QP solver 'quadprog' failed: {e}", reason=reason) from e

    def _proxqp_fresh(self, H, c, C, lower, upper, eps_abs: float):
        import proxsuite

        qp = proxsuite.proxqp.dense.QP(H.shape[0], 0, C.shape[0])
        qp.settings.eps_abs = eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.verbose = False
        qp.init(H, c, None, None, C, lower, upper)
        qp.solve()  # cold: warm-starting before a first result crashes proxsuite
        return qp

    def _solve_proxqp(self, H, c, C, lower, upper):
        import proxsuite

        solved = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        key = (H.shape[0], C.shape[0])
        lower = np.maximum(lower, -_PROXQP_INF)
        upper = np.minimum(upper, _PROXQP_INF)
        qp = self._proxqp.get(key)
        if qp is None:
            qp = self._proxqp_fresh(H, c, C, lower, upper, self.backend.options["eps_abs"])
            qp.settings.initial_guess = (
                proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            )
            self._proxqp[key] = qp
        else:
            qp.update(H=H, g=c, C=C, l=lower, u=upper)
            qp.solve()
        if qp.results.info.status == solved:
            return np.array(qp.results.x)
        del self._proxqp[key]  # the next call starts cold
        retry = self._proxqp_fresh(H, c, C, lower, upper, self.backend.fallback["eps_abs"])
        if retry.results.info.status != solved:
            raise QPSolveError(f"QP solver 'proxqp' found no solution "
                               f"({retry.results.info.status})")
        return np.array(retry.results.x)


def solve_qp_two_sided(H: np.ndarray, c: np.ndarray, C: np.ndarray, lower: np.ndarray,
                       upper: np.ndarray, solver: str, **options) -> np.ndarray:
    """One-off min 1/2 x^T H x + c^T x s.t. lower <= C x <= upper (inf = no bound)."""
    return QPWorkspace(solver, **options).solve(H, c, C, lower, upper)
