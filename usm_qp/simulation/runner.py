"""The closed loop: a controller at the control rate driving the simulator (thesis fig. 3.1).

:func:`run` ticks ``controller(q, zeta, t, dt)`` every ``control_dt`` and advances the
:class:`~usm_qp.simulation.simulator.Simulator` by that period (several physics steps),
logging a time series into arrays allocated once for the whole run; the controller
reads its (q, zeta) from the log's own rows, where the simulator writes the state after
each step (:meth:`Simulator.observe`, one compiled call that also tells whether it is
finite). Joint references are the controller's ``joint_ref``, or its
``joint_rate`` (qdot_r) integrated tick by tick and clipped to the joint limits. A
non-finite state or a MuJoCo bad-acceleration warning stops the run with
:class:`DivergenceError`, which says when and why. Scheduled thruster faults
(:mod:`usm_qp.simulation.faults`) are applied at the start of the tick they fall in.

**The on-tick hook.** ``run(..., on_tick=f)`` calls ``f(tick)`` after every tick's step
with a :class:`Tick` (the tick's index and time, the live simulator, the controller's
output); this is how the live viewer, the video writer and the progress bar watch a run
(``usm_qp.reports``). A callback returning True ends the run cleanly at that tick: the
log holds the ticks so far and :attr:`RunLog.stopped_by` names the callback. A callback
with a ``finish()`` method has it called once the loop has ended (a video finishes its
file and frees its renderer there, before the run's metrics are computed). The time
spent in callbacks is measured (:attr:`RunLog.callback_s`) and left out of
:attr:`RunLog.wall_s`, so the real-time factor and the controller timings never count a
viewer or a video. Without callbacks the loop does nothing extra.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from operator import itemgetter

import mujoco
import numpy as np

from usm_qp.checks import as_float, clip_into
from usm_qp.control.allocation import SATURATION_TOL
from usm_qp.control.controllers import TIMING_PARTS, ControlOutput
from usm_qp.errors import DivergenceError, SimulationError
from usm_qp.jit import compile_notice, frozen_heap
from usm_qp.simulation.faults import FaultSchedule, ThrusterFault
from usm_qp.simulation.simulator import Simulator

STOPPED_BY_CONTROLLER = "controller"  # RunLog.stopped_by when the controller was done
_timing_parts = itemgetter(*TIMING_PARTS)  # ControlOutput.timing as a TIMING_PARTS row


@dataclass(frozen=True)
class Tick:
    """One control tick as an on-tick callback sees it, right after the tick's step.

    ``sim`` is live (its MuJoCo ``model`` / ``data`` hold the state at time ``t``): read
    it, never step or modify it. ``output`` is what the controller commanded for the
    step that just ended (thesis fig. 3.1: thrust u and joint references). A replay of
    a results folder (:mod:`usm_qp.reports.replay`) hands the same callbacks ticks whose
    ``sim`` has only ``model`` and ``data`` (the logged state), and no ``output`` or
    ``controller`` (None): a callback that reads only ``index``, ``t`` and
    ``sim.model`` / ``sim.data`` serves both.
    """

    index: int  # tick number, 0 for the first
    t: float  # simulated time after this tick's step [s]
    sim: Simulator
    output: ControlOutput
    controller: object


OnTick = Callable[[Tick], bool | None]


@dataclass
class RunLog:
    """Time series of a run, one row per control tick (SI units, Pinocchio conventions).

    Row k holds the state at the start of tick k (time ``t[k]``) and what was commanded
    from it. ``stopped_by`` is None when the run covered its whole duration, else what
    ended it early: ``"controller"`` (goal or path end reached) or the name of the
    on-tick callback that returned True. ``callback_s`` [s] is the time spent in on-tick
    callbacks, not part of ``wall_s``.
    """

    t: np.ndarray  # (k,) [s]
    q: np.ndarray  # (k, nq) configuration, quaternion x y z w
    zeta: np.ndarray  # (k, nv) [v_b^b; w_b^b; qdot]
    V_r: np.ndarray  # (k, 6) base velocity reference (NaN without one)
    tau_c: np.ndarray  # (k, 6) commanded wrench (NaN without one)
    thrust_cmd: np.ndarray  # (k, m) [N]
    thrust: np.ndarray  # (k, m) actual (lagged, clipped) thrust [N]
    wrench_error: np.ndarray  # (k,) ||T u - tau_c|| (NaN without allocation)
    saturated: np.ndarray  # (k,) bool
    timing: np.ndarray  # (k, 4) seconds per part, TIMING_PARTS order
    contacts: np.ndarray  # (k,) MuJoCo contacts at the end of the tick (robot-obstacle)
    wall_s: float  # wall time of the loop without the on-tick callbacks [s]
    thrust_lower: np.ndarray  # (m,) lower thrust limit per thruster [N]
    thrust_upper: np.ndarray  # (m,) upper thrust limit per thruster [N]
    stopped_by: str | None = None  # None: the whole duration ran
    callback_s: float = 0.0  # time spent in on-tick callbacks [s]

    def arrays(self) -> dict[str, np.ndarray]:
        """Every numeric series as a named array (for NPZ/CSV); ``stopped_by`` is text
        and not among them."""
        return {k: np.asarray(v) for k, v in vars(self).items() if k != "stopped_by"}


def callback_name(callback: OnTick) -> str:
    """How :attr:`RunLog.stopped_by` names a callback: its ``name`` attribute, else its
    qualified name, else its class's."""
    name = getattr(callback, "name", None)
    if isinstance(name, str) and name:
        return name
    return getattr(callback, "__qualname__", type(callback).__name__)


