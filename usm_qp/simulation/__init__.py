"""MuJoCo simulation of the USM: hydrodynamics, the simulator wrapper and the closed loop."""

from usm_qp.simulation.faults import ThrusterFault
from usm_qp.simulation.hydrodynamics import HydroModel, HydroParams
from usm_qp.simulation.simulator import Simulator, constant_current, table_current

__all__ = ["HydroModel", "HydroParams", "Simulator", "ThrusterFault", "constant_current",
           "table_current"]
