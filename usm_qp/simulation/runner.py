"""The closed loop: a controller at the control rate driving the simulator (thesis fig. 3.1).

:func:`run` ticks ``controller(q, zeta, t, dt)`` every ``control_dt`` and advances the
:class:`~usm_qp.simulation.simulator.Simulator` by that period (several physics steps),
logging a time series. Joint references are the controller's ``joint_ref``, or its
``joint_rate`` (qdot_r) integrated tick by tick and clipped to the joint limits. A
non-finite state or a MuJoCo bad-acceleration warning stops the run with
:class:`DivergenceError`, which says when and why. Scheduled thruster faults
(:mod:`usm_qp.simulation.faults`) are applied at the start of the tick they fall in.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

from usm_qp.control.controllers import TIMING_PARTS
from usm_qp.errors import DivergenceError
from usm_qp.simulation.faults import FaultSchedule, ThrusterFault
from usm_qp.simulation.simulator import Simulator


@dataclass
class RunLog:
    """Time series of a run, one row per control tick (SI units, Pinocchio conventions)."""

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
    wall_s: float  # wall time of the whole loop [s]
    u_max: np.ndarray  # (m,) thrust limits [N]

    def arrays(self) -> dict[str, np.ndarray]:
        """Every series as a named array (for NPZ/CSV)."""
        return {k: np.asarray(v) for k, v in vars(self).items()}


def _diverged(sim: Simulator) -> str | None:
    warnings = sim.data.warning
    if warnings[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
        return "MuJoCo reported a non-finite or huge acceleration (mjWARN_BADQACC) and reset"
    if not np.isfinite(sim.data.qpos).all():
        return "the configuration qpos became NaN/inf"
    if not np.isfinite(sim.data.qvel).all():
        return "the velocity qvel became NaN/inf"
    return None


def _check_command(out, t: float) -> None:
    if not np.isfinite(out.thrust).all():
        raise DivergenceError(f"diverged at t = {t:.3f} s: the controller commanded "
                              f"non-finite thrust (tau_c = {out.tau_c})")


def run(sim: Simulator, controller, duration: float, control_dt: float,
        faults: tuple[ThrusterFault, ...] = ()) -> RunLog:
    """Run the closed loop for ``duration`` [s] with control period ``control_dt`` [s].

    The run ends early once the controller sets a true ``done`` attribute (its goal or
    the end of its path reached); the log then holds the ticks up to that one.
    ``faults`` break thrusters when their time comes (simulator and allocator).
    """
    schedule = FaultSchedule(faults)
    n = int(round(duration / control_dt))
    m, nq, nv = sim.n_thrusters, sim.robot.nq, sim.robot.nv
    log = {k: np.full((n, w), np.nan) for k, w in (("q", nq), ("zeta", nv), ("V_r", 6),
                                                   ("tau_c", 6), ("thrust_cmd", m),
                                                   ("thrust", m), ("timing", 4))}
    t_log, err, sat = np.zeros(n), np.full(n, np.nan), np.zeros(n, dtype=bool)
    contacts = np.zeros(n, dtype=int)
    lower, upper = sim.robot.joint_lower, sim.robot.joint_upper
    joint_ref = sim.q[7:]
    start = time.perf_counter()
    for k in range(n):
        q, zeta = sim.state()
        t = sim.time
        if schedule.pending:
            schedule.apply_due(sim, controller, t)
        out = controller(q, zeta, t, control_dt)
        _check_command(out, t)
        if out.joint_rate is not None:  # integrated references, kept within the limits
            joint_ref = np.clip(joint_ref + out.joint_rate * control_dt, lower, upper)
        elif out.joint_ref is not None:
            joint_ref = out.joint_ref
        sim.step(control_dt, out.thrust, joint_ref)
        why = _diverged(sim)
        if why is not None:
            raise DivergenceError(f"diverged at t = {sim.time:.3f} s (tick {k} of {n}): {why}")
        t_log[k] = t
        contacts[k] = sim.data.ncon
        log["q"][k], log["zeta"][k] = q, zeta
        log["V_r"][k], log["tau_c"][k] = out.V_r, out.tau_c
        log["thrust_cmd"][k], log["thrust"][k] = out.thrust, sim.thrust
        log["timing"][k] = [out.timing[p] for p in TIMING_PARTS]
        alloc = out.allocation
        if alloc is None:
            sat[k] = (np.abs(sim.thrust) >= sim.u_max - 1e-6).any()
        else:
            err[k], sat[k] = alloc.error, alloc.saturated
        if getattr(controller, "done", False):  # e.g. the goal or the path's end reached
            n = k + 1
            break
    wall = time.perf_counter() - start
    log = {key: value[:n] for key, value in log.items()}
    return RunLog(t=t_log[:n], wrench_error=err[:n], saturated=sat[:n], contacts=contacts[:n],
                  wall_s=wall, u_max=sim.u_max.copy(), **log)