def tick_callbacks(on_tick: OnTick | Sequence[OnTick], what: str = "run") -> tuple[OnTick, ...]:
    """``on_tick`` (a callable or a sequence of callables) as a tuple of callables; a
    SimulationError naming ``what`` otherwise."""
    callbacks = (on_tick,) if callable(on_tick) else on_tick
    if isinstance(callbacks, str | bytes) or not isinstance(callbacks, Sequence):
        raise SimulationError(f"{what}: on_tick must be a callable or a sequence of "
                              f"callables, got {type(on_tick).__name__}")
    for i, f in enumerate(callbacks):
        if not callable(f):
            raise SimulationError(f"{what}: on_tick[{i}] is not callable ({type(f).__name__})")
    return tuple(callbacks)


class _Series:
    """The run's per-tick arrays, preallocated for ``n`` ticks and filled row by row.

    ``q`` and ``zeta`` have one row more: the simulator writes the state after tick k
    straight into row k + 1 (:meth:`Simulator.observe`), which is the state the next tick
    starts from and the one it logs; the controller gets those rows themselves.
    """

    def __init__(self, sim: Simulator, n: int):
        m, nq, nv = sim.n_thrusters, sim.robot.nq, sim.robot.nv
        self.q, self.zeta = np.full((n + 1, nq), np.nan), np.full((n + 1, nv), np.nan)
        self.V_r, self.tau_c = np.full((n, 6), np.nan), np.full((n, 6), np.nan)
        self.thrust_cmd, self.thrust = np.full((n, m), np.nan), np.full((n, m), np.nan)
        self.timing = np.full((n, len(TIMING_PARTS)), np.nan)
        self.t, self.wrench_error = np.zeros(n), np.full(n, np.nan)
        self.saturated, self.allocated = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        self.contacts = np.zeros(n, dtype=int)

    def record(self, k: int, t: float, out: ControlOutput, sim: Simulator) -> None:
        """Row k: the tick's time and commands, and the simulator's thrust and contacts at
        its end (q and zeta are in their rows already)."""
        self.t[k] = t
        self.V_r[k], self.tau_c[k] = out.V_r, out.tau_c
        self.thrust_cmd[k], self.thrust[k] = out.thrust, sim.thrust
        self.timing[k] = _timing_parts(out.timing)
        self.contacts[k] = sim.data.ncon
        alloc = out.allocation
        if alloc is not None:
            self.wrench_error[k], self.saturated[k], self.allocated[k] = (
                alloc.error, alloc.saturated, True)

    def log(self, n: int, sim: Simulator, **fields) -> RunLog:
        """The first ``n`` rows as a RunLog; a tick without allocation is saturated when a
        thrust sits at its limit (within SATURATION_TOL), all such ticks at once."""
        lower, upper = sim.thrust_lower + SATURATION_TOL, sim.thrust_upper - SATURATION_TOL
        own = ~self.allocated[:n]
        thrust = self.thrust[:n][own]
        self.saturated[:n][own] = ((thrust <= lower) | (thrust >= upper)).any(axis=1)
        series = {k: getattr(self, k)[:n] for k in (
            "t", "q", "zeta", "V_r", "tau_c", "thrust_cmd", "thrust", "wrench_error",
            "saturated", "timing", "contacts")}
        return RunLog(**series, thrust_lower=sim.thrust_lower.copy(),
                      thrust_upper=sim.thrust_upper.copy(), **fields)


