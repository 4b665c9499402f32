"""Collision geometry and signed distances on Coal (SPEC section 6, thesis 4.2)."""

from usm_qp.collision.robot_geometry import RobotColliders
from usm_qp.collision.scene import Obstacle, ObstacleGeom, load_obstacles
from usm_qp.collision.world import Distance, Distances, World

__all__ = [
    "Distance",
    "Distances",
    "Obstacle",
    "ObstacleGeom",
    "RobotColliders",
    "World",
    "load_obstacles",
]
