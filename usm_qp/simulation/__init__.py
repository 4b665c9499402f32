"""MuJoCo simulation of the USM: hydrodynamics, the simulator wrapper, the model of a robot
in a scene, and the closed loop."""

from usm_qp.simulation.faults import ThrusterFault
from usm_qp.simulation.hydrodynamics import HydroModel, HydroParams
from usm_qp.simulation.scene_model import simulation_model
from usm_qp.simulation.simulator import (
    BuoyancyWarning,
    Simulator,
    constant_current,
    table_current,
)

__all__ = ["BuoyancyWarning", "HydroModel", "HydroParams", "Simulator", "ThrusterFault",
           "constant_current", "simulation_model", "table_current"]
