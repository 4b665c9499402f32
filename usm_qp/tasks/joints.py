"""Joint-space tasks: posture, joint limits (set-based) and velocity limits.

zeta = [v_b^b; w_b^b; qdot] (thesis eq. 2.4); joint rows select its last n entries.
"""

from __future__ import annotations

import numpy as np

from usm_qp.errors import TaskError
from usm_qp.tasks.base import (
    FeedbackTask,
    Task,
    TaskKind,
    TaskRows,
    check_gain,
    check_vector,
    require_state,
)


def _joint_selector(nv: int) -> np.ndarray:
    S = np.zeros((nv - 6, nv))
    S[:, 6:] = np.eye(nv - 6)
    return S


class JointPosture(FeedbackTask):
    """Joint posture q_d [rad] (thesis eq. 3.4 with sigma = q): ``qdot = K (q_d - q)``."""

    def __init__(self, robot, target=None, gain=1.0, name: str = "posture"):
        self.robot = robot
        self.name = name
        self.kind = TaskKind.EQUALITY
        n = robot.n_joints
        self.gain = check_gain(name, gain, n)
        self.rate = np.zeros(n)
        self._J = _joint_selector(robot.nv)
        self.set_target(np.zeros(n) if target is None else target)

    def set_target(self, target) -> None:
        """New desired joint angles [rad], in ``robot.joint_names`` order."""
        self.desired = check_vector(self.name, "target", target, self.robot.n_joints)

    def value(self, state) -> np.ndarray:
        """sigma = q, the joint angles [rad] in robot.joint_names order."""
        return np.array(state.q[7:])

    def jacobian(self, state) -> np.ndarray:
        """[0_(n x 6)  I_n]: selects qdot from zeta."""
        return self._J

    def rows(self, state=None) -> TaskRows:
        """``qdot = qdot_d + K (q_d - q)`` (eq. 3.4), in one step."""
        state = require_state(self.name, state)
        v = self.rate + self.gain * (self.desired - state.q[7:])
        return TaskRows.trusted(self.name, self._J, v, v, self.kind)


class JointLimits(FeedbackTask):
    """Set-based joint limits q_min <= q <= q_max [rad] as a velocity damper.

    Rows ``K (q_min - q) <= qdot <= K (q_max - q)`` (SPEC section 5, set-based tasks);
    limits default to the robot's, optionally shrunk by ``margin`` [rad] on each side.
    """

    def __init__(self, robot, gain=1.0, margin: float = 0.0, lower=None, upper=None,
                 name: str = "joint_limits"):
        self.robot = robot
        self.name = name
        self.kind = TaskKind.SET
        n = robot.n_joints
        self.gain = check_gain(name, gain, n)
        if np.any(self.gain <= 0):
            raise TaskError(f"task {name!r}: a set-based task needs a positive gain")
        lo = robot.joint_lower if lower is None else check_vector(name, "lower", lower, n)
        hi = robot.joint_upper if upper is None else check_vector(name, "upper", upper, n)
        margin = float(margin)
        if not np.isfinite(margin) or margin < 0:
            raise TaskError(f"task {name!r}: margin must be finite and >= 0, got {margin}")
        self.lower_bound, self.upper_bound = lo + margin, hi - margin
        if np.any(self.lower_bound > self.upper_bound):
            raise TaskError(f"task {name!r}: a lower limit exceeds its upper limit")
        self._J = _joint_selector(robot.nv)

    def value(self, state) -> np.ndarray:
        """sigma = q, the joint angles [rad] in robot.joint_names order."""
        return np.array(state.q[7:])

    def jacobian(self, state) -> np.ndarray:
        """[0_(n x 6)  I_n]: selects qdot from zeta."""
        return self._J


def _check_limit(name: str, limit, dim: int) -> np.ndarray:
    v = np.broadcast_to(np.asarray(limit, dtype=float), (dim,)) if np.ndim(limit) == 0 \
        else check_vector(name, "limit", limit, dim)
    if np.any(np.isnan(v)) or np.any(v < 0):
        raise TaskError(f"task {name!r}: velocity limits must be >= 0 (inf = none)")
    return np.array(v)


class JointVelocityLimits(Task):
    """Joint rate limits ``|qdot_i| <= qdot_max,i`` [rad/s] (an inequality task)."""

    kind = TaskKind.INEQUALITY

    def __init__(self, robot, limit, name: str = "joint_velocity_limits"):
        self.name = name
        self.limit = _check_limit(name, limit, robot.n_joints)
        self._rows = TaskRows(name, _joint_selector(robot.nv), -self.limit, self.limit, self.kind)

    def rows(self, state=None) -> TaskRows:
        """``-qdot_max <= qdot <= qdot_max``; needs no state."""
        return self._rows


class BaseVelocityLimits(Task):
    """Base twist limits ``|v_b^b| <= linear`` [m/s], ``|w_b^b| <= angular`` [rad/s]."""

    kind = TaskKind.INEQUALITY

    def __init__(self, robot, linear, angular, name: str = "base_velocity_limits"):
        self.name = name
        limit = np.concatenate([_check_limit(name, linear, 3), _check_limit(name, angular, 3)])
        S = np.zeros((6, robot.nv))
        S[:, :6] = np.eye(6)
        self._rows = TaskRows(name, S, -limit, limit, self.kind)

    def rows(self, state=None) -> TaskRows:
        """``-limit <= zeta[:6] <= limit``; needs no state."""
        return self._rows