def _finish(callbacks: tuple[OnTick, ...]) -> None:
    """Call the ``finish()`` of the callbacks that have one (e.g. a video encoder, done
    and its renderer freed before the run's metrics need memory)."""
    for f in callbacks:
        finish = getattr(f, "finish", None)
        if callable(finish):
            finish()


def _warm_up(sim: Simulator, controller, control_dt: float) -> None:
    """Compile (or load) the kernels of the run before its timed loop, with a one-line
    notice while numba compiles (usm_qp.jit): the simulator's, and the controller's
    through its ``warm_up`` (a controller without one is left alone)."""
    with compile_notice():
        sim.warm_up()
        warm_up = getattr(controller, "warm_up", None)
        if callable(warm_up):
            q, zeta = sim.state()
            warm_up(q, zeta, sim.time, control_dt)


def _why_diverged(sim: Simulator) -> str:
    """What made the state bad (after a tick whose state is not finite or whose step
    MuJoCo flagged)."""
    if sim.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
        return "MuJoCo reported a non-finite or huge acceleration (mjWARN_BADQACC) and reset"
    if not np.isfinite(sim.data.qpos).all():
        return "the configuration qpos became NaN/inf"
    return "the velocity qvel became NaN/inf"


def _check_command(out, t: float) -> None:
    thrust = out.thrust  # a finite sum means every entry is finite
    if not math.isfinite(thrust.sum() if type(thrust) is np.ndarray else np.sum(thrust)):
        raise DivergenceError(f"diverged at t = {t:.3f} s: the controller commanded "
                              f"non-finite thrust (tau_c = {out.tau_c})")


def _joint_reference(out: ControlOutput, joint_ref: np.ndarray, dt: float, lower, upper):
    """The servo references for the tick: the controller's ``joint_ref``, or its
    ``joint_rate`` integrated over ``dt`` and kept within the joint limits, else held."""
    if out.joint_rate is not None:
        ref = joint_ref + out.joint_rate * dt
        return clip_into(ref, lower, upper)
    return joint_ref if out.joint_ref is None else out.joint_ref


def _notify(callbacks: tuple[OnTick, ...], tick: Tick) -> tuple[str | None, float]:
    """Call every callback with ``tick``: the name of the first that asked to stop (or
    None) and the seconds they took."""
    began = time.perf_counter()
    stop = [f for f in callbacks if f(tick)]
    return (callback_name(stop[0]) if stop else None), time.perf_counter() - began


def _tick_count(sim, controller, duration, control_dt) -> int:
    """The number of ticks of a run, after checking its arguments (SimulationError
    naming the argument): a Simulator, a callable controller, a finite duration > 0 and
    a finite control period > 0 that fits at least once."""
    if not isinstance(sim, Simulator):
        raise SimulationError(f"run: sim must be a usm_qp.simulation.Simulator, got "
                              f"{type(sim).__name__}")
    if not callable(controller):
        raise SimulationError(f"run: controller must be callable as controller(q, zeta, t, "
                              f"dt), got {type(controller).__name__}")
    duration = as_float(duration, "run: duration [s]", error=SimulationError, gt=0.0)
    control_dt = as_float(control_dt, "run: control_dt [s]", error=SimulationError, gt=0.0)
    n = int(round(duration / control_dt))
    if n < 1:
        raise SimulationError(f"run: duration {duration:g} s is less than one control period "
                              f"(control_dt = {control_dt:g} s): there is no tick to run")
    return n


