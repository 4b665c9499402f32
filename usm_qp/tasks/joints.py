"""Joint-space tasks: posture, joint limits (set-based) and velocity limits.

zeta = [v_b^b; w_b^b; qdot] (thesis eq. 2.4); joint rows select its last n entries.
"""

from __future__ import annotations

import numpy as np

from usm_qp.checks import as_float, as_nonnegative_vector
from usm_qp.errors import TaskError
from usm_qp.tasks.base import FeedbackTask, Task, TaskKind, TaskRows, check_robot, check_vector


def _joint_selector(nv: int) -> np.ndarray:
    S = np.zeros((nv - 6, nv))
    S[:, 6:] = np.eye(nv - 6)
    return S


class JointPosture(FeedbackTask):
    """Joint posture q_d [rad] (thesis eq. 3.4 with sigma = q): ``qdot = K (q_d - q)``."""

    def __init__(self, robot, target=None, gain=1.0, name: str = "posture"):
        super().__init__(name, check_robot(name, robot).n_joints, gain=gain)
        self.robot = robot
        self._J = _joint_selector(robot.nv)
        self.set_target(np.zeros(self.dim) if target is None else target)

    def set_target(self, target) -> None:
        """New desired joint angles [rad], in ``robot.joint_names`` order."""
        self.desired = check_vector(self.name, "target", target, self.dim)

    def value(self, state) -> np.ndarray:
        """sigma = q, the joint angles [rad] in robot.joint_names order."""
        return np.array(state.q[7:])

    def jacobian(self, state) -> np.ndarray:
        """[0_(n x 6)  I_n]: selects qdot from zeta."""
        return self._J

    def rows(self, state) -> TaskRows:
        """``qdot = qdot_d + K (q_d - q)`` (eq. 3.4), in one step."""
        v = self.rate + self.gain * (self.desired - state.q[7:])
        return TaskRows(self.name, self._J, v, v, self.kind)


class JointLimits(FeedbackTask):
    """Set-based joint limits q_min <= q <= q_max [rad] as a velocity damper.

    Rows ``K (q_min - q) <= qdot <= K (q_max - q)`` (the set-based rows of
    :mod:`usm_qp.tasks.base`); limits default to the robot's, optionally shrunk by
    ``margin`` [rad] on each side.
    """

    def __init__(self, robot, gain=1.0, margin: float = 0.0, lower=None, upper=None,
                 name: str = "joint_limits"):
        super().__init__(name, check_robot(name, robot).n_joints, gain=gain,
                         kind=TaskKind.SET)
        self.robot = robot
        n = self.dim
        lo = robot.joint_lower if lower is None else check_vector(name, "lower", lower, n)
        hi = robot.joint_upper if upper is None else check_vector(name, "upper", upper, n)
        margin = as_float(margin, f"task {name!r}: margin", ge=0.0, error=TaskError)
        if np.any(lo + margin > hi - margin):
            raise TaskError(f"task {name!r}: a lower limit exceeds its upper limit (after a "
                            f"margin of {margin:g} rad on each side)")
        self.set_bounds(lo + margin, hi - margin)
        self._J = _joint_selector(robot.nv)

    def value(self, state) -> np.ndarray:
        """sigma = q, the joint angles [rad] in robot.joint_names order."""
        return np.array(state.q[7:])

    def jacobian(self, state) -> np.ndarray:
        """[0_(n x 6)  I_n]: selects qdot from zeta."""
        return self._J


def _check_limit(name: str, limit, dim: int) -> np.ndarray:
    """Velocity limits (scalar or one per row), >= 0; inf = no limit."""
    return as_nonnegative_vector(limit, f"task {name!r}: velocity limit", dim,
                                 error=TaskError, allow_inf=True)


class JointVelocityLimits(Task):
    """Joint rate limits ``|qdot_i| <= qdot_max,i`` [rad/s] (an inequality task)."""

    needs_state = False

    def __init__(self, robot, limit, name: str = "joint_velocity_limits"):
        super().__init__(name, TaskKind.INEQUALITY)
        self.limit = _check_limit(name, limit, check_robot(name, robot).n_joints)
        self._rows = TaskRows(name, _joint_selector(robot.nv), -self.limit, self.limit,
                              self.kind)

    def rows(self, state) -> TaskRows:
        """``-qdot_max <= qdot <= qdot_max``; the state is not read."""
        return self._rows


class BaseVelocityLimits(Task):
    """Base twist limits ``|v_b^b| <= linear`` [m/s], ``|w_b^b| <= angular`` [rad/s]."""

    needs_state = False

    def __init__(self, robot, linear, angular, name: str = "base_velocity_limits"):
        super().__init__(name, TaskKind.INEQUALITY)
        check_robot(name, robot)
        limit = np.concatenate([_check_limit(name, linear, 3), _check_limit(name, angular, 3)])
        S = np.zeros((6, robot.nv))
        S[:, :6] = np.eye(6)
        self._rows = TaskRows(name, S, -limit, limit, self.kind)

    def rows(self, state) -> TaskRows:
        """``-limit <= zeta[:6] <= limit``; the state is not read."""
        return self._rows
