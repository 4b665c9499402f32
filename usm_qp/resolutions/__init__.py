"""Resolutions: a stack in, a reference zeta and per-level diagnostics out (SPEC 5)."""

from usm_qp.resolutions.base import LevelReport, Resolution, Solution
from usm_qp.resolutions.hqp import HQP
from usm_qp.resolutions.srmtp import SRMTP
from usm_qp.resolutions.weighted import WeightedQP

__all__ = ["HQP", "SRMTP", "LevelReport", "Resolution", "Solution", "WeightedQP"]
