"""usm-qp: optimisation-based inverse kinematics and motion control of underwater
swimming manipulators (Hoffmann, NTNU 2018, and beyond)."""

from typing import TYPE_CHECKING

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
from usm_qp.resolutions import HQP, SRMTP, Fallback, LevelReport, Solution, WeightedQP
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
    "Fallback",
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
    "CollisionAvoidance",
    "SelfCollision",
    "VelocityDamper",
]

if TYPE_CHECKING:  # what _LAZY loads, for type checkers and the API reference
    from usm_qp.collision import World
    from usm_qp.control.allocation import ThrustAllocator
    from usm_qp.tasks.collision_avoidance import CollisionAvoidance, VelocityDamper
    from usm_qp.tasks.self_collision import SelfCollision

_LAZY = {  # loaded on first use: they pull in Coal and MuJoCo
    "World": "usm_qp.collision",
    "ThrustAllocator": "usm_qp.control.allocation",
    "CollisionAvoidance": "usm_qp.tasks.collision_avoidance",
    "VelocityDamper": "usm_qp.tasks.collision_avoidance",
    "SelfCollision": "usm_qp.tasks.self_collision",
}


def __getattr__(name: str):
    """The names of ``_LAZY`` load lazily (Coal and MuJoCo cost import time)."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'usm_qp' has no attribute {name!r}")
