"""Kinematics of the USM on Pinocchio: the robot model, its per-tick state, its MJCF
contract (layout), MuJoCo bridges."""

from usm_qp.kinematics.layout import CAP_ROLES, ROLES, Module
from usm_qp.kinematics.robot import KinematicState, Robot

__all__ = ["CAP_ROLES", "ROLES", "KinematicState", "Module", "Robot"]
