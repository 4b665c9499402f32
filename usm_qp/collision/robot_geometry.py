"""The robot's collision geometry: CAP points (thesis 4.2.1) and module capsules.

Each collider is a Coal shape rigidly attached to a Pinocchio joint. CAPs (the robot's
``cap_names``: the roles cap_e, cap_b, cap_r, thesis fig. 5.9) are spheres of radius 0
(points); modules take the MJCF cylinders' (or capsules') radius and half-length
(``robot.geometry``) and MuJoCo's compiled orientation,
by default swept into capsules of the same radius and half-length (strictly convex, so
witness points move smoothly; they cover the cylinder). Placements come from one
``pin.updateGeometryPlacements`` call per tick.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import coal
import mujoco
import numpy as np
import pinocchio as pin

from usm_qp.checks import as_choice
from usm_qp.errors import ModelError
from usm_qp.kinematics import Robot

ModuleShape = Literal["capsule", "cylinder"]


def _module_placement(mj: mujoco.MjModel, src: pin.GeometryObject) -> pin.SE3:
    """A module geom's placement in its body frame, as MuJoCo compiles it.

    Pinocchio 4.1.0's MJCF reader drops a geom orientation inherited from a default
    class (``zaxis="1 0 0"`` in eely.xml), leaving the module cylinders along body z;
    MuJoCo's compiled ``geom_quat`` is the MJCF's meaning, so it is taken from there.
    """
    try:
        g = mj.geom(src.name)
    except KeyError as e:
        raise ModelError(f"module geom {src.name!r} missing from MuJoCo's model") from e
    w, x, y, z = (float(v) for v in g.quat)
    placement = pin.SE3(pin.Quaternion(w, x, y, z).toRotationMatrix(), g.pos.copy())
    if not np.allclose(placement.translation, src.placement.translation, atol=1e-9):
        raise ModelError(f"module geom {src.name!r}: MuJoCo and Pinocchio place it apart")
    return placement


@dataclass(frozen=True)
class RobotColliders:
    """The collision geometry of one robot (description only; no per-tick data).

    ``names[i]`` is collider i (CAP site names, then module names); ``geometry`` is a
    Pinocchio GeometryModel holding them in the same order; ``bound_radius[i]`` [m] bounds
    collider i around its placement origin and ``capsule[i]`` = [half-length along its
    local z, radius] [m] is a capsule containing it (both for the broad phase; a CAP is
    [0, 0], a module capsule itself, a module cylinder its swept capsule);
    ``support_mask[i]`` marks the columns of zeta that move it (the joints from the base
    to its body). The first ``n_caps`` colliders are the CAPs, the rest the modules.
    """

    robot: object  # usm_qp.Robot
    names: tuple[str, ...]
    geometry: pin.GeometryModel
    bound_radius: np.ndarray  # (k,) [m]
    capsule: np.ndarray  # (k, 2) [half-length, radius] [m]
    support_mask: np.ndarray  # (k, nv) float 0/1
    index: dict
    n_caps: int = 0

    @property
    def module_names(self) -> tuple[str, ...]:
        """The module colliders' names (after the CAPs), in ``robot.modules`` order."""
        return self.names[self.n_caps:]

    @classmethod
    def from_robot(cls, robot, module_shape: ModuleShape = "capsule") -> RobotColliders:
        """CAP points (``robot.cap_names``) and one capsule or cylinder per module."""
        as_choice(module_shape, "RobotColliders: module_shape", ("capsule", "cylinder"),
                  error=ModelError)
        if not isinstance(robot, Robot):
            raise ModelError(f"RobotColliders: robot must be a usm_qp.Robot, got "
                             f"{type(robot).__name__}")
        model = robot.model
        gm = pin.GeometryModel()
        names, radii, capsules = [], [], []
        for name in robot.cap_names:
            frame = model.frames[robot.frame_id(name)]
            gm.addGeometryObject(pin.GeometryObject(name, frame.parentJoint, frame.placement,
                                                    coal.Sphere(0.0)))
            names.append(name)
            radii.append(0.0)
            capsules.append((0.0, 0.0))
        n_caps = len(names)
        by_name = {o.name: o for o in robot.geometry.geometryObjects}
        mj = mujoco.MjModel.from_xml_path(str(robot.path))
        for module in robot.modules:
            src = by_name[module.name]
            r, h = float(src.geometry.radius), float(src.geometry.halfLength)
            shape = coal.Capsule(r, 2 * h) if module_shape == "capsule" else coal.Cylinder(r, 2 * h)
            gm.addGeometryObject(pin.GeometryObject(module.name, src.parentJoint,
                                                    _module_placement(mj, src), shape))
            names.append(module.name)
            radii.append(float(np.hypot(r, h)) if module_shape == "cylinder" else r + h)
            capsules.append((h, r))
        if not names:
            raise ModelError(f"{robot.path}: no CAP sites and no module geoms")
        mask = np.zeros((len(names), robot.nv))
        for i, obj in enumerate(gm.geometryObjects):
            for j in model.supports[obj.parentJoint]:
                if j > 0:
                    jm = model.joints[j]
                    mask[i, jm.idx_v : jm.idx_v + jm.nv] = 1.0
        return cls(robot, tuple(names), gm, np.array(radii), np.array(capsules), mask,
                   {n: i for i, n in enumerate(names)}, n_caps)

    def create_data(self) -> pin.GeometryData:
        """A fresh workspace for the placements (model apart from data)."""
        return pin.GeometryData(self.geometry)

    def collider_index(self, name: str) -> int:
        """Index of a collider; ModelError listing the valid names."""
        try:
            return self.index[name]
        except (KeyError, TypeError):
            raise ModelError(
                f"unknown robot geometry {name!r}; valid: {', '.join(self.names)}"
            ) from None
