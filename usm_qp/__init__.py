"""usm-qp: optimisation-based inverse kinematics and motion control of underwater
swimming manipulators (Hoffmann, NTNU 2018, and beyond)."""

from usm_qp.errors import (
    ConfigError,
    FrameNotFound,
    ModelError,
    SolverNotFound,
    TaskError,
    UsmQpError,
)
from usm_qp.kinematics import KinematicState, Robot
from usm_qp.paths import DEFAULT_ROBOT, ROBOTS_DIR
from usm_qp.resolutions import HQP, SRMTP, LevelReport, Solution, WeightedQP
from usm_qp.stack import Stack
from usm_qp.tasks import (
    BaseVelocityLimits,
    FeedbackTask,
    FrameOrientation,
    FramePose,
    FramePosition,
    JointLimits,
    JointPosture,
    JointsOnly,
    JointVelocityLimits,
    LinearInequality,
    LinearTask,
    PositionNorm,
    Task,
    TaskKind,
    TaskRows,
)

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_ROBOT",
    "HQP",
    "ROBOTS_DIR",
    "SRMTP",
    "BaseVelocityLimits",
    "FeedbackTask",
    "FrameOrientation",
    "FramePose",
    "FramePosition",
    "JointLimits",
    "JointPosture",
    "JointVelocityLimits",
    "JointsOnly",
    "LevelReport",
    "LinearInequality",
    "LinearTask",
    "PositionNorm",
    "Solution",
    "Stack",
    "Task",
    "TaskKind",
    "TaskRows",
    "WeightedQP",
    "World",
    "ThrustAllocator",
    "ConfigError",
    "FrameNotFound",
    "KinematicState",
    "ModelError",
    "Robot",
    "SolverNotFound",
    "TaskError",
    "UsmQpError",
]


def __getattr__(name: str):
    """World (Coal) and ThrustAllocator load lazily: they pull in Coal and MuJoCo."""
    if name == "World":
        from usm_qp.collision import World

        return World
    if name == "ThrustAllocator":
        from usm_qp.control.allocation import ThrustAllocator

        return ThrustAllocator
    raise AttributeError(f"module 'usm_qp' has no attribute {name!r}")
