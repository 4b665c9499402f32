"""Guidance (thesis ch. 4): waypoint paths, 3D WLOS, configuration guidance law."""

from usm_qp.guidance.configuration import end_references
from usm_qp.guidance.library import PathParams, docking_spiral, waypoint_course
from usm_qp.guidance.los import (
    GuidanceOutput,
    GuidanceParams,
    GuidanceWarning,
    LineOfSightGuidance,
    desired_rotation,
    los_vector,
    segment_switch_distances,
    switch_distance_bounds,
)
from usm_qp.guidance.path import WaypointPath

__all__ = [
    "GuidanceOutput",
    "GuidanceParams",
    "GuidanceWarning",
    "LineOfSightGuidance",
    "PathParams",
    "WaypointPath",
    "desired_rotation",
    "docking_spiral",
    "end_references",
    "los_vector",
    "segment_switch_distances",
    "switch_distance_bounds",
    "waypoint_course",
]
