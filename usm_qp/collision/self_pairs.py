"""Self-collision distances: the robot's module capsules against each other (Coal).

The thesis guards the body against obstacles only (4.2.1); a snake can also coil into
itself. :class:`ModulePairs` is a Pinocchio GeometryModel of the module capsules (the
same capsules and placements as :class:`~usm_qp.collision.World`'s modules) with one
collision pair per guarded module pair; one ``pin.computeDistances`` call per tick gives
every pair's signed distance and witness points, and a compiled gather turns them into
rows with the distance Jacobian d_dot = n^T (J_p,a(p_a) - J_p,b(p_b)) zeta (both bodies
move). No obstacle world is needed.

Which pairs are guarded (``pairs=None``; docs/collision.md, "Self-collision"):

* two modules whose bodies are parent and child in the kinematic tree (Pinocchio's
  ``model.parents`` of their joints) meet at that joint, their capsules always overlap
  there: excluded ("joint neighbours");
* every other pair is guarded unless its capsules are closer than the safety distance
  at ``robot.neutral()`` (every joint at 0: the straight body). Such a pair touches
  before anything moves (on the Eely: module i and i + 2 across a 0.104 m joint module,
  whose 0.085 m capsule caps reach 0.066 m into each other), so no distance constraint
  can be met from the start and it is excluded ("within the safety distance when
  straight"). Named explicitly, such a pair is refused.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from usm_qp.checks import as_float
from usm_qp.collision import kernels
from usm_qp.collision.distances import SelfDistances, check_influence
from usm_qp.collision.pairs import _configure, placement_map, result_map
from usm_qp.collision.robot_geometry import RobotColliders
from usm_qp.errors import ModelError, StateError, UsmQpError
from usm_qp.kinematics import KinematicState, Robot


@dataclass(frozen=True)
class ExcludedPair:
    """A module pair the guard rule leaves out, why, and its straight distance [m]."""

    first: str
    second: str
    reason: str  # "joint neighbours" or "within the safety distance when straight"
    straight_distance: float  # [m] signed, at robot.neutral()


def _geometry(objects: list, pairs: Sequence[tuple[int, int]], tolerance: float):
    """A GeometryModel of ``objects`` with ``pairs`` as collision pairs, and its data
    (signed distances at GJK/EPA ``tolerance``, every pair active)."""
    model = pin.GeometryModel()
    for obj in objects:
        model.addGeometryObject(obj)
    for i, j in pairs:
        model.addCollisionPair(pin.CollisionPair(i, j))
    for obj in model.geometryObjects:
        obj.geometry.computeLocalAABB()  # for GJK's bounding-volume start (_configure)
    data = pin.GeometryData(model)
    for request in data.distanceRequests:
        _configure(request, tolerance)
    return model, data


def _straight_distances(robot: Robot, objects: list, tolerance: float) -> np.ndarray:
    """(n, n) signed distances [m] between every two module capsules at robot.neutral()."""
    n = len(objects)
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    model, data = _geometry(objects, pairs, tolerance)
    state = robot.state(robot.neutral())
    pin.updateGeometryPlacements(robot.model, state.data, model, data)
    pin.computeDistances(model, data)
    D = np.zeros((n, n))
    for (i, j), result in zip(pairs, data.distanceResults, strict=True):
        D[i, j] = D[j, i] = result.min_distance
    return D


def check_pairs(pairs, names: Sequence[str], what: str,
                error: type[UsmQpError] = ModelError) -> tuple[tuple[int, int], ...]:
    """Module index pairs (i < j, each once, in the order given) of a list of (module,
    module) names; ``error`` naming ``what`` for anything else."""
    index = {n: i for i, n in enumerate(names)}
    if isinstance(pairs, str | bytes) or not isinstance(pairs, Sequence):
        raise error(f"{what} must be a list of (module, module) name pairs, got {pairs!r}")
    out: dict[tuple[int, int], None] = {}
    for pair in pairs:
        if isinstance(pair, str | bytes) or not isinstance(pair, Sequence) or len(pair) != 2:
            raise error(f"{what}: each entry must be a (module, module) pair, got {pair!r}")
        for name in pair:
            if not isinstance(name, str) or name not in index:
                raise error(f"{what}: unknown module {name!r}; modules: {', '.join(names)}")
        i, j = sorted((index[pair[0]], index[pair[1]]))
        if i == j:
            raise error(f"{what}: a module cannot be paired with itself: {pair!r}")
        out[(i, j)] = None
    return tuple(out)


class ModulePairs:
    """Signed distances between the guarded module pairs of one robot (module capsules).

    ``pairs``: None for the rule of the module docstring, or an explicit list of
    (module, module) names (each pair stored in module order; a pair the rule excludes
    is refused). ``safety`` [m] is the distance a guarded pair must keep (the rule's
    threshold); ``tolerance`` Coal's GJK/EPA tolerance [m]. Bad arguments raise
    ``error`` (ModelError; a task passes TaskError) with messages that start with
    ``what``. ``pairs`` holds the guarded (first, second) names, ``pair_index[i, j]`` the
    position of pair (i, j) in it (-1 if unguarded), ``excluded`` the rule's exclusions.
    """

    def __init__(self, robot: Robot, pairs: Sequence[tuple[str, str]] | None = None,
                 safety: float = 0.0, tolerance: float = 1e-9, *,
                 error: type[UsmQpError] = ModelError, what: str = "ModulePairs:"):
        self.safety = as_float(safety, f"{what} safety", ge=0.0, error=error)
        tolerance = as_float(tolerance, f"{what} tolerance", gt=0.0, error=error)
        if not isinstance(robot, Robot):
            raise error(f"{what} robot must be a usm_qp.Robot, got {type(robot).__name__}")
        colliders = RobotColliders.from_robot(robot, "capsule")
        self.robot = robot
        self.names = colliders.module_names
        objects = list(colliders.geometry.geometryObjects)[colliders.n_caps:]
        straight = _straight_distances(robot, objects, tolerance)
        reasons = self._reasons(robot.model, [o.parentJoint for o in objects], straight)
        self.excluded = tuple(ExcludedPair(self.names[i], self.names[j], why, straight[i, j])
                              for (i, j), why in reasons.items())
        if pairs is None:
            chosen = [(i, j) for i in range(len(objects)) for j in range(i + 1, len(objects))
                      if (i, j) not in reasons]
        else:
            chosen = check_pairs(pairs, self.names, f"{what} pairs", error)
            for i, j in chosen:
                if (i, j) in reasons:
                    raise error(
                        f"{what} pairs: ({self.names[i]!r}, {self.names[j]!r}) cannot "
                        f"be guarded: {reasons[(i, j)]} (d = {straight[i, j]:.3f} m at the "
                        f"neutral configuration, safety {self.safety:g} m)")
        self.pairs = tuple((self.names[i], self.names[j]) for i, j in chosen)
        self.straight_distance = np.array([straight[i, j] for i, j in chosen])
        self._first = np.array([i for i, _ in chosen], dtype=np.int64)
        self._second = np.array([j for _, j in chosen], dtype=np.int64)
        self.pair_index = np.full((len(objects), len(objects)), -1, dtype=np.intp)
        self.pair_index[self._first, self._second] = np.arange(len(chosen))
        self._support = np.ascontiguousarray(colliders.support_mask[colliders.n_caps:])
        self._radius = np.ascontiguousarray(colliders.capsule[colliders.n_caps:, 1])
        self.model, self.data = _geometry(objects, chosen, tolerance)
        pin.updateGeometryPlacements(robot.model, robot.model.createData(), self.model,
                                     self.data)
        self._results = result_map(self.model, self.data, robot)
        self._placements = placement_map(self.data, len(objects))

    def _reasons(self, model: pin.Model, joints: list[int],
                 straight: np.ndarray) -> dict[tuple[int, int], str]:
        """Why each excluded pair (i, j), i < j, cannot be guarded (module docstring)."""
        reasons = {}
        for i in range(len(joints)):
            for j in range(i + 1, len(joints)):
                a, b = joints[i], joints[j]  # one module per body (docs/robot.md)
                if model.parents[a] == b or model.parents[b] == a:
                    reasons[(i, j)] = "joint neighbours"
                elif straight[i, j] < self.safety:
                    reasons[(i, j)] = "within the safety distance when straight"
        return reasons

    def distances(self, state: KinematicState, influence: float = np.inf) -> SelfDistances:
        """Every guarded pair with d < ``influence`` [m] at ``state`` (a KinematicState of
        this robot), with its distance Jacobian row (one Coal call for all pairs)."""
        if getattr(state, "robot", None) is not self.robot:
            raise StateError("ModulePairs.distances: state must be a KinematicState of the "
                             "robot these pairs were built for")
        return self.query(state, check_influence(influence, "ModulePairs.distances: influence"))

    def query(self, state: KinematicState, influence: float) -> SelfDistances:
        """:meth:`distances` without its argument checks, for a task's hot path (the
        caller guarantees a state of this robot and a positive float ``influence``)."""
        if not self.pairs:
            return SelfDistances(np.zeros((0, kernels.COLUMNS + self.robot.nv)), self.names)
        pin.updateGeometryPlacements(self.robot.model, state.data, self.model, self.data)
        pin.computeDistances(self.model, self.data)
        F = kernels.self_gather(self._result_rows(), self._first, self._second, influence,
                                state.joint_jacobians, self._support, self._placement_rows(),
                                self._radius)
        return SelfDistances(F, self.names)

    def _result_rows(self) -> np.ndarray:
        """(pairs, 7) [d, Coal normal, point on the first module]: the live map, or the
        per-result accessors when its layout could not be verified."""
        if self._results is not None:
            return self._results
        return np.array([[r.min_distance, *r.normal, *r.getNearestPoint1()]
                         for r in self.data.distanceResults])

    def _placement_rows(self) -> np.ndarray:
        """(modules, 12) [R column-major, t] world placements of the module capsules."""
        if self._placements is not None:
            return self._placements
        return np.array([np.concatenate([M.rotation.ravel(order="F"), M.translation])
                         for M in self.data.oMg])
