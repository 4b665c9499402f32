"""Tasks (thesis eq. 3.1-3.2): each gives rows ``lower <= J zeta <= upper`` at a tick."""

from usm_qp.tasks.base import Task, TaskKind, TaskRows, check_gain

__all__ = ["Task", "TaskKind", "TaskRows", "check_gain"]