def _check_first_output(out, m: int) -> None:
    """The controller's first output (checked once, on the first tick): a ControlOutput
    whose thrust is a vector of the robot's ``m`` thrusters."""
    if not isinstance(out, ControlOutput):
        raise SimulationError(f"run: the controller must return a ControlOutput, got "
                              f"{type(out).__name__}")
    shape = np.shape(out.thrust)
    if shape != (m,):
        raise SimulationError(f"run: the controller's thrust has shape {shape}, expected "
                              f"({m},): one command per thruster of the robot")


def run(sim: Simulator, controller, duration: float, control_dt: float,
        faults: tuple[ThrusterFault, ...] = (), on_tick: OnTick | Sequence[OnTick] = ()
        ) -> RunLog:
    """Run the closed loop for ``duration`` [s] with control period ``control_dt`` [s].

    ``faults`` break thrusters when their time comes (simulator and allocator).
    ``on_tick``: a callable or a sequence of callables ``f(tick: Tick) -> bool | None``,
    all called after every tick's step; a callback's ``finish()`` method, if it has one,
    once the loop has ended. The run ends early once the controller sets a true
    ``done`` (goal or path end reached) or a callback returns True; the log holds the
    ticks up to that one and :attr:`RunLog.stopped_by` says which. The arguments are
    checked here, and the controller's first output once (a ControlOutput with one
    thrust per thruster), each a SimulationError naming what is wrong; later ticks are
    trusted.
    """
    callbacks = tick_callbacks(on_tick)
    n = _tick_count(sim, controller, duration, control_dt)
    schedule = FaultSchedule(faults)
    series = _Series(sim, n)
    _warm_up(sim, controller, control_dt)
    with frozen_heap():  # the compiler's leftovers out of the collector's sight
        start = time.perf_counter()
        ticks, stopped_by, callback_s = _ticks(sim, controller, control_dt, schedule,
                                               callbacks, series)
        wall = time.perf_counter() - start - callback_s
    _finish(callbacks)
    return series.log(ticks, sim, wall_s=wall, stopped_by=stopped_by, callback_s=callback_s)


def _ticks(sim: Simulator, controller, control_dt: float, schedule: FaultSchedule,
           callbacks: tuple[OnTick, ...], series: _Series) -> tuple[int, str | None, float]:
    """The timed loop of :func:`run` (thesis fig. 3.1): each tick, the controller on the
    logged state, one :meth:`Simulator.step`, the new state read into the next row (a
    DivergenceError when it is not finite or MuJoCo flagged the step), the row recorded
    and the callbacks told. Returns (ticks run, what stopped the run or None, seconds
    spent in callbacks)."""
    n, dt = len(series.t), control_dt
    lower, upper = sim.robot.joint_lower, sim.robot.joint_upper
    joint_ref, stopped_by, callback_s = sim.q[7:], None, 0.0
    bad_acceleration = sim.data.warning[mujoco.mjtWarning.mjWARN_BADQACC]  # a live view
    observe, record, rows_q, rows_zeta = sim.observe, series.record, series.q, series.zeta
    if not observe(rows_q[0], rows_zeta[0]):
        raise DivergenceError(f"run: the initial state is not finite: {_why_diverged(sim)}")
    for k in range(n):
        t = sim.time
        if schedule.pending:
            schedule.apply_due(sim, controller, t)
        out = controller(rows_q[k], rows_zeta[k], t, dt)
        if k == 0:  # the output's type and width, once: the loop then trusts them
            _check_first_output(out, sim.n_thrusters)
        _check_command(out, t)
        joint_ref = _joint_reference(out, joint_ref, dt, lower, upper)
        sim.step(dt, out.thrust, joint_ref)
        if not observe(rows_q[k + 1], rows_zeta[k + 1]) or bad_acceleration.number > 0:
            raise DivergenceError(f"diverged at t = {sim.time:.3f} s (tick {k} of {n}): "
                                  f"{_why_diverged(sim)}")
        record(k, t, out, sim)
        if callbacks:  # watchers (viewer, video, progress): timed apart from the loop
            stopped_by, spent = _notify(callbacks, Tick(k, sim.time, sim, out, controller))
            callback_s += spent
        if stopped_by is None and getattr(controller, "done", False):  # goal or path end
            stopped_by = STOPPED_BY_CONTROLLER
        if stopped_by is not None:
            return k + 1, stopped_by, callback_s
    return n, None, callback_s
