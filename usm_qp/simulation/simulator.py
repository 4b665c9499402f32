"""The MuJoCo USM with hydrodynamics, thrusters and joint servos (SPEC section 3).

**Added mass in MuJoCo.** MuJoCo never applies the added-mass acceleration term, and an
explicit force -M_A a from the previous step's acceleration is unstable whenever the added
mass exceeds the body mass (the cross-flow added mass rho pi r^2 l is up to 1.7 x a
module's mass: the one-step iteration a_k = (F - M_A a_{k-1}) / m diverges). So the
added mass goes into the MuJoCo bodies, where the integrator treats it implicitly:

* each module body's mass gains the cross-flow added mass m_c = rho pi r^2 l (sway and
  heave exact) and its transverse inertia gains rho pi r^2 l^3 / 12 (pitch and yaw
  exact, roll 0); the inertia about the joints follows by the parallel-axis rule, as it
  does for added mass at the module centre;
* the weight of m_c, which is not real, is cancelled by an upward force m_c g at each CM
  (buoyancy still equals the dry weight: the modules stay neutral);
* MuJoCo's scalar body mass makes surge m + m_c instead of m + 0.1 m; the excess
  c = m_c - 0.1 m is removed by the explicit force c (a . x) x with the last step's
  acceleration a. This iteration converges (its factor c / (m + m_c) < 1, about 0.6 for the
  centre module and 0.2 for the short joint modules), so surge sees its added mass after a
  lag of a few steps.

The controller's M11 uses the same table (:mod:`usm_qp.control.added_mass`); a test checks
that the simulator's effective inertia equals Pinocchio's CRBA plus that added mass.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from usm_qp.control.added_mass import added_mass_table
from usm_qp.errors import ConfigError, ModelError
from usm_qp.kinematics import Robot
from usm_qp.kinematics.mujoco_convert import (
    check_joint_order,
    q_from_qpos,
    qpos_from_q,
    qvel_from_zeta,
    zeta_from_qvel,
)
from usm_qp.simulation.hydrodynamics import HydroModel, HydroParams, cross

Current = Callable[[float], np.ndarray]  # water velocity [m/s], world frame, at time t [s]


def constant_current(velocity=(0.0, 0.0, 0.0)) -> Current:
    """A uniform, steady current."""
    v = np.asarray(velocity, dtype=float)
    return lambda t: v


def table_current(times, velocities) -> Current:
    """A uniform current interpolated linearly in time from a table (held at the ends)."""
    times = np.asarray(times, dtype=float)
    velocities = np.asarray(velocities, dtype=float).reshape(len(times), 3)
    return lambda t: np.array([np.interp(t, times, velocities[:, k]) for k in range(3)])


class Simulator:
    """MuJoCo physics of a USM plus :class:`HydroModel`, stepped in control periods.

    ``model_path`` is the MJCF MuJoCo loads: a scene that includes the robot (obstacles
    make contacts) or, by default, the robot's own file. ``physics_dt`` [s] is MuJoCo's
    step; hydrodynamic forces are recomputed every
    ``hydro_substeps`` physics steps and held in between; ``thruster_tau`` [s] is the
    first-order lag of the thrusters (0: none). Thrust commands are clipped to the
    actuators' ctrlrange. :meth:`fail_thruster` breaks a thruster (no force, or stuck at
    its present thrust) until the next :meth:`reset`.
    """

    def __init__(self, robot: Robot, hydro: HydroParams | None = None, physics_dt: float = 0.002,
                 hydro_substeps: int = 1, thruster_tau: float = 0.0,
                 current: Current | None = None, model_path=None):
        if physics_dt <= 0.0 or hydro_substeps < 1 or thruster_tau < 0.0:
            raise ConfigError("simulator: need physics_dt > 0, hydro_substeps >= 1, "
                              "thruster_tau >= 0")
        self.robot = robot
        self.hydro_params = hydro or HydroParams()
        # a scene MJCF (obstacles that <include> the robot) or the robot alone
        self.model_path = robot.path if model_path is None else model_path
        try:
            self.model = mujoco.MjModel.from_xml_path(str(self.model_path))
        except ValueError as e:
            raise ModelError(f"{self.model_path}: MuJoCo cannot load it ({e})") from e
        check_joint_order(self.model, robot.joint_names)
        self.model.opt.timestep = physics_dt
        self.data = mujoco.MjData(self.model)
        self.hydro_substeps = hydro_substeps
        self.thruster_tau = thruster_tau
        self.current = current or constant_current()
        self.n_thrusters = robot.n_thrusters
        self.u_max = self.model.actuator_ctrlrange[: self.n_thrusters, 1].copy()
        self.thrust = np.zeros(self.n_thrusters)  # actual (lagged) thrust [N]
        self.failed: dict[int, float] = {}  # failed thruster (0-based) -> its thrust [N]
        self._failed_idx, self._failed_val = np.zeros(0, dtype=int), np.zeros(0)
        self._dt = physics_dt
        chunk = hydro_substeps * physics_dt
        self._alpha = 1.0 if thruster_tau == 0.0 else 1.0 - np.exp(-chunk / thruster_tau)
        self._ctrl_thrust = self.data.ctrl[: self.n_thrusters]
        self._ctrl_joints = self.data.ctrl[self.n_thrusters:]
        actuators = [self.model.actuator(i).name for i in range(self.model.nu)]
        if actuators[: self.n_thrusters] != robot.thruster_names:
            raise ModelError(f"{robot.path}: the first actuators must be the thrusters "
                             f"{', '.join(robot.thruster_names)}, in order; got {actuators}")
        # servo actuator a drives the joint at q[7 + order[a]] (actuators are numbered by
        # joint name, q by depth-first tree order)
        servo_joints = self.model.actuator_trnid[self.n_thrusters:, 0]
        self._servo_order = self.model.jnt_qposadr[servo_joints] - 7
        self._setup_bodies()

    def _setup_bodies(self) -> None:
        """Put the added mass into the MuJoCo bodies and build the hydrodynamic model."""
        ids = {m.name: self.model.body(m.name).id for m in self.robot.modules}
        modules = sorted(self.robot.modules, key=lambda m: ids[m.name])  # MuJoCo body order
        table = added_mass_table(modules, self.hydro_params.rho)
        body_ids = np.array([ids[m.name] for m in modules])
        for bid, diag in zip(body_ids, table, strict=True):
            self.model.body_mass[bid] += diag[1]
            self.model.body_inertia[bid, 1:] += diag[4:]
        mujoco.mj_setConst(self.model, self.data)
        if not np.array_equal(body_ids, np.arange(body_ids[0], body_ids[0] + len(body_ids))):
            raise ModelError(f"{self.robot.path}: the module bodies must be consecutive")
        self.body_ids = slice(body_ids[0], body_ids[-1] + 1)  # slices give views into MjData
        order = [m.index for m in modules]
        self.hydro = HydroModel(
            self.hydro_params, [m.length for m in modules], [m.radius for m in modules],
            [m.mass for m in modules], front=order.index(max(order)), tail=order.index(min(order)),
            extra_mass=table[:, 1], surge_correction=table[:, 1] - table[:, 0],
        )
        root = self.model.body_rootid[body_ids[0]]
        d, sl = self.data, self.body_ids
        # views into MjData (its buffers never move), read after mj_step1
        self._views = (d.cvel[sl], d.xipos[sl], d.ximat[sl], d.subtree_com[root])
        self._xfrc = d.xfrc_applied[sl]
        self._v_prev = np.zeros((len(modules), 3))
        self._acc = np.zeros((len(modules), 3))

    # -- state -----------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    def reset(self, q: np.ndarray, zeta: np.ndarray | None = None) -> None:
        """Place the robot at Pinocchio configuration q with system velocity zeta."""
        mujoco.mj_resetData(self.model, self.data)
        q = self.robot.check_configuration(q)
        self.data.qpos[:] = qpos_from_q(q)
        if zeta is not None:
            self.data.qvel[:] = qvel_from_zeta(q, zeta)
        self._ctrl_joints[:] = q[7:][self._servo_order]
        self.thrust[:] = 0.0
        self.failed.clear()
        self._failed_idx, self._failed_val = np.zeros(0, dtype=int), np.zeros(0)
        mujoco.mj_forward(self.model, self.data)
        self._v_prev = self._cm_velocity()[0]
        self._acc[:] = 0.0
        self._elapsed = 0.0

    @property
    def q(self) -> np.ndarray:
        """Pinocchio configuration (quaternion x y z w)."""
        return q_from_qpos(self.data.qpos)

    @property
    def zeta(self) -> np.ndarray:
        """System velocity [v_b^b; w_b^b; qdot] (thesis eq. 2.4)."""
        return zeta_from_qvel(self.q, self.data.qvel)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, zeta) of the present state, converted once."""
        q = self.q
        return q, zeta_from_qvel(q, self.data.qvel)

    def finite(self) -> bool:
        """Whether the MuJoCo state is free of NaN/inf."""
        d = self.data
        return bool(np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all())

    def _cm_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """CM linear and angular velocities (world axes) of the modules, from cvel."""
        cvel, xipos, _, com = self._views
        w = cvel[:, :3]
        return cvel[:, 3:] + cross(w, xipos - com), w

    def fail_thruster(self, index: int, mode: str = "zero") -> float:
        """Break thruster ``index`` (0-based) now; returns the thrust it is held at [N].

        ``mode`` "zero": its actuator gives no force from now on; "stuck": its actuator
        ctrl stays at the present (lagged) thrust, whatever is commanded.
        """
        if mode not in ("zero", "stuck"):
            raise ConfigError(f"thruster failure mode must be zero or stuck, not {mode!r}")
        if not 0 <= index < self.n_thrusters:
            raise ConfigError(f"no thruster {index} (0-based) of {self.n_thrusters}")
        value = float(self.thrust[index]) if mode == "stuck" else 0.0
        self.failed[int(index)] = value
        self._failed_idx = np.array(sorted(self.failed), dtype=int)
        self._failed_val = np.array([self.failed[j] for j in self._failed_idx])
        self.thrust[index] = self._ctrl_thrust[index] = value
        return value

    # -- stepping ------------------------------------------------------------------------
    def apply_hydrodynamics(self, elapsed: float) -> None:
        """Hydrodynamic wrenches of the present state into xfrc_applied (after mj_step1).

        ``elapsed`` [s] is the time since the last call (for the CM acceleration).
        """
        v, w = self._cm_velocity()
        if elapsed > 0.0:
            self._acc = (v - self._v_prev) / elapsed
        self._v_prev = v
        ximat = self._views[2]
        force, torque = self.hydro.wrench(ximat, v, w, self.current(self.data.time), self._acc)
        self._xfrc[:, :3] = force
        self._xfrc[:, 3:] = torque

    def step(self, duration: float, thrust_cmd: np.ndarray, joint_ref: np.ndarray | None = None):
        """Advance by ``duration`` [s] holding a thrust command [N] and joint references [rad].

        Every ``hydro_substeps`` physics steps: the thrust moves towards the (clipped)
        command by the exact first-order-lag factor, mj_step1 computes the present
        kinematics, the hydrodynamic wrenches are applied, and mj_step2 integrates.
        """
        m, d, dt = self.model, self.data, self._dt
        n_total = max(1, round(duration / dt))
        cmd = np.clip(thrust_cmd, -self.u_max, self.u_max)
        if self.failed:  # broken actuators: held at 0 or at their stuck thrust
            cmd[self._failed_idx] = self._failed_val
        if joint_ref is not None:
            self._ctrl_joints[:] = np.asarray(joint_ref)[self._servo_order]
        done = 0
        while done < n_total:
            n = min(self.hydro_substeps, n_total - done)
            self.thrust += self._alpha * (cmd - self.thrust)
            self._ctrl_thrust[:] = self.thrust
            mujoco.mj_step1(m, d)  # kinematics and velocities of the present state
            self.apply_hydrodynamics(self._elapsed)
            mujoco.mj_step2(m, d)
            if n > 1:
                mujoco.mj_step(m, d, nstep=n - 1)
            self._elapsed = n * dt
            done += n
