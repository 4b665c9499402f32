"""Motion control (thesis ch. 3-4): the dynamic controller, M11 with added mass, thrust
allocation, and the controllers the closed loop calls (their protocol, diagnostics
included, is documented in :mod:`usm_qp.control.controllers`). Each component takes its
parameter object (``DynamicParams``, ``AllocationParams``, ``AvoidanceParams``, ...)."""

from usm_qp.control.added_mass import BaseInertia, added_mass_table, module_added_mass
from usm_qp.control.allocation import AllocationParams, AllocationResult, ThrustAllocator
from usm_qp.control.collision_avoidance import AvoidanceParams, CollisionAvoidanceController
from usm_qp.control.controllers import (
    BaseMatrices,
    Controller,
    ControlOutput,
    OpenLoopThrust,
    StationKeeping,
)
from usm_qp.control.dynamic import DynamicController, DynamicParams, PoseLoop, PoseParams
from usm_qp.control.path_following import ConfigurationParams, PathFollowing

__all__ = [
    "AllocationParams",
    "AllocationResult",
    "AvoidanceParams",
    "BaseInertia",
    "BaseMatrices",
    "CollisionAvoidanceController",
    "ConfigurationParams",
    "ControlOutput",
    "Controller",
    "DynamicController",
    "DynamicParams",
    "OpenLoopThrust",
    "PathFollowing",
    "PoseLoop",
    "PoseParams",
    "StationKeeping",
    "ThrustAllocator",
    "added_mass_table",
    "module_added_mass",
]
