"""The simulator's per-step work compiled into one call each, beside plain numpy references.

A physics step of the closed loop is MuJoCo's ``mj_step1`` / ``mj_step2`` (~7 us together)
and, between them, the step's inputs: the thruster lag and the hydrodynamic wrenches
(:mod:`usm_qp.simulation.simulator`, thesis fig. 3.1). In numpy those inputs are a few
dozen calls of ~1 us each, which would cost more than MuJoCo itself; here they are one
compiled call per step (:func:`step_inputs`), and reading the state back in Pinocchio's
conventions is one call per control tick (:func:`observe_state`). Each has a numpy
reference with the same arguments (:func:`step_inputs_reference`, which takes the
:class:`HydroModel` in place of its coefficient table, and
:func:`observe_state_reference`); tests/test_simulation_kernels.py checks them equal.
"""

from __future__ import annotations

import math

import numpy as np

from usm_qp.jit import jit
from usm_qp.kinematics.mujoco_convert import q_from_qpos, zeta_from_qvel
from usm_qp.simulation.hydrodynamics import HydroModel, cross, hydro_step


@jit
def step_inputs(cmd, alpha, thrust, ctrl, thrust_ids, cvel, xipos, xmat, com, coefficients,
                front, tail, v_prev, acc, xfrc, current, elapsed):
    """One physics step's inputs, after ``mj_step1``: the thrust lag, then the hydrodynamics.

    Each thrust ``thrust[j]`` [N] moves towards ``cmd[j]`` by the first-order-lag factor
    ``alpha`` (thrust += alpha (cmd - thrust)) and goes to its actuator,
    ``ctrl[thrust_ids[j]]``; then :func:`~usm_qp.simulation.hydrodynamics.hydro_step`
    with the remaining arguments writes the hydrodynamic wrenches into ``xfrc``. The
    arguments that change from step to step, the water velocity ``current`` (3,) [m/s]
    and the time ``elapsed`` [s] since the last call, come last.
    """
    for j in range(thrust.shape[0]):
        thrust[j] += alpha * (cmd[j] - thrust[j])
        ctrl[thrust_ids[j]] = thrust[j]
    hydro_step(cvel, xipos, xmat, com, current, elapsed, coefficients, front, tail, v_prev,
               acc, xfrc)


def step_inputs_reference(cmd, alpha, thrust, ctrl, thrust_ids, cvel, xipos, xmat, com,
                          hydro: HydroModel, v_prev, acc, xfrc, current, elapsed) -> None:
    """:func:`step_inputs` in numpy, with :meth:`HydroModel.wrench` (the readable form)
    in place of its compiled sums (``hydro`` instead of coefficients, front and tail)."""
    thrust += alpha * (cmd - thrust)
    ctrl[thrust_ids] = thrust
    hydro_step_reference(cvel, xipos, xmat, com, current, elapsed, hydro, v_prev, acc, xfrc)


def hydro_step_reference(cvel, xipos, xmat, com, current, elapsed, hydro: HydroModel, v_prev,
                         acc, xfrc) -> None:
    """:func:`~usm_qp.simulation.hydrodynamics.hydro_step` in numpy: the CM velocities
    from MuJoCo's ``cvel`` (about ``com``), their accelerations, and
    :meth:`HydroModel.wrench` into ``xfrc``."""
    w = cvel[:, :3]
    v = cvel[:, 3:] + cross(w, xipos - com)
    if elapsed > 0.0:
        acc[:] = (v - v_prev) / elapsed
    v_prev[:] = v
    force, torque = hydro.wrench(xmat, v, w, current, acc)
    xfrc[:, :3] = force
    xfrc[:, 3:] = torque


@jit
def observe_state(qpos, qvel, q, zeta) -> bool:
    """Pinocchio's q (quaternion x y z w) and zeta = [v_b^b; w_b^b; qdot] (thesis eq. 2.4)
    from MuJoCo's qpos (w x y z) and qvel (base velocity in world axes), into ``q`` and
    ``zeta``; returns whether every entry of qpos and qvel is finite.

    The base rotation is that of the normalised quaternion, v_b^b = R^T v with R the
    world-from-base rotation, with Pinocchio's (Eigen's) arithmetic in Eigen's order, so
    the result is the reference's to the bit on this machine's SSE2 build (the test
    asserts 1e-12, any order).
    """
    finite = True
    for i in range(qpos.shape[0]):
        finite = finite and math.isfinite(qpos[i])
        q[i] = qpos[i]
    for i in range(qvel.shape[0]):
        finite = finite and math.isfinite(qvel[i])
        zeta[i] = qvel[i]
    w, x, y, z = qpos[3], qpos[4], qpos[5], qpos[6]
    q[3], q[4], q[5], q[6] = x, y, z, w
    norm = math.sqrt((x * x + z * z) + (y * y + w * w))  # Eigen's (SIMD pairs) order
    if norm > 0.0:
        w, x, y, z = w / norm, x / norm, y / norm, z / norm
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    # R^T v, R = [[1 - tyy - tzz, txy - twz, txz + twy], [txy + twz, 1 - txx - tzz,
    # tyz - twx], [txz - twy, tyz + twx, 1 - txx - tyy]] (world from base)
    vx, vy, vz = qvel[0], qvel[1], qvel[2]
    zeta[0] = (1.0 - (tyy + tzz)) * vx + (txy + twz) * vy + (txz - twy) * vz
    zeta[1] = (txy - twz) * vx + (1.0 - (txx + tzz)) * vy + (tyz + twx) * vz
    zeta[2] = (txz + twy) * vx + (tyz - twx) * vy + (1.0 - (txx + tyy)) * vz
    return finite


def observe_state_reference(qpos, qvel, q, zeta) -> bool:
    """:func:`observe_state` with :mod:`usm_qp.kinematics.mujoco_convert` (Pinocchio's
    quaternion and rotation)."""
    finite = bool(np.isfinite(qpos).all() and np.isfinite(qvel).all())
    q[:] = q_from_qpos(qpos)
    zeta[:] = zeta_from_qvel(q, qvel) if finite else qvel
    return finite
