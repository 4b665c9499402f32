"""Thrust allocation: thruster forces u from a commanded base wrench tau_c = T(q) u.

Two methods (thesis sec. 3.2 and beyond it):

* ``"pinv"``: the thesis' damped pseudoinverse u = T^T (T T^T + lambda^2 I)^-1 tau_c
  (eq. 3.13), then clipped to each thruster's limits u_min,j <= u_j <= u_max,j; lambda 0
  is the formula's limit, the Moore-Penrose pseudoinverse T^+ (least-squares wrench,
  least thrust) for any rank of T(q);
* ``"qp"``: the saturated QP min ||W (T u - tau_c)||^2 s.t. max(u_min, u_prev - du) <= u
  <= min(u_max, u_prev + du), solved lexicographically (stage 1: least wrench error;
  stage 2: least effort ||u||^2 keeping stage 1's wrench), so a demand that the bounds
  allow is reproduced exactly and the error is never larger than pinv + clip's (clipped
  pinv is a feasible point of stage 1). The cascade is solved in three steps: (a) the
  exact minimum-norm T^+ tau_c, if it lies within the bounds, solves both stages with no
  QP; (b) else, when tau_c is in T's range, a small QP over the null space of T finds the
  least-effort exact solution within the bounds; (c) else (or if (b) is infeasible) the
  two stages are solved as QPs over u, stage 1 with a 1e-9 regulariser.

Near-singular T(q). Exactness has a price where T is almost rank-deficient: a straight
USM has no roll authority, and a few degrees of joint deflection give the roll direction a
singular value of ~1e-3, so an exact allocation meets a 0.1 N m roll demand with ~100 N
of opposing thrusts (and chatters in the loop). The thesis' damping lambda exists for
this (eq. 3.13). The QP's counterpart is ``min_singular_value`` (sigma_min, [N/N] for
force directions, [m] for moment ones): demand components along left singular
directions of T whose singular value is below it are dropped before the QP (and show in
the reported wrench error). The default 0 keeps the allocation exact.

Limits are per thruster, possibly asymmetric (an MJCF ``ctrlrange="-25 50"``):
:meth:`ThrustAllocator.from_params` takes them from ``robot.thrust_limits`` unless the
parameters override them. The factorisations of T (its damped inverses and SVD) are kept
while the same T comes back (compared by value), so a controller that reuses T(q)
between ticks pays for them once.

Faults (docs/reliability.md). A QP stage that the back-end fails (QPSolveError) degrades
to pinv + clip, recorded in ``AllocationResult.fallback`` and in
:meth:`ThrustAllocator.diagnostics`. A failed
thruster (:meth:`ThrustAllocator.fail_thruster`) is removed from T(q): the healthy
columns T_h get the demand minus the known wrench of the stuck ones, tau_c - T_s u_s
(mode "zero": u_s = 0), so a demand that T_h can meet is met exactly, and the failed
thrusters are never commanded (their entry of u is the force they give: 0 or u_s).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from pydantic import PositiveFloat, model_validator

from usm_qp.checks import as_choice, as_float, as_int
from usm_qp.control.allocation_kernel import damped_allocation, exact_allocation_in_bounds
from usm_qp.control.saturated_qp import Factors, QPSolveError, saturated_allocation
from usm_qp.errors import AllocationError, StateError
from usm_qp.kinematics import Robot
from usm_qp.params import F, Params
from usm_qp.solvers import get_backend

Method = Literal["pinv", "qp"]
METHODS = get_args(Method)
FailureMode = Literal["zero", "stuck"]  # no force / frozen at its last thrust
FAILURE_MODES = get_args(FailureMode)
SATURATION_TOL = 1e-6  # [N] a thrust this close to its limit counts as saturated
Limit = float | tuple[float, ...] | None


def check_solver(name: str) -> str:
    """Return ``name`` if the solver registry has it installed, else raise SolverNotFound."""
    get_backend(name)
    return name


class AllocationParams(Params):
    """Thrust allocation (thesis eq. 3.13, or the saturated QP); the scenario's
    ``[allocation]`` table. Limits are one number (every thruster) or one per thruster;
    None takes the robot's (:meth:`ThrustAllocator.from_params`)."""

    error = AllocationError

    method: Method = F("pinv", "pinv (damped pseudoinverse + clip, thesis "
                                      "eq. 3.13) or qp (saturated QP)")
    solver: str = F("daqp", "QP back-end of the qp method (a qpsolvers name)", min_length=1)
    damping: float = F(0.05, "lambda of the damped pseudoinverse [-]; 0: the Moore-Penrose "
                       "pseudoinverse", ge=0.0)
    weights: tuple[PositiveFloat, PositiveFloat, PositiveFloat, PositiveFloat, PositiveFloat,
                   PositiveFloat] = F((1.0,) * 6, "wrench weights W, [surge .. yaw] [-]")
    rate_limit: float | None = F(None, "largest thrust change per allocation [N]; None: "
                                 "no limit", gt=0.0)
    min_singular_value: float = F(0.0, "qp: drop demand along directions of T(q) weaker "
                                  "than this; 0: exact [N/N, m]", ge=0.0)
    u_min: float | tuple[float, ...] | None = F(
        None, "lower thrust limit(s) [N]; None: the robot's (or -u_max when u_max is set)")
    u_max: float | tuple[float, ...] | None = F(
        None, "upper thrust limit(s) [N]; None: the robot's ctrlrange/forcerange")

    @model_validator(mode="after")
    def _limits(self):
        lo, hi = self.u_min, self.u_max
        for what, limit in (("u_min", lo), ("u_max", hi)):
            if limit == ():
                raise ValueError(f"{what}: give one limit, or one per thruster, not none")
        if isinstance(hi, float) and hi <= 0.0:
            raise ValueError(f"u_max: one limit for every thruster must be > 0, got {hi}")
        if isinstance(hi, tuple) and any(v < 0.0 for v in hi):
            raise ValueError(f"u_max: every thruster's upper limit must be >= 0, got {hi}")
        if lo is None and isinstance(hi, tuple) and 0.0 in hi:
            raise ValueError(f"u_max: an upper limit of 0 needs a negative u_min (unset, "
                             f"u_min = -u_max leaves that thruster no force), got {hi}")
        if lo is not None and np.any(np.asarray(lo) > 0.0):
            raise ValueError(f"u_min: every lower limit must be <= 0, got {lo}")
        if isinstance(lo, tuple) and isinstance(hi, tuple) and len(lo) != len(hi):
            raise ValueError(f"u_min has {len(lo)} limits but u_max has {len(hi)}")
        if lo is not None and hi is not None and np.any(np.asarray(lo) >= np.asarray(hi)):
            raise ValueError(f"u_min must be below u_max for every thruster, got {lo} "
                             f"and {hi}")
        return self


