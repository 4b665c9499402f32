"""Resolutions: a stack's rows in, a reference zeta and per-level diagnostics out."""

from usm_qp.resolutions.base import Degradation, LevelReport, Resolution, Solution
from usm_qp.resolutions.fallback import Fallback
from usm_qp.resolutions.hqp import HQP
from usm_qp.resolutions.srmtp import SRMTP
from usm_qp.resolutions.weighted import WeightedQP

__all__ = ["HQP", "SRMTP", "Degradation", "Fallback", "LevelReport", "Resolution",
           "Solution", "WeightedQP"]
