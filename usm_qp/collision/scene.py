"""Obstacles read from a scene MJCF as Coal shapes (thesis 4.2; docs/collision.md).

MuJoCo compiles the scene (defaults, classes, ``fromto``, Euler angles, includes and mesh
hulls are all MuJoCo's business); this module only picks out the obstacles and hands
their compiled sizes and world placements to Coal.

An **obstacle** is a static body whose name starts with ``obstacle_`` (every geom of that
body belongs to it: several geoms form one compound obstacle) or a worldbody geom whose
name starts with ``obstacle_``. Supported geom types: sphere, capsule, ellipsoid,
cylinder, box and mesh (a mesh is its convex hull, as MuJoCo collides it).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import coal
import mujoco
import numpy as np
import pinocchio as pin

from usm_qp.errors import ModelError

OBSTACLE_PREFIX = "obstacle_"
_G = mujoco.mjtGeom
SUPPORTED_TYPES = {
    int(_G.mjGEOM_SPHERE): "sphere",
    int(_G.mjGEOM_CAPSULE): "capsule",
    int(_G.mjGEOM_ELLIPSOID): "ellipsoid",
    int(_G.mjGEOM_CYLINDER): "cylinder",
    int(_G.mjGEOM_BOX): "box",
    int(_G.mjGEOM_MESH): "mesh",
}


@dataclass(frozen=True)
class ObstacleGeom:
    """One convex piece of an obstacle: a Coal shape at a fixed world placement."""

    name: str
    kind: str  # one of SUPPORTED_TYPES' values
    shape: coal.CollisionGeometry
    placement: pin.SE3  # world from geom
    aabb_lower: np.ndarray  # (3,) world-axes bounding box [m]
    aabb_upper: np.ndarray  # (3,)
    capsule: np.ndarray  # (7,) bounding capsule: axis ends a, b (world) [m], radius [m]


@dataclass(frozen=True)
class Obstacle:
    """A static obstacle: the union of its geoms (thesis 5.4.1's compound shapes)."""

    name: str
    geoms: tuple[ObstacleGeom, ...]


def _mesh_hull(model: mujoco.MjModel, mesh_id: int) -> coal.Convex:
    """The convex hull MuJoCo computed for a mesh (its collision shape) as a Coal Convex."""
    adr, num = model.mesh_vertadr[mesh_id], model.mesh_vertnum[mesh_id]
    vertices = np.asarray(model.mesh_vert[adr : adr + num], dtype=float)
    gadr = model.mesh_graphadr[mesh_id]
    if gadr >= 0:  # graph: nv, nf, edgeadr[nv], globalid[nv], edges[nv + 3nf], faces[3nf]
        nv, nf = int(model.mesh_graph[gadr]), int(model.mesh_graph[gadr + 1])
        start = gadr + 2 + 3 * nv + 3 * nf
        faces = np.asarray(model.mesh_graph[start : start + 3 * nf]).reshape(nf, 3)
    else:
        fadr, fnum = model.mesh_faceadr[mesh_id], model.mesh_facenum[mesh_id]
        faces = np.asarray(model.mesh_face[fadr : fadr + fnum])
    points = coal.StdVec_Vec3s()
    for v in vertices:
        points.append(v)
    triangles = coal.StdVec_Triangle()
    for f in faces:
        triangles.append(coal.Triangle(int(f[0]), int(f[1]), int(f[2])))
    return coal.Convex(points, triangles)


def _shape(model: mujoco.MjModel, geom_id: int, kind: str) -> coal.CollisionGeometry:
    """Coal shape of a compiled MuJoCo geom (MuJoCo sizes are half-sizes / radii)."""
    s = model.geom_size[geom_id]
    if kind == "sphere":
        return coal.Sphere(float(s[0]))
    if kind == "capsule":
        return coal.Capsule(float(s[0]), 2.0 * float(s[1]))
    if kind == "cylinder":
        return coal.Cylinder(float(s[0]), 2.0 * float(s[1]))
    if kind == "ellipsoid":
        return coal.Ellipsoid(float(s[0]), float(s[1]), float(s[2]))
    if kind == "box":
        return coal.Box(2.0 * float(s[0]), 2.0 * float(s[1]), 2.0 * float(s[2]))
    return _mesh_hull(model, int(model.geom_dataid[geom_id]))


def bounding_capsule(kind: str, size: np.ndarray, centre: np.ndarray, half: np.ndarray,
                     placement: pin.SE3) -> np.ndarray:
    """A capsule containing a geom, as [axis end a (3), end b (3), radius] in world [m].

    Cylinders, capsules and spheres are their own axis and radius (the capsule of a
    cylinder adds only its end caps); an ellipsoid's axis is its longest semi-axis, its
    radius the longer other one; a box or mesh hull uses its local bounding box (the
    longest side as axis, the half-diagonal of the other two as radius). The broad phase
    tests capsule against capsule, a segment-segment distance, so that pairs beside a
    long cylinder are kept only when they truly are within the influence distance.
    """
    if kind in ("cylinder", "capsule", "sphere"):
        axis, h, r = np.array([0.0, 0.0, 1.0]), (0.0 if kind == "sphere" else size[1]), size[0]
        centre = np.zeros(3)
    elif kind == "ellipsoid":
        j = int(np.argmax(size[:3]))
        axis, h, r = np.eye(3)[j], size[j], float(np.delete(size[:3], j).max())
        centre = np.zeros(3)
    else:  # box, mesh: the local bounding box (centre, half sizes)
        j = int(np.argmax(half))
        axis, h, r = np.eye(3)[j], half[j], float(np.linalg.norm(np.delete(half, j)))
    a = placement.act(centre + h * axis)
    b = placement.act(centre - h * axis)
    return np.concatenate([a, b, [float(r)]])


def _obstacle_of(model: mujoco.MjModel, geom_id: int) -> str | None:
    """Name of the obstacle a geom belongs to, or None for a non-obstacle geom."""
    body = int(model.geom_bodyid[geom_id])
    body_name = model.body(body).name
    if body != 0 and body_name.startswith(OBSTACLE_PREFIX):
        return body_name
    geom_name = model.geom(geom_id).name
    if body == 0 and geom_name.startswith(OBSTACLE_PREFIX):
        return geom_name
    return None


def load_obstacles(path: str | Path) -> list[Obstacle]:
    """Every obstacle of a scene MJCF, in file order; ModelError naming the file or geom."""
    if not isinstance(path, str | Path):
        raise ModelError(f"load_obstacles: path must be a scene file path, got {path!r}")
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: scene file not found")
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as e:  # MuJoCo reports XML and compile errors as ValueError
        raise ModelError(f"{path}: MuJoCo cannot compile this scene ({e})") from e
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    groups: dict[str, list[ObstacleGeom]] = {}
    for g in range(model.ngeom):
        owner = _obstacle_of(model, g)
        if owner is None:
            continue
        geom_name = model.geom(g).name or f"{owner}_geom{g}"
        kind = SUPPORTED_TYPES.get(int(model.geom_type[g]))
        if kind is None:
            type_name = mujoco.mjtGeom(int(model.geom_type[g])).name.removeprefix("mjGEOM_")
            raise ModelError(
                f"{path}: obstacle geom {geom_name!r} has unsupported type "
                f"{type_name.lower()!r}; supported: {', '.join(SUPPORTED_TYPES.values())}"
            )
        if model.body_weldid[model.geom_bodyid[g]] != 0:
            raise ModelError(f"{path}: obstacle {owner!r} moves (a joint above it); "
                             "obstacles must be static")
        R = data.geom_xmat[g].reshape(3, 3).copy()
        placement = pin.SE3(R, data.geom_xpos[g].copy())
        centre_local, half_local = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        centre = placement.act(centre_local)
        half = np.abs(R) @ half_local
        capsule = bounding_capsule(kind, model.geom_size[g], centre_local, half_local,
                                   placement)
        groups.setdefault(owner, []).append(
            ObstacleGeom(geom_name, kind, _shape(model, g, kind), placement,
                         centre - half, centre + half, capsule)
        )
    if not groups:
        raise ModelError(
            f"{path}: no obstacles (bodies or worldbody geoms named '{OBSTACLE_PREFIX}*')"
        )
    return [Obstacle(name, tuple(geoms)) for name, geoms in groups.items()]