@dataclass(frozen=True)
class AllocationResult:
    """One allocation: thrust u [N], wrench error ||T u - tau_c||, saturation, time [s]."""

    u: np.ndarray
    error: float  # ||T u - tau_c|| (unweighted) [N, N m]
    saturated: bool  # some u_j at its lower or upper limit (within SATURATION_TOL)
    time: float  # wall time of the allocation [s]
    used_qp: bool  # False when the fast path (exact pseudoinverse in bounds) sufficed
    fallback: str | None = None  # "SOLVER: REASON" when a QP failure fell back to pinv + clip
    saturated_thrusters: np.ndarray | None = None  # (m,) bool: which u_j are at a limit


class ThrustAllocator:
    """Allocate a base wrench to the thrusters (thesis eq. 3.13, and a saturated QP).

    ``u_max`` and ``u_min`` [N] are one number or one per thruster (``u_min`` defaults to
    -``u_max``); ``damping`` is lambda of eq. 3.13 (pinv only); ``weights`` the diagonal
    of W (6,); ``rate_limit`` [N per call] bounds |u - u_prev| (None: no limit). The
    effort term eps ||u||^2 of the single-QP form is replaced by stage 2 of the cascade
    (an exact lexicographic order instead of a small weight). Every argument is checked
    by :class:`AllocationParams` (AllocationError naming it).
    """

    def __init__(self, method: str = "pinv", u_max: Limit = 40.0, u_min: Limit = None,
                 solver: str = "daqp", damping: float = 0.05, weights=None,
                 rate_limit: float | None = None, min_singular_value: float = 0.0):
        params = AllocationParams(
            method=method, solver=solver, damping=damping,
            weights=(1.0,) * 6 if weights is None else weights, rate_limit=rate_limit,
            min_singular_value=min_singular_value, u_min=u_min, u_max=u_max)
        if params.u_max is None:
            raise AllocationError("ThrustAllocator: u_max is None: give limits, or build it "
                                  "with ThrustAllocator.from_params(params, robot)")
        if params.method == "qp":
            check_solver(params.solver)
        self.params = params
        self.method, self.solver = params.method, params.solver
        self.damping, self.rate_limit = params.damping, params.rate_limit
        self.min_singular_value = params.min_singular_value
        self.weights = np.array(params.weights)
        self.u_max = np.array(params.u_max, dtype=float)  # () or (m,) [N]
        self.u_min = -self.u_max if params.u_min is None else np.array(params.u_min, dtype=float)
        self.u_prev: np.ndarray | None = None
        self.failed: dict[int, float] = {}  # failed thruster (0-based) -> its force [N]
        self._box: tuple[np.ndarray, np.ndarray] | None = None
        self._saturation: tuple[np.ndarray, np.ndarray] | None = None  # limits -/+ tolerance
        self._factors: Factors | None = None  # of the last T seen (compared by value)
        self._fallback: str | None = None
        self.fallbacks: Counter = Counter()  # "SOLVER: REASON" -> allocations degraded
        self._counts = [0, 0, 0]  # allocations, of them with a QP, of them saturated

    @classmethod
    def from_params(cls, params: AllocationParams, robot) -> ThrustAllocator:
        """The allocator of ``params`` for ``robot``: None limits are the robot's
        (``robot.thrust_limits``; u_min None with u_max set: -u_max, within the robot's
        lower limits). Limits outside the robot's raise AllocationError."""
        if not isinstance(params, AllocationParams):
            raise AllocationError(f"ThrustAllocator.from_params: params must be an "
                                  f"AllocationParams, got {type(params).__name__}")
        if not isinstance(robot, Robot):
            raise AllocationError(f"ThrustAllocator.from_params: robot must be a usm_qp.Robot, "
                                  f"got {type(robot).__name__}")
        lower, upper = robot.thrust_limits
        m = len(upper)
        u_max = upper if params.u_max is None else _per_thruster(params.u_max, m, "u_max")
        if params.u_min is not None:
            u_min = _per_thruster(params.u_min, m, "u_min")
        else:
            u_min = lower if params.u_max is None else np.maximum(-u_max, lower)
        for what, ok, limits in (("u_max", u_max <= upper, upper), ("u_min", u_min >= lower,
                                                                     lower)):
            if not ok.all():
                j = int(np.flatnonzero(~ok)[0])
                raise AllocationError(f"allocation: {what} of thruster {j + 1} "
                                      f"({robot.thruster_names[j]}) lies outside the robot's "
                                      f"limit {limits[j]:g} N")
        return cls(params.method, tuple(u_max), tuple(u_min), params.solver, params.damping,
                   params.weights, params.rate_limit, params.min_singular_value)

    def fail_thruster(self, index: int, mode: str = "zero", u_stuck: float = 0.0) -> None:
        """Remove thruster ``index`` (0-based) from the allocation from now on.

        ``mode`` "zero": it gives no force; "stuck": it keeps giving ``u_stuck`` [N],
        which is subtracted from every demand (the fault is assumed detected at once).
        """
        mode = as_choice(mode, "fail_thruster: mode", FAILURE_MODES, error=AllocationError)
        if not isinstance(index, int | np.integer) or isinstance(index, bool) or index < 0:
            raise AllocationError(f"fail_thruster: need an index >= 0 (0-based), got "
                                  f"{index!r}")
        u_stuck = as_float(u_stuck, "fail_thruster: u_stuck [N]", error=AllocationError)
        self.failed[int(index)] = u_stuck if mode == "stuck" else 0.0

    def repair(self) -> None:
        """Every thruster healthy again."""
        self.failed.clear()

    def reset(self) -> None:
        """Forget the previous thrust (the rate limit's reference)."""
        self.u_prev = None

    def limits(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) thrust limits [N] for m thrusters (read-only arrays)."""
        return self._box_for(as_int(m, "ThrustAllocator.limits: m (thrusters)", ge=1,
                                    error=AllocationError))

    def _box_for(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`limits` for a trusted m (the T(q) of an allocation)."""
        if self._box is None or len(self._box[0]) != m:
            for what, limit in (("u_max", self.u_max), ("u_min", self.u_min)):
                if limit.ndim and len(limit) != m:
                    raise AllocationError(f"ThrustAllocator: {what} has {len(limit)} limits "
                                          f"but T(q) has {m} thrusters")
            box = tuple(np.broadcast_to(limit, (m,)).astype(float)
                        for limit in (self.u_min, self.u_max))
            for b in box:
                b.setflags(write=False)
            self._box = box
            self._saturation = (box[0] + SATURATION_TOL, box[1] - SATURATION_TOL)
        return self._box

    def _bounds(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        lb, ub = self._box_for(m)
        if self.rate_limit is not None and self.u_prev is not None:
            lb = np.maximum(lb, self.u_prev - self.rate_limit)
            ub = np.minimum(ub, self.u_prev + self.rate_limit)
        return lb, ub

    def _factorised(self, T: np.ndarray) -> Factors:
        """The factorisations of T, kept while an equal T comes back (compared by value)."""
        f = self._factors
        if f is None or not f.of(T):
            f = self._factors = Factors(T)
        return f

    def pinv(self, T: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Damped pseudoinverse T^T (T T^T + lambda^2 I)^-1 tau, unclipped (eq. 3.13); at
        lambda 0 the Moore-Penrose T^+ tau, for any rank of T."""
        return self._factorised(T).inverse(self.damping) @ tau

    def _qp(self, T: np.ndarray, tau: np.ndarray, lb, ub) -> tuple[np.ndarray, bool]:
        try:
            return saturated_allocation(self._factorised(T), tau, lb, ub, self.weights,
                                        self.solver)
        except QPSolveError as e:  # degrade to the thesis' pinv + clip (eq. 3.13)
            self._fallback = f"{self.solver}: {e.reason}"
            return np.clip(self.pinv(T, tau), lb, ub), True

    def _authority(self, T: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """tau without its components along directions of T weaker than min_singular_value."""
        if self.min_singular_value == 0.0:
            return tau
        U, s, _ = self._factorised(T).svd()
        s = np.concatenate((s, np.zeros(U.shape[1] - len(s))))
        weak = U[:, s < self.min_singular_value]
        return tau - weak @ (weak.T @ tau)

    def _allocate(self, T: np.ndarray, tau: np.ndarray, lb, ub) -> tuple[np.ndarray, bool]:
        # compiled fast paths first (allocation_kernel: pinv + clip; the QP's step (a))
        if not (T.flags.c_contiguous and T.flags.writeable):
            T = np.array(T)  # one layout for the kernels (a column selection is not C)
        u = np.empty(T.shape[1])
        if self.method == "pinv":
            if damped_allocation(T, tau, self.damping, lb, ub, u):
                return u, False  # else T T^T + lambda^2 I is singular to round-off: SVD
            return np.clip(self.pinv(T, tau), lb, ub), False
        if exact_allocation_in_bounds(T, tau, self.min_singular_value, lb, ub, u):
            return u, False
        return self._qp(T, self._authority(T, tau), lb, ub)

    def _allocate_failed(self, T: np.ndarray, tau: np.ndarray, lb, ub):
        """Allocate on the healthy columns, the stuck thrusters' wrench subtracted."""
        m = T.shape[1]
        if max(self.failed) >= m:
            raise AllocationError(f"failed thruster {max(self.failed) + 1} of a T with {m} "
                                  "columns")
        failed = np.zeros(m, dtype=bool)
        failed[list(self.failed)] = True
        u = np.zeros(m)
        u[failed] = [self.failed[j] for j in np.flatnonzero(failed)]
        healthy = ~failed
        if healthy.any():
            u[healthy], used_qp = self._allocate(T[:, healthy], tau - T[:, failed] @ u[failed],
                                                 lb[healthy], ub[healthy])
        return u, bool(healthy.any() and used_qp)

    def allocate(self, T: np.ndarray, tau: np.ndarray) -> AllocationResult:
        """Thruster forces for the commanded base wrench tau (6,) on T(q) (6 x m).

        StateError for a T or tau of the wrong shape or with NaN/inf.
        """
        start = time.perf_counter()
        T, tau = _checked_demand(T, tau)
        lb, ub = self._bounds(T.shape[1])
        self._fallback = None
        if self.failed:
            u, used_qp = self._allocate_failed(T, tau, lb, ub)
        else:
            u, used_qp = self._allocate(T, tau, lb, ub)
        if self._fallback is not None:
            self.fallbacks[self._fallback] += 1
        elapsed = time.perf_counter() - start
        self.u_prev = u
        near_lower, near_upper = self._saturation
        at_limit = (u <= near_lower) | (u >= near_upper)
        saturated = bool(at_limit.any())
        counts = self._counts
        counts[0] += 1
        counts[1] += used_qp
        counts[2] += saturated
        residual = T @ u - tau
        error = math.sqrt(residual @ residual)  # ||T u - tau||, without norm's overhead
        return AllocationResult(u, error, saturated, elapsed, used_qp, self._fallback,
                                at_limit)

    def diagnostics(self) -> dict:
        """What a run's metrics report about the allocation (JSON-ready): counts of
        allocations, of those that needed a QP and of saturated ones, and the QP failures
        that fell back to pinv + clip, per "solver: reason"."""
        return {"method": self.method, "solver": self.solver,
                "allocations": self._counts[0], "qp_allocations": self._counts[1],
                "saturated_allocations": self._counts[2],
                "fallback_count": int(sum(self.fallbacks.values())),
                "fallbacks": dict(sorted(self.fallbacks.items()))}


def _per_thruster(limit: float | tuple[float, ...], m: int, what: str) -> np.ndarray:
    """A limit as m numbers; AllocationError when a tuple has another length."""
    a = np.array(limit, dtype=float)
    if a.ndim and len(a) != m:
        raise AllocationError(f"allocation: {what} has {len(a)} limits but the robot has "
                              f"{m} thrusters")
    return np.broadcast_to(a, (m,)).copy()


def _checked_demand(T, tau) -> tuple[np.ndarray, np.ndarray]:
    """T (6, m) and tau (6,) as float arrays; StateError for shapes or NaN/inf."""
    if type(T) is np.ndarray and type(tau) is np.ndarray and T.dtype == np.float64 \
            and tau.dtype == np.float64 and T.ndim == 2 and T.shape[0] == 6 \
            and T.shape[1] >= 1 and tau.shape == (6,) \
            and math.isfinite(float(T.sum()) + float(tau.sum())):
        return T, tau  # a controller's own T(q) and tau_c: no conversion
    try:
        T, tau = np.asarray(T), np.asarray(tau)
    except ValueError as e:  # ragged nests
        raise StateError(f"allocation needs numeric T and tau ({e})") from None
    if T.dtype.kind not in "fiu" or tau.dtype.kind not in "fiu":
        raise StateError(f"allocation needs real numeric T and tau, got {T.dtype} and "
                         f"{tau.dtype} values")
    T, tau = T.astype(float, copy=False), tau.astype(float, copy=False)
    if T.ndim != 2 or T.shape[0] != 6 or T.shape[1] < 1 or tau.shape != (6,):
        raise StateError(f"allocation needs T of shape (6, m) and tau (6,), got "
                         f"{T.shape} and {tau.shape}")
    if not math.isfinite(float(T.sum()) + float(tau.sum())):  # NaN/inf anywhere
        raise StateError("allocation: T or tau contains NaN or inf")
    return T, tau
