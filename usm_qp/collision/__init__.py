"""Collision geometry and signed distances on Coal (thesis 4.2; docs/collision.md).

:class:`World`: the robot's CAPs and modules against static obstacles;
:class:`ModulePairs`: the robot's modules against each other (self-collision).
"""

from usm_qp.collision.distances import Distance, Distances, SelfDistances
from usm_qp.collision.robot_geometry import RobotColliders
from usm_qp.collision.scene import Obstacle, ObstacleGeom, load_obstacles
from usm_qp.collision.self_pairs import ExcludedPair, ModulePairs
from usm_qp.collision.world import World

__all__ = [
    "Distance",
    "Distances",
    "ExcludedPair",
    "ModulePairs",
    "Obstacle",
    "ObstacleGeom",
    "RobotColliders",
    "SelfDistances",
    "World",
    "load_obstacles",
]
