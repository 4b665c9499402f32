"""Task wrappers: restrict a task to the joints only (thesis eq. 4.13)."""

from __future__ import annotations

from usm_qp.errors import TaskError
from usm_qp.tasks.base import Task, TaskRows


class JointsOnly(Task):
    """Any task solved with the joints only (thesis eq. 4.13): base columns of J zeroed.

    The rows keep their bounds; ``J[:, :6] = 0`` so a resolution cannot use the base
    velocities v_b^b, w_b^b for this task (the configuration controller, eq. 4.14-4.15).
    """

    def __init__(self, task: Task, name: str | None = None):
        if not isinstance(task, Task):
            raise TaskError(f"JointsOnly: task must be a Task (the one to wrap), got {task!r}")
        super().__init__(f"{task.name}[joints]" if name is None else name, task.kind)
        self.task = task
        self.needs_state = task.needs_state
        self.robot = getattr(task, "robot", None)  # the robot the wrapped task reads

    def rows(self, state) -> TaskRows:
        """The wrapped task's rows with the six base columns set to zero."""
        inner = self.task.rows(state)
        J = inner.J.copy()
        J[:, :6] = 0.0
        return TaskRows(self.name, J, inner.lower, inner.upper, inner.kind, inner.info)

    def value(self, state):
        """The wrapped task's variable sigma (for tasks that have one)."""
        return self.task.value(state)

    def jacobian(self, state):
        """The wrapped task's Jacobian with its base columns zeroed (eq. 4.13)."""
        J = self.task.jacobian(state).copy()
        J[:, :6] = 0.0
        return J
