"""The MuJoCo USM with hydrodynamics, thrusters and joint servos (docs/simulation.md).

The model is the robot file, or a scene with it (:mod:`usm_qp.simulation.scene_model`:
a scene that includes the same robot, or an obstacle-only scene the robot is attached
to). Thrusters and servos are the robot's actuators in any order (``robot.layout``);
thrust commands are clipped to each thruster's limits (``robot.thrust_limits``).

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
  (buoyancy rho V g is applied as the model's volumes give it: a robot that is not
  neutrally buoyant is simulated so, with a warning);
* MuJoCo's scalar body mass makes surge m + m_c instead of m + k rho V (the axial added
  mass, ``axial_added_mass`` k = 0.1); the excess c = m_c - k rho V is removed by the
  explicit force c (a . x) x with the last step's acceleration a. This iteration
  converges (its factor c / (m + m_c) < 1, about 0.6 for the centre module and 0.2 for
  the short joint modules), so surge sees its added mass after a lag of a few steps.

The controller's M11 uses the same table (:mod:`usm_qp.control.added_mass`); a test checks
that the simulator's effective inertia equals Pinocchio's CRBA plus that added mass.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable

import mujoco
import numpy as np

from usm_qp.checks import (
    as_choice,
    as_float,
    as_int,
    as_matrix,
    as_nonnegative_vector,
    as_vector,
    clip_into,
)
from usm_qp.control.added_mass import added_mass_table
from usm_qp.errors import ModelError, SimulationError
from usm_qp.kinematics import Robot
from usm_qp.kinematics.mujoco_convert import (
    check_joint_order,
    q_from_qpos,
    qpos_from_q,
    qvel_from_zeta,
    zeta_from_qvel,
)
from usm_qp.simulation.hydrodynamics import HydroModel, HydroParams, cross, hydro_step
from usm_qp.simulation.kernels import (
    hydro_step_reference,
    observe_state,
    observe_state_reference,
    step_inputs,
    step_inputs_reference,
)
from usm_qp.simulation.scene_model import simulation_model

Current = Callable[[float], np.ndarray]  # water velocity [m/s], world frame, at time t [s]
KERNELS = ("compiled", "numpy")  # how the hydrodynamic wrenches are computed


def constant_current(velocity=(0.0, 0.0, 0.0)) -> Current:
    """A uniform, steady current: ``velocity`` [m/s] (3 numbers, world frame)."""
    v = as_vector(velocity, "constant_current: velocity [m/s]", 3, error=SimulationError)
    return lambda t: v


def table_current(times, velocities) -> Current:
    """A uniform current interpolated linearly in time from a table (held at the ends).

    ``times`` [s] (>= 0, in any order: the rows are taken in time order; a time given
    twice is a step), ``velocities`` [m/s] one row of 3 per time (world frame).
    """
    times = as_nonnegative_vector(times, "table_current: times [s]", broadcast=False,
                                  error=SimulationError)
    velocities = as_matrix(velocities, "table_current: velocities [m/s]", (None, 3),
                           error=SimulationError)
    if not len(times) or len(velocities) != len(times):
        raise SimulationError(f"table_current: velocities [m/s] must have one row per entry "
                              f"of times [s] (at least one), got {len(velocities)} rows for "
                              f"{len(times)} times")
    order = np.argsort(times, kind="stable")
    times, velocities = times[order], velocities[order]
    return lambda t: np.array([np.interp(t, times, velocities[:, k]) for k in range(3)])


def _index(ids) -> slice | np.ndarray:
    """MjData indices as a slice when they are consecutive and ascending (a view, cheaper to
    write through), else as an index array."""
    ids = np.asarray(ids, dtype=int)
    if len(ids) and np.array_equal(ids, np.arange(ids[0], ids[0] + len(ids))):
        return slice(int(ids[0]), int(ids[0]) + len(ids))
    return ids


class BuoyancyWarning(UserWarning):
    """The robot's displaced water differs from its mass: it will rise or sink."""


