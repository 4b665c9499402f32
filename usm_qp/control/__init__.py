"""Motion control (thesis ch. 3): the dynamic controller, M11 with added mass, thrust
allocation, and the controllers the closed loop calls."""

from usm_qp.control.added_mass import BaseInertia, added_mass_table, module_added_mass
from usm_qp.control.allocation import AllocationResult, ThrustAllocator
from usm_qp.control.controllers import ControlOutput, OpenLoopThrust, StationKeeping
from usm_qp.control.dynamic import DynamicController, PoseLoop

__all__ = [
    "AllocationResult",
    "BaseInertia",
    "ControlOutput",
    "DynamicController",
    "OpenLoopThrust",
    "PoseLoop",
    "StationKeeping",
    "ThrustAllocator",
    "added_mass_table",
    "module_added_mass",
]
