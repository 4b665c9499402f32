"""Position norm task (thesis eq. 4.16-4.18): distance from a frame to a point."""

from __future__ import annotations

import math

import numpy as np

from usm_qp.errors import TaskError
from usm_qp.tasks.base import FeedbackTask, TaskRows, check_robot, check_vector

_MIN_NORM = 1e-9  # [m] below this the direction (and so J_n) is undefined


class PositionNorm(FeedbackTask):
    """sigma_n = ||p_o - p_f|| [m] between a frame origin and a point p_o (eq. 4.16).

    J_n = (p_f - p_o)^T / ||p_o - p_f|| J_pos (eq. 4.18; the thesis prints the sign and
    the squared norm loosely: this is the exact derivative, checked by finite
    differences). ``desired = 0`` gives the directional task tau_D (move towards p_o);
    ``desired > 0`` the keep-distance / CA task tau_CA (eq. 4.19 uses it with R_o).
    When the frame sits on p_o (``sigma < 1e-9``) J_n is the zero row.
    """

    def __init__(self, robot, frame: str, point, desired: float = 0.0, gain=1.0,
                 rate: float = 0.0, name: str | None = None):
        name = f"position_norm[{frame}]" if name is None else name
        self.robot = check_robot(name, robot)
        self.frame = frame
        self.frame_index = robot.frame_id(frame)  # FrameNotFound on a bad name
        super().__init__(name, 1, gain=gain, rate=rate)
        if desired is None:  # set_target's None keeps the norm; here there is none yet
            raise TaskError(f"task {name!r}: desired norm must be a number >= 0, got None")
        self.set_target(point, desired)

    def set_target(self, point, desired: float | None = None) -> None:
        """New point p_o [m] (world) and optionally a new desired norm [m] (>= 0)."""
        self.point = check_vector(self.name, "point", point, 3)
        if desired is not None:
            d = check_vector(self.name, "desired norm", desired, 1)
            if d[0] < 0:
                raise TaskError(f"task {self.name!r}: desired norm must be >= 0, got {d[0]}")
            self.desired = d

    def _offset(self, state) -> np.ndarray:
        return state.data.oMf[self.frame_index].translation - self.point

    def value(self, state) -> np.ndarray:
        """sigma_n = ||p_o - p_f|| [m] (eq. 4.16), shape (1,)."""
        return np.array([np.linalg.norm(self._offset(state))])

    def jacobian(self, state) -> np.ndarray:
        """J_n = (p_f - p_o)^T / ||p_o - p_f|| J_pos (eq. 4.18), 1 x nv."""
        offset = self._offset(state)
        norm = np.linalg.norm(offset)
        if norm < _MIN_NORM:
            return np.zeros((1, self.robot.nv))
        J_pos = state.frame_jacobian(self.frame_index, "world")[:3]
        return (offset / norm)[None, :] @ J_pos

    def rows(self, state) -> TaskRows:
        """``J_n zeta = sigma_dot_d + K (sigma_d - sigma_n)`` (eq. 3.4, 4.16-4.18) in one
        step: :meth:`value`, :meth:`jacobian` and :meth:`FeedbackTask.rows` with the
        offset and its norm computed once (a tick's hot path)."""
        offset = state.data.oMf[self.frame_index].translation - self.point
        norm = math.sqrt(offset @ offset)  # np.linalg.norm's sqrt(o . o), less overhead
        if norm < _MIN_NORM:
            J = np.zeros((1, self.robot.nv))
        else:
            J = (offset / norm) @ state.frame_jacobian(self.frame_index, "world")[:3]
            J = J.reshape(1, -1)
        v = self.rate + self.gain * (self.desired - norm)
        return TaskRows(self.name, J, v, v, self.kind)
