"""Guidance (thesis ch. 4): waypoint paths, 3D WLOS, configuration guidance law."""

from usm_qp.guidance.configuration import end_references
from usm_qp.guidance.los import GuidanceOutput, LineOfSightGuidance, desired_rotation, los_vector
from usm_qp.guidance.path import WaypointPath

__all__ = [
    "GuidanceOutput",
    "LineOfSightGuidance",
    "WaypointPath",
    "desired_rotation",
    "end_references",
    "los_vector",
]
