"""Tasks (thesis eq. 3.1-3.2): each gives rows ``lower <= J zeta <= upper`` at a tick."""

from usm_qp.tasks.base import FeedbackTask, Task, TaskKind, TaskRows, check_gain
from usm_qp.tasks.frame import FrameOrientation, FramePose, FramePosition
from usm_qp.tasks.joints import BaseVelocityLimits, JointLimits, JointPosture, JointVelocityLimits
from usm_qp.tasks.linear import LinearInequality, LinearTask
from usm_qp.tasks.position_norm import PositionNorm
from usm_qp.tasks.wrappers import JointsOnly

__all__ = [
    "BaseVelocityLimits",
    "FeedbackTask",
    "FrameOrientation",
    "FramePose",
    "FramePosition",
    "JointLimits",
    "JointPosture",
    "JointVelocityLimits",
    "JointsOnly",
    "LinearInequality",
    "LinearTask",
    "PositionNorm",
    "Task",
    "TaskKind",
    "TaskRows",
    "check_gain",
]
