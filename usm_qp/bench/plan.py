"""The bench's plan: which scenario x resolution x allocation x back-end runs can differ.

The naive cross product is 3 resolutions x 2 allocations x every installed back-end per
scenario. Many of those runs are the same computation, and the planner leaves them out,
reading what each scenario uses from the controller it builds (for each resolution),
never from its file name:

* **open loop** (a controller without an allocator: ``[control] mode = "none"`` or
  ``"open_loop"``): nothing varies, so a single run;
* **no task stack** (a controller without a ``stack``: station keeping, path following
  with the configuration controller off): the resolution is never called, so the
  resolution axis collapses to one;
* **no QP on either side**: the damped-pseudoinverse allocation (``pinv``) uses no QP
  back-end, and neither does a resolution that never reaches one on this stack: SRMTP
  (closed form, thesis eq. 3.5) and the HQP on a stack of equality tasks only (solved in
  closed form, see :mod:`usm_qp.resolutions.hqp`). Such a run is made once, back-end
  ``-``. The weighted QP always solves a QP.
* **the allocation's QP is the run's only QP** (the QP allocation with such a resolution,
  or with no task stack): it is made with one back-end (:data:`ALLOCATION_BACKEND`). The
  allocation QP's answer is unique (:mod:`usm_qp.control.saturated_qp`: stage 1's least
  wrench error fixes the wrench T u, its objective being strictly convex in T u; stage
  2's least effort under that wrench is strictly convex in u), so every back-end returns
  it to its tolerance and the run is the same to that tolerance; what the back-end
  changes is the allocation's time, and that is in the rows where the same back-end
  also serves the resolution (the HQP's and the weighted QP's QP-allocation rows, column
  ``allocation`` of the controller's split) and in ``benchmarks/allocation.py``.

* **the weighted QP of a stack of equality tasks only, with the pinv allocation**: one
  back-end (:data:`ALLOCATION_BACKEND`). Without inequality rows that QP is an
  unconstrained least-squares problem, positive definite (its damping term), so every
  back-end returns its one optimum to its tolerance; the back-end's time on it is in the
  weighted QP's rows with the QP allocation, which keep every back-end.

Every other combination is kept: a back-end that the resolution calls can change its
result (the resolutions' QPs are regularised by as little as 1e-12, so back-ends differ
within their tolerances along nearly free directions, and each fails in its own way) and
its timing. ``--quick`` shortens the runs (:data:`QUICK`) and keeps every
back-end for the HQP but only daqp (or the first one) for SRMTP's allocation and the
weighted QP. :func:`plan_markdown` writes the plan as a table (docs/benchmarks.md).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass

from usm_qp.bench.bundle import bundle_scenario
from usm_qp.bench.jobs import BenchJob
from usm_qp.checks import as_bool, as_int, as_optional_float
from usm_qp.errors import ConfigError, ParameterError
from usm_qp.kinematics import Robot
from usm_qp.scenarios import Scenario, load_scenario
from usm_qp.scenarios.catalog import find_scenario, shipped_scenarios
from usm_qp.scenarios.config import ALLOCATIONS, RESOLUTIONS
from usm_qp.scenarios.runner import build_controller, initial_configuration, load_robot
from usm_qp.solvers import available_solvers, get_backend
from usm_qp.tasks.base import TaskKind

# scenario name -> simulated duration [s] for --quick (None: the file's own)
QUICK = {"ca_single_tb": 30.0, "pf_waypoints_cc_on": 60.0, "station_keeping": 20.0}
# the back-end of a run whose only QP is the allocation's (module docstring)
ALLOCATION_BACKEND = "daqp"
# what the plan leaves out, and why (printed under the plan's table)
LEFT_OUT = (
    "open loop (no allocator): nothing varies, one run",
    "no task stack: the resolution is never called, so no resolution axis",
    "a resolution that reaches no QP (SRMTP, thesis eq. 3.5; the HQP on equality tasks "
    "only, closed form) with the pinv allocation: no back-end, one run",
    f"the allocation's QP as the run's only QP: one back-end ({ALLOCATION_BACKEND}); its "
    "answer is unique (least effort among the least wrench errors), so back-ends agree to "
    "their tolerance, and its time per back-end is in the HQP and weighted-QP rows",
    "the weighted QP of a stack of equality tasks only with the pinv allocation: one "
    f"back-end ({ALLOCATION_BACKEND}); that QP has no constraint and one optimum, so "
    "back-ends agree to their tolerance, and its time per back-end is in the weighted QP's "
    "QP-allocation rows",
)


@dataclass(frozen=True)
class ScenarioUse:
    """What a scenario's controller uses: an allocation, a task stack, and the
    resolutions that reach a QP back-end on that stack."""

    allocates: bool
    has_stack: bool
    qp_resolutions: tuple[str, ...]

    @property
    def inequalities(self) -> bool:
        """Whether the stack has inequality (or set) rows: the HQP reaches a QP only then."""
        return "hqp" in self.qp_resolutions

    @property
    def kind(self) -> str:
        """A short description for the plan table."""
        if not self.allocates:
            return "open loop"
        if not self.has_stack:
            return "allocation only"
        return "task stack with inequalities" if self.inequalities \
            else "task stack, equality tasks only"


def _build(scenario: Scenario, resolution: str, robot: Robot):
    variant = load_scenario(scenario.source, resolution=resolution)
    with warnings.catch_warnings():  # the run itself reports them, not its plan
        warnings.simplefilter("ignore")
        return build_controller(robot, variant, initial_configuration(robot, variant))


def _reaches_qp(resolution: str, stack) -> bool:
    """Whether ``resolution`` hands ``stack`` to a QP back-end: SRMTP never, the
    weighted QP always, the HQP when a task has inequality or set rows (equality-only
    stacks it solves in closed form). A stack it cannot inspect counts as reaching one."""
    if resolution == "srmtp":
        return False
    if resolution == "hqp" and hasattr(stack, "levels"):
        return any(task.kind is not TaskKind.EQUALITY for level in stack.levels
                   for task in level)
    return True


def scenario_use(scenario: Scenario) -> ScenarioUse:
    """What ``scenario`` uses, read from the controller it builds (for each resolution):
    its allocator (None: open loop) and its task stack (``stack``: path following with
    the configuration controller, collision avoidance; none: station keeping, path
    following without the configuration controller)."""
    if not isinstance(scenario, Scenario) or not scenario.source:
        raise ConfigError(f"scenario_use: scenario must be a Scenario read from a file "
                          f"(load_scenario(path)), got {scenario!r:.80}")
    robot = load_robot(scenario)
    controllers = {r: _build(scenario, r, robot) for r in RESOLUTIONS}
    first = controllers[RESOLUTIONS[0]]
    if first.allocator is None:
        return ScenarioUse(False, False, ())
    stacks = {r: getattr(c, "stack", None) for r, c in controllers.items()}
    if all(stack is None for stack in stacks.values()):
        return ScenarioUse(True, False, ())
    return ScenarioUse(True, True, tuple(r for r in RESOLUTIONS if _reaches_qp(r, stacks[r])))


def _combinations(use: ScenarioUse, backends: list[str], quick: bool):
    """(resolution, allocation, back-end) triples of one scenario (module docstring)."""
    if not use.allocates:
        return [("-", "-", "-")]
    first = [b for b in backends if b == ALLOCATION_BACKEND] or backends[:1]
    if not use.has_stack:
        return [("-", "pinv", "-"), *(("-", "qp", b) for b in first)]
    triples = []
    for resolution in RESOLUTIONS:
        reaches = resolution in use.qp_resolutions
        names = backends if reaches and (resolution == "hqp" or not quick) else first
        # pinv: no back-end at all, or (an unconstrained QP: every back-end gives its one
        # optimum) one back-end, or every back-end where the QP has inequality rows
        pinv = ["-"] if not reaches else first if not use.inequalities else names
        triples += [(resolution, "pinv", b) for b in pinv]
        triples += [(resolution, "qp", b) for b in names]
    return triples


@dataclass(frozen=True)
class PlannedScenario:
    """One scenario of a plan: its name, what it uses, and its jobs."""

    name: str
    use: ScenarioUse
    jobs: tuple[BenchJob, ...]


def _names(value, what: str) -> list[str]:
    """A list of names from one name or an iterable of them (ParameterError otherwise)."""
    if value is None:
        return []
    if isinstance(value, str):
        return [value]
    try:
        names = list(value)
    except TypeError:
        raise ParameterError(f"{what} must be a name or a list of names, got {value!r}") from None
    if not all(isinstance(n, str) for n in names):
        raise ParameterError(f"{what} must be names (strings), got {names!r}")
    return names


def plan_scenario(name_or_path, quick: bool = False, backends: Iterable[str] | None = None,
                  duration_s: float | None = None) -> PlannedScenario:
    """The jobs of one scenario (a shipped name or a file): every combination that can
    differ, each carrying the scenario's files; ``duration_s`` [s] caps the runs."""
    quick = as_bool(quick, "bench: quick")
    duration_s = as_optional_float(duration_s, "bench: duration_s", gt=0.0)
    backends = _names(backends, "bench: backends")
    for name in backends:
        get_backend(name)  # SolverNotFound, listing the installed ones
    scenario = load_scenario(find_scenario(name_or_path))
    backends = backends or available_solvers()
    if quick and duration_s is None:
        duration_s = QUICK.get(scenario.name)
    use = scenario_use(scenario)
    bundle = bundle_scenario(scenario)
    simulated = duration_s or scenario.duration_s
    jobs = tuple(BenchJob(scenario.name, r, a, b, bundle, duration_s, simulated_s=simulated)
                 for r, a, b in _combinations(use, backends, quick))
    return PlannedScenario(scenario.name, use, jobs)


