"""Result records of the collision queries: one table row per pair (thesis 4.2.1).

:class:`Distances` holds the (robot geometry, obstacle) rows of
:meth:`usm_qp.collision.World.distances`, :class:`SelfDistances` the (module, module)
rows of :meth:`usm_qp.collision.ModulePairs.distances`. Both are views of one array
``F`` (k, 12 + nv) that a compiled gather writes: [index of the first body, index of the
second, d, point on the first (3), unit normal second -> first (3), point on the second
(3), distance Jacobian row (nv)], with ``point_first = point_second + d normal`` and
``d_dot = J zeta``.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from usm_qp.checks import as_int
from usm_qp.collision import kernels
from usm_qp.errors import ModelError, StateError


def check_influence(value, what: str = "influence distance") -> float:
    """The influence distance d_i [m] as a float; ModelError unless positive (inf allowed)."""
    if type(value) is not float and (not isinstance(value, numbers.Real)
                                     or isinstance(value, bool | np.bool_)):
        raise ModelError(f"{what} must be a number, got {value!r}")
    if not value > 0.0:  # NaN fails too
        raise ModelError(f"{what} must be positive, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Distance:
    """One robot geometry against one obstacle: signed distance, witness points (thesis 4.2.1)."""

    geometry: str  # robot collider: CAP site or module name
    obstacle: str
    distance: float  # [m], negative when penetrating
    point_robot: np.ndarray  # (3,) world [m]
    point_obstacle: np.ndarray  # (3,) world [m]
    normal: np.ndarray  # (3,) unit, obstacle -> robot
    J: np.ndarray | None = None  # (nv,) d_dot = J zeta at the state it was computed at


def _named(names: list[str], index: np.ndarray) -> tuple[str, ...]:
    return tuple([names[i] for i in index.tolist()])


class Distances:
    """Every (robot geometry, obstacle) pair closer than the influence distance.

    Row i: ``geometries[i]`` against ``obstacles[i]``; ``J[i]`` is the distance Jacobian
    row n_i^T J_p(point_robot_i) (nv,), so ``d_dot = J zeta``. All fields are views of
    one array ``F`` (k, 12 + nv) = [collider, obstacle, d, point_robot, normal,
    point_obstacle, J] as the compiled gather writes it; the collider and obstacle indices
    (``collider_index``, ``obstacle_index``) and name tuples are built when first read (a
    control loop reads only ``distance`` and ``J``).
    """

    __slots__ = ("F", "_names", "_index", "_geometries", "_obstacles")

    def __init__(self, F: np.ndarray, names: tuple[list[str], list[str]]):
        self.F = F
        self._names = names  # (collider names, obstacle names) of the world
        self._index = self._geometries = self._obstacles = None

    @property
    def distance(self) -> np.ndarray:
        """(k,) signed distances [m], negative when penetrating."""
        return self.F[:, 2]

    @property
    def point_robot(self) -> np.ndarray:
        """(k, 3) robot witness points, world [m]."""
        return self.F[:, 3:6]

    @property
    def normal(self) -> np.ndarray:
        """(k, 3) unit normals, obstacle -> robot."""
        return self.F[:, 6:9]

    @property
    def point_obstacle(self) -> np.ndarray:
        """(k, 3) obstacle witness points, world [m] (point_robot - d normal)."""
        return self.F[:, 9:12]

    @property
    def J(self) -> np.ndarray:
        """(k, nv) distance Jacobian rows, d_dot = J zeta."""
        return self.F[:, kernels.COLUMNS:]

    def _indices(self) -> np.ndarray:
        if self._index is None:
            self._index = self.F[:, :2].astype(np.intp)
        return self._index

    @property
    def collider_index(self) -> np.ndarray:
        """(k,) index of each row's robot collider (``World.colliders(robot).names``)."""
        return self._indices()[:, 0]

    @property
    def obstacle_index(self) -> np.ndarray:
        """(k,) index of each row's obstacle (``World.obstacles``)."""
        return self._indices()[:, 1]

    @property
    def geometries(self) -> tuple[str, ...]:
        """Robot collider (CAP site or module name) of each row."""
        if self._geometries is None:
            self._geometries = _named(self._names[0], self.collider_index)
        return self._geometries

    @property
    def obstacles(self) -> tuple[str, ...]:
        """Obstacle name of each row."""
        if self._obstacles is None:
            self._obstacles = _named(self._names[1], self.obstacle_index)
        return self._obstacles

    def __len__(self) -> int:
        return self.F.shape[0]

    def __iter__(self):
        return (self.item(i) for i in range(len(self)))

    def item(self, i: int) -> Distance:
        """Row i as a :class:`Distance` (0 <= i < len)."""
        i = as_int(i, "Distances.item: i (a row)", ge=0, lt=len(self), error=StateError)
        return Distance(self.geometries[i], self.obstacles[i], float(self.distance[i]),
                        self.point_robot[i], self.point_obstacle[i], self.normal[i],
                        self.J[i])


class SelfDistances:
    """Every module pair of :class:`~usm_qp.collision.ModulePairs` closer than the
    influence distance: signed distances between two moving bodies.

    Row i: ``first[i]`` against ``second[i]`` (module names); ``normal[i]`` points from
    the second module's witness point to the first's (the direction that increases d
    when the first module moves along it), ``point_first = point_second + d normal``;
    ``J[i]`` is n^T (J_p,first(point_first) - J_p,second(point_second)) (nv,), so
    ``d_dot = J zeta`` (zero on the joints both modules share, the base included).
    """

    __slots__ = ("F", "_names", "_index")

    def __init__(self, F: np.ndarray, names: tuple[str, ...]):
        self.F = F
        self._names = names  # the module names of the ModulePairs
        self._index = None

    @property
    def distance(self) -> np.ndarray:
        """(k,) signed distances [m], negative when penetrating."""
        return self.F[:, 2]

    @property
    def point_first(self) -> np.ndarray:
        """(k, 3) witness points on the first module, world [m]."""
        return self.F[:, 3:6]

    @property
    def normal(self) -> np.ndarray:
        """(k, 3) unit normals, second module -> first."""
        return self.F[:, 6:9]

    @property
    def point_second(self) -> np.ndarray:
        """(k, 3) witness points on the second module, world [m]."""
        return self.F[:, 9:12]

    @property
    def J(self) -> np.ndarray:
        """(k, nv) distance Jacobian rows, d_dot = J zeta."""
        return self.F[:, kernels.COLUMNS:]

    @property
    def pair_index(self) -> np.ndarray:
        """(k, 2) module indices (into ``ModulePairs.names``) of each row."""
        if self._index is None:
            self._index = self.F[:, :2].astype(np.intp)
        return self._index

    @property
    def first(self) -> tuple[str, ...]:
        """First module of each row."""
        return _named(list(self._names), self.pair_index[:, 0])

    @property
    def second(self) -> tuple[str, ...]:
        """Second module of each row."""
        return _named(list(self._names), self.pair_index[:, 1])

    @property
    def pairs(self) -> tuple[tuple[str, str], ...]:
        """(first, second) module names of each row."""
        return tuple(zip(self.first, self.second, strict=True))

    def __len__(self) -> int:
        return self.F.shape[0]
