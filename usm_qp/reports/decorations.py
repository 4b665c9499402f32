"""What the live viewer and the video draw on top of the MuJoCo scene, from one function.

The obstacles are the model's own geoms. On top of them, :class:`Decorations` adds

* the path: red line segments through the waypoints (path following, thesis fig. 4.1);
* the goal: a small green sphere (collision avoidance);
* around each CAP (thesis fig. 5.9) a translucent sphere of radius R_o, the distance the
  CA tasks keep to the obstacles (thesis eq. 4.19-4.20);
* from each CAP a line to its nearest obstacle point (Coal's witness point, the same
  query as the logged ``distance_cap_*`` series): yellow while the distance is at least
  R_o, red once it is closer;

and caption lines: the scenario's name and time, each CAP's distance, the path deviation.
:meth:`Decorations.measure` computes these from a configuration once and
:meth:`Decorations.draw` adds the geoms to any ``mujoco.MjvScene`` (the offscreen
renderer's scene, or the passive viewer's ``user_scn``), so the video and the viewer
show the same things.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from usm_qp.checks import as_matrix, as_optional_float, as_vector
from usm_qp.collision import World
from usm_qp.collision.distances import Distance
from usm_qp.errors import ParameterError
from usm_qp.guidance import WaypointPath
from usm_qp.kinematics import Robot

PATH_RGBA = np.array([0.9, 0.1, 0.1, 1.0], dtype=np.float32)
GOAL_RGBA = np.array([0.1, 0.85, 0.2, 0.9], dtype=np.float32)
CAP_RGBA = np.array([0.2, 0.6, 1.0, 0.22], dtype=np.float32)
FAR_RGBA = np.array([1.0, 0.85, 0.1, 1.0], dtype=np.float32)  # distance >= R_o
NEAR_RGBA = np.array([1.0, 0.15, 0.1, 1.0], dtype=np.float32)  # distance < R_o
PATH_WIDTH = 3.0  # [px]
DISTANCE_WIDTH = 2.0  # [px]
GOAL_RADIUS = 0.15  # [m]
_EYE = np.eye(3).ravel()


@dataclass(frozen=True)
class Overlay:
    """What :class:`Decorations` draws for one state: CAP positions [m] (world), their
    nearest-obstacle distances (Coal, thesis eq. 4.16), the path deviation [m] (None
    without a path) and the caption lines."""

    caps: dict[str, np.ndarray] = field(default_factory=dict)
    distances: dict[str, Distance] = field(default_factory=dict)
    deviation: float | None = None
    lines: tuple[str, ...] = ()


def _add(scene: mujoco.MjvScene, kind: int, rgba: np.ndarray, size=(0.0, 0.0, 0.0),
         pos=(0.0, 0.0, 0.0)) -> mujoco.MjvGeom | None:
    """A new geom at the end of ``scene`` (None when the scene is full)."""
    if scene.ngeom >= scene.maxgeom:
        return None
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, kind, np.asarray(size, dtype=float),
                        np.asarray(pos, dtype=float), _EYE, rgba)
    scene.ngeom += 1
    return geom


def add_line(scene: mujoco.MjvScene, a: np.ndarray, b: np.ndarray, rgba: np.ndarray,
             width: float) -> None:
    """A line of ``width`` pixels from ``a`` to ``b`` (world [m]) in ``scene``."""
    geom = _add(scene, mujoco.mjtGeom.mjGEOM_LINE, rgba)
    if geom is not None:
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, width,
                             np.asarray(a, dtype=float), np.asarray(b, dtype=float))


def add_path(scene: mujoco.MjvScene, waypoints: np.ndarray) -> None:
    """The path through ``waypoints`` (W x 3, world [m]) as red line segments."""
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        add_line(scene, a, b, PATH_RGBA, PATH_WIDTH)


def add_sphere(scene: mujoco.MjvScene, centre: np.ndarray, radius: float,
               rgba: np.ndarray) -> None:
    """A sphere of ``radius`` [m] at ``centre`` (world [m]) in ``scene``."""
    _add(scene, mujoco.mjtGeom.mjGEOM_SPHERE, rgba, (radius, radius, radius), centre)


@dataclass
class Decorations:
    """The path, the goal, the CAP spheres and distance lines of one run (module docstring).

    ``caps``: the CAP frames to draw (thesis fig. 5.9), measured against ``world``;
    ``radius``: R_o [m] of the CAP spheres (None: no spheres); ``waypoints``: the path
    (W x 3 [m]) whose deviation the captions give.
    """

    robot: Robot
    name: str = ""
    waypoints: np.ndarray | None = None
    world: World | None = None
    caps: tuple[str, ...] = ()
    radius: float | None = None
    goal: np.ndarray | None = None

    def __post_init__(self):
        if not isinstance(self.robot, Robot):
            raise ParameterError(f"Decorations: robot must be a usm_qp.Robot, got "
                                 f"{type(self.robot).__name__}")
        if not isinstance(self.name, str):
            raise ParameterError(f"Decorations: name must be text (the caption's title), "
                                 f"got {self.name!r}")
        if self.world is not None and not isinstance(self.world, World):
            raise ParameterError(f"Decorations: world must be a usm_qp.collision.World or "
                                 f"None, got {type(self.world).__name__}")
        if isinstance(self.caps, str) or not isinstance(self.caps, list | tuple) or not all(
                isinstance(c, str) for c in self.caps):
            raise ParameterError(f"Decorations: caps must be a list of CAP frame names, got "
                                 f"{self.caps!r}")
        self.caps = tuple(self.caps)
        if self.caps and not isinstance(self.world, World):
            raise ParameterError("Decorations: caps are measured against a World; give "
                                 "world=World.from_mjcf(scene)")
        for c in self.caps:
            self.robot.frame_id(c)  # FrameNotFound, listing the robot's frames
        self.radius = as_optional_float(self.radius, "Decorations: radius", gt=0.0)
        if self.goal is not None:
            self.goal = as_vector(self.goal, "Decorations: goal", 3)
        self._path = None
        if self.waypoints is not None:
            self.waypoints = as_matrix(self.waypoints, "Decorations: waypoints", (None, 3))
            self._path = WaypointPath(self.waypoints)

    @classmethod
    def for_scenario(cls, scenario, robot: Robot) -> Decorations:
        """What a scenario's run shows: the path of a path-following run; the goal, R_o
        and the CAPs against the scene's obstacles of a collision-avoidance run."""
        from usm_qp.scenarios.config import Scenario
        from usm_qp.scenarios.guided import build_world
        from usm_qp.scenarios.guided_metrics import plot_context
        from usm_qp.scenarios.runner import initial_configuration

        if not isinstance(scenario, Scenario):
            raise ParameterError(f"Decorations.for_scenario: scenario must be a Scenario "
                                 f"(load_scenario), got {type(scenario).__name__}")
        if not isinstance(robot, Robot):
            raise ParameterError(f"Decorations.for_scenario: robot must be a usm_qp.Robot, "
                                 f"got {type(robot).__name__}")
        context = plot_context(scenario, initial_configuration(robot, scenario))
        world = None
        if context["mode"] == "collision_avoidance":
            world = build_world(scenario)
        return cls(robot, scenario.name, waypoints=context.get("waypoints"), world=world,
                   caps=tuple(robot.cap_names) if world is not None else (),
                   radius=context.get("radius"), goal=context.get("goal"))

    def measure(self, q: np.ndarray, t: float) -> Overlay:
        """The overlay of configuration ``q`` (Pinocchio order) at time ``t`` [s]."""
        caps, distances, deviation = {}, {}, None
        if self.caps:
            state = self.robot.state(q)
            for c in self.caps:
                caps[c] = state.position(c)
                distances[c] = self.world.distance(state, c)
        if self._path is not None:
            deviation = float(self._path.distance(np.asarray(q[:3], dtype=float)))
        lines = [f"{self.name}  t = {t:6.1f} s".strip()]
        lines += [f"d({c}) = {d.distance:.2f} m" for c, d in distances.items()]
        if deviation is not None:
            lines.append(f"path deviation = {deviation:.3f} m")
        return Overlay(caps, distances, deviation, tuple(lines))

    def draw(self, scene: mujoco.MjvScene, overlay: Overlay) -> None:
        """Add the overlay's geoms to ``scene`` (after what it already holds)."""
        if self.waypoints is not None:
            add_path(scene, np.asarray(self.waypoints, dtype=float))
        if self.goal is not None:
            add_sphere(scene, self.goal, GOAL_RADIUS, GOAL_RGBA)
        for c, position in overlay.caps.items():
            if self.radius is not None:
                add_sphere(scene, position, self.radius, CAP_RGBA)
            d = overlay.distances[c]
            near = self.radius is not None and d.distance < self.radius
            add_line(scene, d.point_robot, d.point_obstacle, NEAR_RGBA if near else FAR_RGBA,
                     DISTANCE_WIDTH)
