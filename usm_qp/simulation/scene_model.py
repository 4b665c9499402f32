"""The MuJoCo model a run simulates: the robot alone, or the robot with a scene's obstacles.

A scene is either

* **a scene that includes the robot** (``<include file="../eely.xml"/>`` and obstacles):
  MuJoCo compiles it as it is, after a check that the robot inside it is the scenario's
  robot: every body, joint, geom, site and actuator of the robot file, compiled alone,
  must be in the scene with the same numeric attributes, and the scene may hold no other
  moving body, joint or actuator. Otherwise the simulation would move one robot while the
  controller and the hydrodynamics use another, so it is refused with one ModelError; or
* **an obstacle-only scene** (no joint, no actuator): the obstacles are attached to the
  robot's own model (``mujoco.MjSpec.attach``, names prefixed ``scene/``), keeping the
  robot file's options; each file keeps its own compiler settings (angle units, ...).
  So one scene (or one Monte-Carlo world) serves every robot.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from usm_qp.errors import ModelError
from usm_qp.kinematics.layout import compile_mjcf

SCENE_PREFIX = "scene/"  # obstacles of an obstacle-only scene, in the composed model
_O = mujoco.mjtObj
_BODY = ("pos", "quat", "ipos", "iquat", "mass", "inertia")
_JOINT = ("type", "pos", "axis", "range", "limited", "stiffness")
_DOF = ("damping", "armature", "frictionloss")
_GEOM = ("type", "size", "pos", "quat", "contype", "conaffinity", "condim", "friction")
_SITE = ("pos", "quat")
_ACTUATOR = ("trntype", "gear", "ctrllimited", "ctrlrange", "forcelimited", "forcerange",
             "gaintype", "gainprm", "biastype", "biasprm", "dyntype", "dynprm")


def _name(mj, obj, i: int) -> str:
    return mujoco.mj_id2name(mj, obj, i) or ""


def _attributes(mj, prefix: str, i, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    return {n: np.atleast_1d(np.asarray(getattr(mj, f"{prefix}_{n}")[i], dtype=float))
            for n in names}


def _show(value) -> str | list:
    return value if isinstance(value, str) else np.round(value, 6).tolist()


def _robot_parts(mj) -> dict[str, dict[str, np.ndarray | str]]:
    """The moving part of a model (bodies welded to a free joint's tree, their joints,
    geoms and sites, and every actuator), keyed by kind and name, with their numbers."""
    parts: dict[str, dict] = {}
    moving = [b for b in range(1, mj.nbody) if mj.body_weldid[b] != 0]
    for b in moving:
        name = _name(mj, _O.mjOBJ_BODY, b) or f"#{b}"
        parts[f"body {name!r}"] = {"parent": _name(mj, _O.mjOBJ_BODY, mj.body_parentid[b]),
                                   **_attributes(mj, "body", b, _BODY)}
    for j in range(mj.njnt):
        name = _name(mj, _O.mjOBJ_JOINT, j) or f"#{j}"
        dofs = slice(mj.jnt_dofadr[j], mj.jnt_dofadr[j] + (6 if mj.jnt_type[j] == 0 else 1))
        parts[f"joint {name!r}"] = {"body": _name(mj, _O.mjOBJ_BODY, mj.jnt_bodyid[j]),
                                    **_attributes(mj, "jnt", j, _JOINT),
                                    **_attributes(mj, "dof", dofs, _DOF)}
    for kind, obj, count, prefix, names in (("geom", _O.mjOBJ_GEOM, mj.ngeom, "geom", _GEOM),
                                            ("site", _O.mjOBJ_SITE, mj.nsite, "site", _SITE)):
        body_of = getattr(mj, f"{prefix}_bodyid")
        unnamed: dict[int, int] = {}
        for i in range(count):
            b = int(body_of[i])
            if b not in moving:
                continue
            name = _name(mj, obj, i)
            if not name:
                unnamed[b] = unnamed.get(b, 0) + 1
                name = f"{_name(mj, _O.mjOBJ_BODY, b)}#{unnamed[b]}"
            parts[f"{kind} {name!r}"] = _attributes(mj, prefix, i, names)
    for a in range(mj.nu):
        target_obj = _O.mjOBJ_SITE if mj.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_SITE \
            else _O.mjOBJ_JOINT
        parts[f"actuator #{a} {_name(mj, _O.mjOBJ_ACTUATOR, a)!r}"] = {
            "target": _name(mj, target_obj, int(mj.actuator_trnid[a, 0])),
            **_attributes(mj, "actuator", a, _ACTUATOR)}
    return parts


def robot_difference(robot_model: mujoco.MjModel, scene_model: mujoco.MjModel) -> str | None:
    """The first difference between a robot file's model and the robot inside a scene's
    model (a sentence), or None when the scene's robot is the robot file's."""
    mine, theirs = _robot_parts(robot_model), _robot_parts(scene_model)
    for key, values in mine.items():
        if key not in theirs:
            return f"the scene has no {key}"
        for attr, value in values.items():
            other = theirs[key][attr]
            same = (value == other if isinstance(value, str) else
                    value.shape == other.shape and np.allclose(value, other, rtol=1e-9,
                                                               atol=1e-12))
            if not same:
                return (f"{key} {attr}: {_show(other)} in the scene, {_show(value)} in the "
                        "robot file")
    extra = [k for k in theirs if k not in mine]
    if extra:
        return f"the scene holds {extra[0]}, which the robot file does not (another robot?)"
    return None


def compose(robot_path: Path, scene_path: Path) -> mujoco.MjModel:
    """The robot file's model with an obstacle-only scene's bodies and geoms attached."""
    robot = mujoco.MjSpec.from_file(str(robot_path))
    scene = mujoco.MjSpec.from_file(str(scene_path))
    for attr in (a for a in dir(robot.option) if not a.startswith("_")):
        setattr(scene.option, attr, getattr(robot.option, attr))  # the robot's physics
    robot.attach(scene, prefix=SCENE_PREFIX, frame=robot.worldbody.add_frame())
    try:
        return robot.compile()
    except ValueError as e:
        raise ModelError(f"{scene_path}: cannot attach this scene to {robot_path} ({e})") from e


def simulation_model(robot, scene: str | Path | None = None) -> mujoco.MjModel:
    """The MuJoCo model of ``robot`` (a :class:`~usm_qp.kinematics.Robot`, or the path of
    its MJCF) in ``scene``.

    No scene: the robot file. A scene that includes a robot: that scene, if its robot is
    ``robot``'s (else ModelError naming the first difference). An obstacle-only scene:
    the robot with the scene's obstacles attached (see the module docstring).
    """
    path = getattr(robot, "path", robot)
    if not isinstance(path, str | Path):
        raise ModelError(f"simulation_model: robot must be a usm_qp.Robot or its MJCF path, "
                         f"got {robot!r}")
    path = Path(path)
    robot_model = compile_mjcf(path, "robot")
    if scene is None:
        return robot_model
    if not isinstance(scene, str | Path):
        raise ModelError(f"simulation_model: scene must be a scene file path or None, got "
                         f"{scene!r}")
    scene = Path(scene)
    scene_model = compile_mjcf(scene, "scene")
    if scene_model.njnt == 0 and scene_model.nu == 0:
        return compose(path, scene)
    why = robot_difference(robot_model, scene_model)
    if why is not None:
        raise ModelError(f"{scene}: its robot is not the scenario's robot {path.name} "
                         f"({why}); include {path.name} or use an obstacle-only scene")
    return scene_model