def _check_filters(resolutions: list[str], allocations: list[str]) -> None:
    for values, valid, flag in ((resolutions, RESOLUTIONS, "resolution"),
                                (allocations, ALLOCATIONS, "allocation")):
        bad = [v for v in values if v not in valid]
        if bad:
            raise ParameterError(f"bench: {flag} {bad[0]!r} is not one of {', '.join(valid)}")


def plan_scenarios(quick: bool = False, scenarios: Iterable[str] | None = None,
                   backends: Iterable[str] | None = None,
                   resolutions: Iterable[str] | None = None,
                   allocations: Iterable[str] | None = None,
                   duration_s: float | None = None) -> list[PlannedScenario]:
    """The plan per scenario (every shipped scenario, or the ``--quick`` set, unless
    ``scenarios`` names some), filtered by back-end, resolution and allocation;
    ``duration_s`` [s] caps every run's simulated time."""
    resolutions = _names(resolutions, "bench: resolutions")
    allocations = _names(allocations, "bench: allocations")
    _check_filters(resolutions, allocations)
    names = _names(scenarios, "bench: scenarios") or (
        list(QUICK) if quick else [s.name for s in shipped_scenarios()])
    planned = [plan_scenario(n, quick, backends, duration_s) for n in names]
    keep = {"resolution": set(resolutions), "allocation": set(allocations)}
    for attr, values in keep.items():
        if values:
            planned = [PlannedScenario(p.name, p.use, tuple(
                j for j in p.jobs if getattr(j, attr) in values | {"-"})) for p in planned]
    if not any(p.jobs for p in planned):
        raise ParameterError("bench: the filters leave no run")
    return planned


