"""Kinematics of the USM on Pinocchio: the robot model, its per-tick state, MuJoCo bridges."""

from usm_qp.kinematics.robot import REQUIRED_SITES, KinematicState, Robot

__all__ = ["REQUIRED_SITES", "KinematicState", "Robot"]