def _add_transverse_inertia(model: mujoco.MjModel, body: int, inertia: float) -> None:
    """Add diag(0, I, I) in the body's axes (x: the module axis) to a body's inertia.

    When the module axis is a principal axis (as for a cylinder given its own
    ``diaginertia``), I goes onto the two other principal moments, exactly; otherwise the
    sum is diagonalised again (new principal moments and ``body_iquat``).
    """
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, model.body_iquat[body])
    R = R.reshape(3, 3)  # body from principal axes
    axis = R.T[:, 0]  # the module axis in principal axes
    k = int(np.argmax(np.abs(axis)))
    if abs(abs(axis[k]) - 1.0) <= 1e-12:
        model.body_inertia[body, [i for i in range(3) if i != k]] += inertia
        return
    tensor = R @ np.diag(model.body_inertia[body]) @ R.T + np.diag([0.0, inertia, inertia])
    moments, axes = np.linalg.eigh(tensor)
    if np.linalg.det(axes) < 0.0:
        axes[:, 2] *= -1.0
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, axes.ravel())
    model.body_inertia[body] = moments
    model.body_iquat[body] = quat


class Simulator:
    """MuJoCo physics of a USM plus :class:`HydroModel`, stepped in control periods.

    ``model_path`` is a scene MJCF (obstacles make contacts): one that includes this
    robot, or an obstacle-only one (attached to the robot); by default the robot's own
    file. ``physics_dt`` [s] is MuJoCo's step; hydrodynamic forces are recomputed every
    ``hydro_substeps`` physics steps and held in between; ``thruster_tau`` [s] is the
    first-order lag of the thrusters (0: none). Thrust commands are clipped to each
    thruster's limits (``thrust_lower``, ``thrust_upper`` [N]). :meth:`fail_thruster`
    breaks a thruster (no force, or stuck at its present thrust) until the next
    :meth:`reset`. ``kernel`` "compiled" runs a step's thrust lag and hydrodynamic
    wrenches as one compiled call and reads the state back with another
    (:mod:`usm_qp.simulation.kernels`), "numpy" runs their numpy references
    (:meth:`HydroModel.wrench`; the same physics to round-off).
    """

    def __init__(self, robot: Robot, hydro: HydroParams | None = None, physics_dt: float = 0.002,
                 hydro_substeps: int = 1, thruster_tau: float = 0.0,
                 current: Current | None = None, model_path=None, kernel: str = "compiled"):
        physics_dt = as_float(physics_dt, "Simulator: physics_dt [s]", gt=0.0,
                              error=SimulationError)
        hydro_substeps = as_int(hydro_substeps, "Simulator: hydro_substeps", ge=1,
                                error=SimulationError)
        thruster_tau = as_float(thruster_tau, "Simulator: thruster_tau [s]", ge=0.0,
                                error=SimulationError)
        if hydro is not None and not isinstance(hydro, HydroParams):
            raise SimulationError(f"Simulator: hydro must be HydroParams, got {hydro!r}")
        self.kernel = as_choice(kernel, "Simulator: kernel", KERNELS, error=SimulationError)
        if not isinstance(robot, Robot):
            raise SimulationError(f"Simulator: robot must be a usm_qp.Robot, got "
                                  f"{type(robot).__name__}")
        if current is not None and not callable(current):
            raise SimulationError(f"Simulator: current must be a function of time t [s] "
                                  f"(constant_current, table_current), got {current!r}")
        self.robot = robot
        self.hydro_params = hydro or HydroParams()
        self.model_path = robot.path if model_path is None else model_path
        self.model = simulation_model(robot, model_path)
        check_joint_order(self.model, robot.joint_names)
        self.model.opt.timestep = physics_dt
        self.data = mujoco.MjData(self.model)
        self.hydro_substeps = hydro_substeps
        self.thruster_tau = thruster_tau
        self.current = current or constant_current()
        self.n_thrusters = robot.n_thrusters
        self.thrust_lower, self.thrust_upper = robot.thrust_limits  # [N]
        self.thrust = np.zeros(self.n_thrusters)  # actual (lagged) thrust [N]
        self.failed: dict[int, float] = {}  # failed thruster (0-based) -> its thrust [N]
        self._failed_idx, self._failed_val = np.zeros(0, dtype=int), np.zeros(0)
        self._dt = physics_dt
        chunk = hydro_substeps * physics_dt
        self._alpha = 1.0 if thruster_tau == 0.0 else 1.0 - np.exp(-chunk / thruster_tau)
        self._thrust_ids = np.array(robot.layout.thrusters.actuator_ids, dtype=np.int64)
        # the servo of the joint at q[7 + i], in robot.joint_names (tree) order
        self._servo_ctrl = _index([robot.layout.servo_ids[j] for j in robot.joint_names])
        self._cmd = np.zeros(self.n_thrusters)  # the step's clipped thrust command [N]
        self._plans: dict[float, tuple[int, ...]] = {}  # step duration -> its chunks
        self._observe = observe_state if self.kernel == "compiled" else observe_state_reference
        self._setup_bodies()
        self._step_inputs = self._bind_step_inputs()

    def _setup_bodies(self) -> None:
        """Put the added mass into the MuJoCo bodies and build the hydrodynamic model."""
        ids = {m.name: self.model.body(m.body).id for m in self.robot.modules}
        modules = sorted(self.robot.modules, key=lambda m: ids[m.name])  # MuJoCo body order
        table = added_mass_table(modules, self.hydro_params)
        body_ids = np.array([ids[m.name] for m in modules])
        for bid, diag in zip(body_ids, table, strict=True):
            self.model.body_mass[bid] += diag[1]
            _add_transverse_inertia(self.model, bid, diag[4])
        mujoco.mj_setConst(self.model, self.data)
        if not np.array_equal(body_ids, np.arange(body_ids[0], body_ids[0] + len(body_ids))):
            raise ModelError(f"{self.model_path}: the robot's bodies must be consecutive in "
                             "the model (nothing between them)")
        self.body_ids = slice(body_ids[0], body_ids[-1] + 1)  # slices give views into MjData
        order = [m.index for m in modules]
        volumes = np.array([m.volume for m in modules])
        self._check_buoyancy(volumes)
        self.hydro = HydroModel(
            self.hydro_params, [m.length for m in modules], [m.radius for m in modules],
            volumes, front=order.index(max(order)), tail=order.index(min(order)),
            extra_mass=table[:, 1], surge_correction=table[:, 1] - table[:, 0],
        )
        root = self.model.body_rootid[body_ids[0]]
        d, sl = self.data, self.body_ids
        # views into MjData (its buffers never move), read after mj_step1
        self._views = (d.cvel[sl], d.xipos[sl], d.xmat[sl], d.subtree_com[root])
        self._xfrc = d.xfrc_applied[sl]
        self._v_prev = np.zeros((len(modules), 3))  # CM velocities at the last step [m/s]
        self._acc = np.zeros((len(modules), 3))  # and their accelerations [m/s^2]
        self._elapsed = 0.0  # [s] since the last hydrodynamic step

    def _check_buoyancy(self, volumes: np.ndarray) -> None:
        p = self.hydro_params
        displaced, mass = p.rho * float(volumes.sum()), self.robot.total_mass
        if abs(displaced - mass) > 1e-6 * mass:
            warnings.warn(f"{self.robot.path.name}: not neutrally buoyant: it displaces "
                          f"{displaced:.3f} kg of water and weighs {mass:.3f} kg (net "
                          f"{(displaced - mass) * p.gravity:+.2f} N upwards)", BuoyancyWarning,
                          stacklevel=3)

    # -- state -----------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    def reset(self, q: np.ndarray, zeta: np.ndarray | None = None) -> None:
        """Place the robot at Pinocchio configuration q with system velocity zeta."""
        q = self.robot.check_configuration(q)
        zeta = None if zeta is None else self.robot.check_velocity(zeta)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = qpos_from_q(q)
        if zeta is not None:
            self.data.qvel[:] = qvel_from_zeta(q, zeta)
        self.data.ctrl[self._servo_ctrl] = q[7:]
        self.thrust[:] = 0.0
        self.failed.clear()
        self._failed_idx, self._failed_val = np.zeros(0, dtype=int), np.zeros(0)
        mujoco.mj_forward(self.model, self.data)
        self._v_prev[:] = self._cm_velocity()[0]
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
        """(q, zeta) of the present state, converted once (new arrays)."""
        q, zeta = np.empty(self.robot.nq), np.empty(self.robot.nv)
        self.observe(q, zeta)
        return q, zeta

    def observe(self, q: np.ndarray, zeta: np.ndarray) -> bool:
        """The present state written into ``q`` (nq,) and ``zeta`` (nv,) (float arrays, e.g.
        rows of a run's log), in one call; returns whether it is finite (no NaN/inf)."""
        return self._observe(self.data.qpos, self.data.qvel, q, zeta)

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
        if not isinstance(mode, str) or mode not in ("zero", "stuck"):
            raise SimulationError(f"fail_thruster: mode must be zero or stuck, not {mode!r}")
        index = as_int(index, "fail_thruster: index (0-based)", ge=0, lt=self.n_thrusters,
                       error=SimulationError)
        value = float(self.thrust[index]) if mode == "stuck" else 0.0
        self.failed[int(index)] = value
        self._failed_idx = np.array(sorted(self.failed), dtype=int)
        self._failed_val = np.array([self.failed[j] for j in self._failed_idx])
        self.thrust[index] = value
        self.data.ctrl[self.robot.layout.thrusters.actuator_ids[index]] = value
        return value

    def warm_up(self) -> None:
        """Compile (or load from the cache) the step's kernels before a run, on scratch
        copies of this simulator's arrays (its state is untouched)."""
        if self.kernel == "compiled":
            d, h = self.data, self.hydro
            views = [np.array(a) for a in (*self._views, self._v_prev, self._acc, self._xfrc)]
            step_inputs(self._cmd.copy(), self._alpha, self.thrust.copy(), np.array(d.ctrl),
                        self._thrust_ids, *views[:4], h.coefficients, h.front, h.tail,
                        *views[4:], np.zeros(3), 0.0)
            self.state()

    # -- stepping ------------------------------------------------------------------------
    def apply_hydrodynamics(self, elapsed: float) -> None:
        """Hydrodynamic wrenches of the present state into xfrc_applied (after mj_step1).

        ``elapsed`` [s] is the time since the last call (for the CM acceleration).
        """
        current = np.asarray(self.current(self.data.time), dtype=np.float64)
        h, motion = self.hydro, (self._v_prev, self._acc, self._xfrc)
        if self.kernel == "compiled":
            hydro_step(*self._views, current, elapsed, h.coefficients, h.front, h.tail,
                       *motion)
        else:
            hydro_step_reference(*self._views, current, elapsed, h, *motion)

    def _bind_step_inputs(self) -> Callable[[np.ndarray, float], None]:
        """A physics step's inputs (thrust lag, hydrodynamics) as one call
        ``inputs(current, elapsed)`` with this simulator's arrays bound (MjData's buffers
        never move): :func:`step_inputs` compiled, or its numpy reference."""
        h = self.hydro
        drive = (self._cmd, self._alpha, self.thrust, self.data.ctrl, self._thrust_ids,
                 *self._views)
        motion = (self._v_prev, self._acc, self._xfrc)
        if self.kernel == "numpy":
            return functools.partial(step_inputs_reference, *drive, h, *motion)
        return functools.partial(step_inputs, *drive, h.coefficients, h.front, h.tail, *motion)

    def _plan(self, duration: float) -> tuple[int, ...]:
        """The physics steps of one call of :meth:`step`, in chunks of ``hydro_substeps``
        (the last one shorter when they do not divide), memoised per duration."""
        plan = self._plans.get(duration)
        if plan is None:
            k = self.hydro_substeps
            whole, rest = divmod(max(1, round(duration / self._dt)), k)
            plan = self._plans[duration] = (k,) * whole + ((rest,) if rest else ())
        return plan

    def step(self, duration: float, thrust_cmd: np.ndarray, joint_ref: np.ndarray | None = None):
        """Advance by ``duration`` [s] holding a thrust command [N] and joint references [rad].

        Every ``hydro_substeps`` physics steps: mj_step1 computes the present kinematics
        and velocities; the thrust moves towards the command (clipped to each thruster's
        limits) by the exact first-order-lag factor and the hydrodynamic wrenches are
        applied (one call, :meth:`_bind_step_inputs`); mj_step2 integrates (mj_step1 reads
        no actuator input, so the thrust may be set after it).
        """
        m, d = self.model, self.data
        cmd = clip_into(thrust_cmd, self.thrust_lower, self.thrust_upper, out=self._cmd)
        if self.failed:  # broken actuators: held at 0 or at their stuck thrust
            cmd[self._failed_idx] = self._failed_val
        if joint_ref is not None:
            d.ctrl[self._servo_ctrl] = joint_ref
        inputs, current, elapsed = self._step_inputs, self.current, self._elapsed
        step1, step2, mj_step = mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_step
        for n in self._plan(duration):
            step1(m, d)
            inputs(np.asarray(current(d.time), dtype=np.float64), elapsed)
            step2(m, d)
            if n > 1:
                mj_step(m, d, n - 1)
            elapsed = n * self._dt
        self._elapsed = elapsed