def plan(quick: bool = False, scenarios: Iterable[str] | None = None,
         backends: Iterable[str] | None = None, resolutions: Iterable[str] | None = None,
         allocations: Iterable[str] | None = None,
         duration_s: float | None = None) -> list[BenchJob]:
    """Every job of :func:`plan_scenarios`, scenario by scenario."""
    return [j for p in plan_scenarios(quick, scenarios, backends, resolutions, allocations,
                                      duration_s) for j in p.jobs]


def plan_markdown(planned: list[PlannedScenario], n_backends: int) -> str:
    """The plan as a table: runs kept per scenario out of the naive cross product."""
    if not isinstance(planned, list | tuple) or not all(isinstance(p, PlannedScenario)
                                                         for p in planned):
        raise ParameterError(f"plan_markdown: planned must be a list of PlannedScenario "
                             f"(plan_scenarios()), got {planned!r:.80}")
    n_backends = as_int(n_backends, "plan_markdown: n_backends", ge=1)
    naive = len(RESOLUTIONS) * len(ALLOCATIONS) * n_backends
    lines = ["| scenario | controller | QP reached by | runs | of the cross product |",
             "|---|---|---|---:|---:|"]
    for p in planned:
        reached = ", ".join(p.use.qp_resolutions) or "-"
        lines.append(f"| {p.name} | {p.use.kind} | {reached} | {len(p.jobs)} | {naive} |")
    total = sum(len(p.jobs) for p in planned)
    lines.append(f"| **total** | | | **{total}** | {naive * len(planned)} |")
    return ("\n".join(lines) + "\n\nLeft out of the cross product:\n\n"
            + "\n".join(f"- {why}" for why in LEFT_OUT) + "\n")
