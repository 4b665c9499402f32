"""QP back-ends chosen by name, through qpsolvers, and checked answers.

One registry (:data:`BACKENDS`) maps a name to a qpsolvers back-end, its pip extra, the
settings usm-qp uses (tight tolerances, so that back-ends agree; docs/solvers.md says
why each) and the settings of its cold retry. :func:`solve_qp` solves

    minimise 1/2 x^T H x + c^T x  s.t.  G x <= h,  A x = b,  lb <= x <= ub

and :class:`QPWorkspace` the two-sided form ``lower <= C x <= upper`` of the IK hot path
(through the back-ends' own APIs where that measured faster). Both return x or raise
:class:`~usm_qp.errors.QPSolveError`: a back-end that raises, returns nothing, returns
NaN or a point that violates its own constraints has failed, and never answers. Names
are never picked silently: an unknown or missing back-end raises
:class:`~usm_qp.errors.SolverNotFound` listing the installed ones.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import qpsolvers
import scipy.sparse as spa

from usm_qp.checks import as_matrix, as_name, as_vector
from usm_qp.errors import ParameterError, QPSolveError, SolverNotFound
from usm_qp.jit import jit

ANSWER_TOL = 1e-6  # an answer violating a constraint by more than this (x (1 + |bound|)) failed


@dataclass(frozen=True)
class Backend:
    """A registered QP back-end: qpsolvers name, pip extra, settings and retry settings.

    ``options``: the settings of every solve, as qpsolvers' keyword arguments (the native
    paths of :class:`~usm_qp.resolutions.workspace.QPWorkspace` read the same names);
    ``retry``: the settings of the one cold
    retry after a failed solve (None: no retry, the back-end is deterministic);
    ``sparse``: it wants scipy.sparse CSC matrices; ``function``: a custom back-end
    ``function(problem: QPProblem, initvals, **options) -> x`` (None for "no
    solution"; it may raise), None for qpsolvers' own.
    """

    name: str
    extra: str
    options: dict = field(default_factory=dict)
    sparse: bool = False
    retry: dict | None = None
    function: Callable | None = None


_PROXQP = {"eps_abs": 1e-9, "eps_rel": 0.0, "check_duality_gap": True,
           "eps_duality_gap_abs": 1e-9, "eps_duality_gap_rel": 0.0, "rho": 1e-9}
BACKENDS: dict[str, Backend] = {
    b.name: b
    for b in (
        Backend("proxqp", "proxqp", _PROXQP,
                retry={**_PROXQP, "eps_abs": 1e-7, "eps_duality_gap_abs": 1e-7,
                       "max_iter": 100_000}),
        Backend("osqp", "osqp", {"eps_abs": 1e-6, "eps_rel": 0.0, "polishing": True,
                                 "polish_refine_iter": 10, "max_iter": 100_000,
                                 "eps_dual_inf": 1e-14, "raise_error": False}, True,
                retry={"eps_abs": 1e-5, "eps_rel": 0.0, "polishing": True,
                       "polish_refine_iter": 10, "max_iter": 200_000,
                       "eps_dual_inf": 1e-14, "scaling": 0, "raise_error": False}),
        Backend("daqp", "daqp", {"primal_tol": 1e-9, "eps_prox": 1e-6, "eta_prox": 1e-12},
                retry={"primal_tol": 1e-8, "eps_prox": 1e-8, "eta_prox": 1e-10,
                       "iter_limit": 100_000}),
        Backend("quadprog", "quadprog"),
        Backend("clarabel", "clarabel",
                {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-9,
                 "tol_ktratio": 1e-8, "max_iter": 400}, True,
                {"tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8, "tol_feas": 1e-8,
                 "max_iter": 500}),
        Backend("piqp", "piqp", {"eps_abs": 1e-10, "eps_rel": 0.0, "backend": "dense",
                                 "eps_duality_gap_abs": 1e-11, "eps_duality_gap_rel": 0.0,
                                 "max_iter": 500},
                retry={"eps_abs": 1e-8, "eps_rel": 0.0, "backend": "sparse",
                       "eps_duality_gap_abs": 1e-10, "eps_duality_gap_rel": 0.0,
                       "max_iter": 1000}),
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
    """Register ``function(problem, initvals, **options) -> x | None`` as back-end ``name``
    (docs/architecture.md, "Add a QP back-end").

    It is then chosen by name like any qpsolvers back-end (resolutions, allocator,
    scenario files). Returns the :class:`Backend`; an existing name is replaced.
    """
    as_name(name, "register_backend: name")
    if not callable(function):
        raise ParameterError(f"register_backend: function must be callable, got {function!r}")
    if options is not None and not isinstance(options, dict):
        raise ParameterError(f"register_backend: options must be a dict, got {options!r}")
    backend = BACKENDS[name] = Backend(name, "", dict(options or {}), function=function)
    return backend


def check_options(solver: str, options: dict, what: str, error=ParameterError) -> dict:
    """``options`` if back-end ``solver`` accepts them: one small QP is solved with them
    (an unknown or bad option would otherwise fail every solve, later); ``error``
    naming ``what`` otherwise."""
    backend = get_backend(solver)
    if not isinstance(options, dict):
        raise error(f"{what}: options must be a dict of the back-end's settings, got "
                    f"{options!r}")
    if not options:
        return options
    probe = QPProblem(np.eye(2), -np.ones(2), np.eye(2), np.full(2, 0.5))
    try:
        solve_once(probe, backend, {**backend.options, **options})
    except QPSolveError as e:
        raise error(f"{what}: back-end {solver!r} rejects the options {options}: "
                    f"{e.__cause__ or e}") from None
    return options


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
        for what in ("H", "c", "G", "h", "A", "b", "lb", "ub"):
            value = getattr(self, what)
            if value is not None or what in ("H", "c"):
                object.__setattr__(self, what, _qp_array(what, value))
        n = self.c.shape[0]
        if self.H.shape != (n, n):
            raise ParameterError(f"QP: H has shape {self.H.shape} but c has {n} entries "
                                 "(expected H (n, n) and c (n,))")
        for M, v, what in ((self.G, self.h, "G/h"), (self.A, self.b, "A/b")):
            if (M is None) != (v is None):
                raise ParameterError(f"QP: {what} must be given together")
            if M is not None and (M.shape != (len(v), n) or v.ndim != 1):
                raise ParameterError(f"QP: {what} shapes {M.shape} / {v.shape} disagree "
                                     f"(n = {n})")
        for v, what in ((self.lb, "lb"), (self.ub, "ub")):
            if v is not None and v.shape != (n,):
                raise ParameterError(f"QP: {what} has shape {v.shape}, expected ({n},)")

    def violation(self, x: np.ndarray) -> float:
        """The largest constraint violation at x, relative to 1 + |bound| (inf when x is
        not finite)."""
        x = np.ascontiguousarray(x, dtype=np.float64)
        if not np.isfinite(x).all():
            return np.inf
        worst = 0.0
        if self.G is not None:
            worst = max_violation(self.G, np.full(len(self.h), -np.inf), self.h, x)
        if self.A is not None:
            worst = max(worst, max_violation(self.A, self.b, self.b, x))
        for bound, excess in ((self.lb, None if self.lb is None else self.lb - x),
                              (self.ub, None if self.ub is None else x - self.ub)):
            finite = None if bound is None else np.isfinite(bound)
            if finite is not None and finite.any():
                worst = max(worst, float(np.max(excess[finite] /
                                                (1.0 + np.abs(bound[finite])))))
        return worst


def _qp_array(what: str, value) -> np.ndarray:
    """A float matrix (H, G, A) or vector (the others) with no NaN (inf only in the
    bounds h, lb, ub), else ParameterError."""
    ndim = 2 if what in ("H", "G", "A") else 1
    bound = what in ("h", "lb", "ub")
    if type(value) is not np.ndarray or value.dtype != np.float64:  # convert and check
        check = as_matrix if ndim == 2 else as_vector
        value = check(value, f"QP: {what}", allow_inf=bound)
    if value.ndim != ndim:  # a float array, as the hot path builds them
        raise ParameterError(f"QP: {what} must be {ndim}-D, got shape {value.shape}")
    if bound:  # no NaN, and no bound that no x meets (h, ub = -inf; lb = +inf)
        if not ((value < np.inf) if what == "lb" else (value > -np.inf)).all():
            side = "+inf" if what == "lb" else "-inf"
            raise ParameterError(f"QP: {what} contains NaN or {side} (no x meets it)")
    elif not np.isfinite(value).all():
        raise ParameterError(f"QP: {what} contains NaN or inf")
    return value


@jit
def max_violation(C, lower, upper, x):
    """The largest violation of ``lower <= C x <= upper`` relative to 1 + |bound| (inf
    bounds ignored); inf when x has a NaN or inf entry."""
    for v in x:
        if not np.isfinite(v):
            return np.inf
    worst = 0.0
    for i in range(C.shape[0]):
        Cx = np.dot(C[i], x)
        if np.isfinite(upper[i]):
            worst = max(worst, (Cx - upper[i]) / (1.0 + abs(upper[i])))
        if np.isfinite(lower[i]):
            worst = max(worst, (lower[i] - Cx) / (1.0 + abs(lower[i])))
    return worst


def checked(x, solver: str, violation: Callable[[np.ndarray], float]) -> np.ndarray:
    """``x`` as a float array if it is an answer: not None, finite, and within ANSWER_TOL
    of its constraints (``violation(x)``, inf for a non-finite x); QPSolveError with
    reason "invalid answer" otherwise."""
    if x is None:
        raise QPSolveError(f"QP solver {solver!r} found no solution (infeasible or failed)")
    x = np.ascontiguousarray(x, dtype=np.float64)
    worst = violation(x)
    if worst > ANSWER_TOL:
        what = "NaN or inf" if worst == np.inf else \
            f"a point violating its constraints by {worst:.1e}"
        raise QPSolveError(f"QP solver {solver!r} returned {what}", "invalid answer")
    return x


def solve_qp(problem: QPProblem, solver: str, initvals: np.ndarray | None = None,
             **options) -> np.ndarray:
    """Solve ``problem`` with the back-end ``solver``; returns x, raises QPSolveError.

    ``options`` override the registry's settings; a failed solve is retried once, cold,
    with the back-end's ``retry`` settings.
    """
    backend = get_backend(solver)
    if not isinstance(problem, QPProblem):
        raise ParameterError(f"solve_qp: problem must be a QPProblem, got "
                             f"{type(problem).__name__}")
    if initvals is not None:
        initvals = as_vector(initvals, "solve_qp: initvals (a start point)", len(problem.c))
    try:
        return solve_once(problem, backend, {**backend.options, **options}, initvals)
    except QPSolveError:
        if backend.retry is None:
            raise
    return solve_once(problem, backend, {**backend.retry, **options})


def solve_once(problem: QPProblem, backend: Backend, kwargs: dict,
               initvals: np.ndarray | None = None) -> np.ndarray:
    """One solve of ``problem`` by ``backend`` with exactly ``kwargs`` (no retry)."""
    if backend.function is not None:
        try:
            x = backend.function(problem, initvals, **kwargs)
        except QPSolveError:
            raise
        except Exception as e:  # a custom back-end may raise anything
            raise QPSolveError(f"QP solver {backend.name!r} failed: {e}", "error") from e
        return checked(x, backend.name, problem.violation)
    G, h = _finite_rows(problem.G, problem.h)
    H, A = problem.H, problem.A
    if backend.sparse:
        H = spa.csc_matrix(H)
        G = None if G is None else spa.csc_matrix(G)
        A = None if A is None else spa.csc_matrix(A)
    try:
        x = qpsolvers.solve_qp(H, problem.c, G, h, A, problem.b, problem.lb, problem.ub,
                               solver=backend.name, initvals=initvals, **kwargs)
    except Exception as e:  # back-ends raise their own types on bad problems
        raise QPSolveError(f"QP solver {backend.name!r} failed: {e}", "error") from e
    return checked(x, backend.name, problem.violation)


def _finite_rows(G, h):
    """Drop rows ``G x <= +inf`` (not every back-end accepts inf)."""
    if G is None:
        return None, None
    keep = np.isfinite(h)
    if not np.any(keep):
        return None, None
    return (G, h) if np.all(keep) else (G[keep], h[keep])
