"""Frame tasks: position (thesis eq. 4.10-4.12), orientation and pose (eq. 2.20 + SE3 log).

Positions are world coordinates [m]; orientation and pose errors are Pinocchio's
``log3`` / ``log6`` of the frame relative to its target, so their Jacobians are
``Jlog3 J_omega^local`` and ``Jlog6 J^local`` (exact, no hand rotation algebra).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from usm_qp.errors import TaskError
from usm_qp.tasks.base import FeedbackTask, TaskRows, check_robot, check_vector


def _check_rotation(name: str, R) -> np.ndarray:
    try:
        R = np.array(R, dtype=float)
    except (TypeError, ValueError) as e:
        raise TaskError(f"task {name!r}: target rotation is not numeric ({e})") from e
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise TaskError(f"task {name!r}: target rotation must be a finite 3x3 matrix")
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise TaskError(f"task {name!r}: target is not a rotation matrix (R^T R != I)")
    return R


def _check_pose(name: str, T) -> pin.SE3:
    if isinstance(T, pin.SE3):
        T = T.homogeneous
    try:
        T = np.array(T, dtype=float)
    except (TypeError, ValueError) as e:
        raise TaskError(f"task {name!r}: target pose is not numeric ({e})") from e
    if T.shape != (4, 4):
        raise TaskError(f"task {name!r}: target pose must be a pin.SE3 or 4x4, got {T.shape}")
    R = _check_rotation(name, T[:3, :3])
    return pin.SE3(R, check_vector(name, "target position", T[:3, 3], 3))


class _FrameTask(FeedbackTask):
    """A frame's task of ``dim`` rows: the frame (FrameNotFound on a bad name) and CLIK."""

    dim = 3

    def __init__(self, robot, frame: str, gain, rate, name: str | None):
        name = f"{type(self).__name__.lower()}[{frame}]" if name is None else name
        self.robot = check_robot(name, robot)
        self.frame = frame
        self.frame_index = robot.frame_id(frame)  # FrameNotFound on a bad name
        super().__init__(name, self.dim, gain=gain, rate=rate)


class FramePosition(_FrameTask):
    """Position of a frame in world coordinates (thesis eq. 4.10-4.12).

    sigma = p_f^I [m]; J = J_g,f(1:3) in world axes; rows ``J zeta = p_dot_d +
    K (p_d - p)`` (eq. 3.4).
    """

    def __init__(self, robot, frame: str, target, gain=1.0, rate=None, name=None):
        super().__init__(robot, frame, gain, rate, name)
        self.set_target(target)

    def set_target(self, target, rate=None) -> None:
        """New desired position p_d [m] (world) and optional feed-forward rate [m/s]."""
        self.desired = check_vector(self.name, "target", target, 3)
        if rate is not None:
            self.rate = check_vector(self.name, "rate", rate, 3)

    def value(self, state) -> np.ndarray:
        """sigma = p_f^I [m], the frame origin in world coordinates (eq. 4.10)."""
        return state.data.oMf[self.frame_index].translation.copy()

    def jacobian(self, state) -> np.ndarray:
        """J_pos = J_g,f(1:3) in world axes (eq. 4.12), 3 x nv."""
        return state.frame_jacobian(self.frame_index, "world")[:3].copy()

    def rows(self, state) -> TaskRows:
        """``J_pos zeta = p_dot_d + K (p_d - p)`` (eq. 3.4, 4.12), in one step.

        J is a view of the state's cached frame Jacobian (a new array for every state
        update, never Pinocchio's own memory), so the rows keep their values.
        """
        J = state.frame_jacobian(self.frame_index, "world")[:3]
        v = self.rate + self.gain * (self.desired - state.data.oMf[self.frame_index].translation)
        return TaskRows(self.name, J, v, v, self.kind)


class FrameOrientation(_FrameTask):
    """Orientation of a frame relative to a target rotation R_d (thesis eq. 2.20, 3.4).

    sigma = log3(R_d^T R) (rotation vector in the target frame, desired 0);
    J = Jlog3(R_d^T R) J_omega^local; rows ``J zeta = sigma_dot_d - K sigma``.
    """

    def __init__(self, robot, frame: str, target, gain=1.0, rate=None, name=None):
        super().__init__(robot, frame, gain, rate, name)
        self.set_target(target)

    def set_target(self, target) -> None:
        """New desired rotation R_d (3x3, world from frame)."""
        self.target = _check_rotation(self.name, target)
        self.desired = np.zeros(3)

    def _relative(self, state) -> np.ndarray:
        return self.target.T @ state.data.oMf[self.frame_index].rotation

    def value(self, state) -> np.ndarray:
        """sigma = log3(R_d^T R) [rad], the rotation vector from target to frame."""
        return pin.log3(self._relative(state))

    def jacobian(self, state) -> np.ndarray:
        """Jlog3(R_d^T R) J_omega^local, 3 x nv (d/dt of log3 along zeta)."""
        J_local = state.frame_jacobian(self.frame_index, "local")
        return pin.Jlog3(self._relative(state)) @ J_local[3:]

    def rows(self, state) -> TaskRows:
        """``J zeta = sigma_dot_d - K log3(R_d^T R)`` (eq. 3.4) in one step: R_d^T R is
        formed once for :meth:`value` and :meth:`jacobian` (a tick's hot path)."""
        R_rel = self._relative(state)
        J = pin.Jlog3(R_rel) @ state.frame_jacobian(self.frame_index, "local")[3:]
        v = self.rate - self.gain * pin.log3(R_rel)
        return TaskRows(self.name, J, v, v, self.kind)


class FramePose(_FrameTask):
    """Pose of a frame relative to a target placement T_d (thesis eq. 2.6, 2.20, 3.4).

    sigma = log6(T_d^-1 T) = [linear; angular] (desired 0); J = Jlog6(T_d^-1 T) J^local;
    rows ``J zeta = sigma_dot_d - K sigma``.
    """

    dim = 6

    def __init__(self, robot, frame: str, target, gain=1.0, rate=None, name=None):
        super().__init__(robot, frame, gain, rate, name)
        self.set_target(target)

    def set_target(self, target) -> None:
        """New desired placement T_d (pin.SE3 or 4x4, world from frame)."""
        self.target = _check_pose(self.name, target)
        self.desired = np.zeros(6)

    def _relative(self, state) -> pin.SE3:
        return self.target.actInv(state.data.oMf[self.frame_index])

    def value(self, state) -> np.ndarray:
        """sigma = log6(T_d^-1 T) = [linear [m]; angular [rad]] in the frame."""
        return pin.log6(self._relative(state)).vector

    def jacobian(self, state) -> np.ndarray:
        """Jlog6(T_d^-1 T) J^local, 6 x nv (d/dt of log6 along zeta)."""
        J_local = state.frame_jacobian(self.frame_index, "local")
        return pin.Jlog6(self._relative(state)) @ J_local
