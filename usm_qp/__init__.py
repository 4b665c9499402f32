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

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_ROBOT",
    "ROBOTS_DIR",
    "ConfigError",
    "FrameNotFound",
    "KinematicState",
    "ModelError",
    "Robot",
    "SolverNotFound",
    "TaskError",
    "UsmQpError",
]
