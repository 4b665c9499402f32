"""The USM contract of an MJCF file, read and checked on MuJoCo's compiled model.

docs/robot.md states the contract; :class:`MjcfReader` (tree, roles, modules) and
:mod:`usm_qp.kinematics.contract` (actuators, and the whole :func:`read_layout`) enforce
it, one :class:`ModelError` per violation, naming the element. In short:

* **tree**: one free joint, on a child of the world (the root module, which carries the
  base frame); every body below it is a module with exactly one hinge joint; the tree is
  a serial chain: the root has at most two child chains (the front chain, which ends at
  the ``end_effector`` site's body, and the rear chain, which ends at the ``rear``
  site's body), every other body at most one child;
* **modules**: each module body is named and has exactly one named collision geom (a
  geom that collides: ``contype`` or ``conaffinity`` non-zero), a cylinder or capsule
  along the body's x axis; modules are numbered tail -> front (rear chain from its
  tail, root, front chain); a module's displaced volume is
  ``<custom><numeric name="volume_BODY" data="V"/></custom>`` [m^3] when given, else
  its collision geom's volume;
* **actuators**, in any order: a thruster is a ``<motor>`` (gain 1, no bias, no
  dynamics) on a named site (``trntype`` site, no ``refsite``), thrusting along its
  ``gear`` [force; torque] in the site frame, limited by ``ctrlrange`` and/or
  ``forcerange`` (a range that contains 0); a servo is a ``<position>`` actuator on a
  hinge joint; every hinge has exactly one servo; no other actuator;
* **roles**: ``base``, ``end_effector``, ``rear`` and the thesis' collision-avoidance
  points ``cap_e``, ``cap_b``, ``cap_r`` (fig. 5.9) are sites, by default the sites of
  those names, else mapped with ``frames={role: site}``; the CAPs default to the end
  effector, base and rear sites; ``base`` sits on the root body.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from usm_qp.errors import ModelError

ROLES = ("base", "end_effector", "rear", "cap_e", "cap_b", "cap_r")
CAP_ROLES = ("cap_e", "cap_b", "cap_r")
CAP_DEFAULTS = {"cap_e": "end_effector", "cap_b": "base", "cap_r": "rear"}
VOLUME_PREFIX = "volume_"  # <numeric name="volume_BODY" data="V [m^3]"/>


@dataclass(frozen=True)
class Module:
    """One rigid module of the USM: its body, joint, collision geom and hydrostatics.

    ``index`` counts tail -> front; ``name`` is the collision geom's name (the
    collider's name); ``body`` (= ``joint_frame``, its Pinocchio body frame) carries it;
    ``parent`` is the index of the module it hangs from in the tree (None for the root);
    ``joint`` the hinge joining it to its parent; ``volume`` the displaced volume [m^3].
    """

    index: int
    name: str
    joint_frame: str  # name of the body frame in Pinocchio (the body's name)
    length: float  # [m], the geom's length along the body x axis (cylindrical part)
    radius: float  # [m]
    mass: float  # [kg]
    body: str = ""
    parent: int | None = None
    joint: str | None = None
    volume: float = 0.0  # [m^3]
    shape: str = "cylinder"  # "cylinder" or "capsule"


@dataclass(frozen=True)
class Thrusters:
    """The site-attached motor actuators, in actuator order (thesis eq. 3.10-3.12)."""

    sites: tuple[str, ...]  # the thruster frames
    actuators: tuple[str, ...]  # actuator names ("" when unnamed)
    actuator_ids: np.ndarray  # (m,) int
    gear: np.ndarray  # (m, 6) [force; torque] per unit control, in the site frame
    lower: np.ndarray  # (m,) [N]
    upper: np.ndarray  # (m,) [N]


@dataclass(frozen=True)
class Layout:
    """What the contract says about one MJCF: modules, thrusters, servos, roles."""

    modules: tuple[Module, ...]  # tail -> front
    rear_modules: tuple[str, ...]  # names of the modules behind the root, tail first
    thrusters: Thrusters
    servo_ids: dict[str, int]  # hinge joint name -> its position actuator's id
    roles: dict[str, str]  # role -> site name


def element_name(mj, obj, i: int) -> str:
    """The name of MuJoCo element ``i`` of type ``obj`` ("" when unnamed)."""
    import mujoco

    return mujoco.mj_id2name(mj, obj, i) or ""


def compile_mjcf(path: Path, what: str = "robot"):
    """MuJoCo's compiled model of an MJCF file (``what``: "robot", "scene"); ModelError
    when it is missing or does not compile."""
    import mujoco

    if not Path(path).is_file():
        raise ModelError(f"{path}: {what} file not found")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as e:  # MuJoCo reports XML and compile errors as ValueError
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ModelError(f"{path}: MuJoCo cannot compile this {what}, malformed or invalid "
                         f"MJCF ({first})") from e


class MjcfReader:
    """The checks of the contract on one compiled model; each raises one ModelError."""

    def __init__(self, mj, path: Path):
        import mujoco

        self.mj, self.path, self.m = mj, path, mujoco
        self.body_names = [element_name(mj, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(mj.nbody)]
        self.site_names = [element_name(mj, mujoco.mjtObj.mjOBJ_SITE, s) for s in range(mj.nsite)]

    def fail(self, message: str):
        raise ModelError(f"{self.path}: {message}")

    def body_label(self, b: int) -> str:
        return repr(self.body_names[b]) if self.body_names[b] else f"#{b} (unnamed)"

    # -- tree --------------------------------------------------------------------
    def root(self) -> int:
        jt = self.m.mjtJoint
        free = [j for j in range(self.mj.njnt) if int(self.mj.jnt_type[j]) == int(jt.mjJNT_FREE)]
        if len(free) != 1:
            self.fail(f"a USM has exactly one free joint (on its root module), found "
                      f"{len(free)}")
        root = int(self.mj.jnt_bodyid[free[0]])
        if self.mj.body_parentid[root] != 0:
            self.fail(f"the free joint must sit on a child of the world, not on body "
                      f"{self.body_label(root)}")
        for b in range(1, self.mj.nbody):
            if self.mj.body_rootid[b] != root:
                self.fail(f"body {self.body_label(b)} is not part of the USM under "
                          f"{self.body_label(root)} (a robot file holds one robot; obstacles "
                          "go in a scene)")
        return root

    def children(self, root: int) -> dict[int, list[int]]:
        kids: dict[int, list[int]] = {b: [] for b in range(1, self.mj.nbody)}
        for b in range(1, self.mj.nbody):
            if b != root:
                kids[int(self.mj.body_parentid[b])].append(b)
        for b, c in kids.items():
            if len(c) > (2 if b == root else 1):
                self.fail(f"body {self.body_label(b)} has {len(c)} child bodies; a USM is a "
                          "serial chain (the root may have a front and a rear chain)")
        return kids

    def joints(self, root: int) -> dict[int, str]:
        """The hinge of every non-root body, by body."""
        hinge, free = int(self.m.mjtJoint.mjJNT_HINGE), int(self.m.mjtJoint.mjJNT_FREE)
        by_body: dict[int, list[int]] = {}
        for j in range(self.mj.njnt):
            if int(self.mj.jnt_type[j]) == free:
                continue
            name = element_name(self.mj, self.m.mjtObj.mjOBJ_JOINT, j)
            if int(self.mj.jnt_type[j]) != hinge:
                kind = self.m.mjtJoint(int(self.mj.jnt_type[j])).name.removeprefix("mjJNT_")
                self.fail(f"joint {name or j!r} is a {kind.lower()} joint; USM joints are "
                          "hinges")
            if not name:
                self.fail(f"the hinge of body {self.body_label(int(self.mj.jnt_bodyid[j]))} "
                          "needs a name")
            if not self.mj.jnt_limited[j]:
                self.fail(f"joint {name!r} has no range: USM joints need limits [rad]")
            by_body.setdefault(int(self.mj.jnt_bodyid[j]), []).append(j)
        out = {}
        for b in range(1, self.mj.nbody):
            got = by_body.get(b, [])
            if b == root and got:
                self.fail(f"the root body {self.body_label(b)} carries the free joint only")
            if b != root and len(got) != 1:
                self.fail(f"body {self.body_label(b)} has {len(got)} joints; every module "
                          "below the root has exactly one hinge")
            if b != root:
                out[b] = element_name(self.mj, self.m.mjtObj.mjOBJ_JOINT, got[0])
        return out

    # -- roles -------------------------------------------------------------------
    def roles(self, frames: Mapping[str, str] | None, root: int) -> dict[str, str]:
        frames = dict(frames or {})
        sites = [s for s in self.site_names if s]
        for role, site in frames.items():
            if role not in ROLES:
                self.fail(f"frames: unknown role {role!r}; roles: {', '.join(ROLES)}")
            if not isinstance(site, str) or site not in sites:
                self.fail(f"frames: role {role!r} maps to {site!r}, which is not a site; "
                          f"sites: {', '.join(sites)}")
            if site != role and role in sites:
                self.fail(f"frames: role {role!r} maps to site {site!r}, but a site named "
                          f"{role!r} exists too (rename one of them)")
        roles = {}
        for role in ROLES:
            if role in frames:
                roles[role] = frames[role]
            elif role in sites:
                roles[role] = role
            elif role in CAP_DEFAULTS:
                roles[role] = roles[CAP_DEFAULTS[role]]
            else:
                self.fail(f"no site for the role {role!r}: add a site named {role!r} or map "
                          f"one with frames={{{role!r}: SITE}}")
        base_body = int(self.mj.site_bodyid[self.site_names.index(roles["base"])])
        if base_body != root:
            self.fail(f"site {roles['base']!r} (role base) must sit on the root body "
                      f"{self.body_label(root)}, not on {self.body_label(base_body)}")
        return roles

    def site_body(self, site: str) -> int:
        return int(self.mj.site_bodyid[self.site_names.index(site)])

    def chain(self, root: int, kids: dict[int, list[int]], end: int, role: str) -> list[int]:
        """Bodies from the root's child to ``end`` (the body of the role's site)."""
        path = []
        b = end
        while b != root:
            path.append(b)
            b = int(self.mj.body_parentid[b])
        if kids[end] and end != root:
            self.fail(f"the {role} site sits on body {self.body_label(end)}, which is not "
                      "the end of its chain")
        return path[::-1]

    def order(self, root: int, kids: dict[int, list[int]], roles: dict[str, str]) -> list[int]:
        """Module bodies tail -> front: the rear chain from its tail, the root, the front."""
        front = self.chain(root, kids, self.site_body(roles["end_effector"]), "end_effector")
        rear = self.chain(root, kids, self.site_body(roles["rear"]), "rear")
        if front and rear and front[0] == rear[0]:
            self.fail("the end_effector and rear sites lie on the same chain; they mark its "
                      "two ends (front and tail)")
        if not front and not rear:
            self.fail("the end_effector and rear sites both sit on the root body")
        order = rear[::-1] + [root] + front
        stray = sorted(set(kids) - set(order))
        if stray:
            self.fail(f"body {self.body_label(stray[0])} lies on neither the front chain "
                      "(ending at end_effector) nor the rear chain (ending at rear)")
        return order

    # -- modules -----------------------------------------------------------------
    def module_geom(self, b: int) -> int:
        mj, G = self.mj, self.m.mjtGeom
        geoms = [g for g in range(mj.ngeom) if mj.geom_bodyid[g] == b
                 and (mj.geom_contype[g] or mj.geom_conaffinity[g])]
        if len(geoms) != 1:
            self.fail(f"module body {self.body_label(b)} has {len(geoms)} collision geoms "
                      "(contype or conaffinity non-zero); a module has exactly one, a "
                      "cylinder or capsule")
        g = geoms[0]
        name = element_name(mj, self.m.mjtObj.mjOBJ_GEOM, g)
        if int(mj.geom_type[g]) not in (int(G.mjGEOM_CYLINDER), int(G.mjGEOM_CAPSULE)):
            kind = G(int(mj.geom_type[g])).name.removeprefix("mjGEOM_").lower()
            self.fail(f"module geom {name or g!r} of body {self.body_label(b)} is a {kind}; "
                      "a module's collision geom is a cylinder or capsule")
        if not name:
            self.fail(f"the collision geom of body {self.body_label(b)} needs a name "
                      "(module names are geom names)")
        w, x, y, z = mj.geom_quat[g]
        axis_x = 2.0 * (x * z + w * y)  # x component of the geom's z axis in the body frame
        if abs(abs(axis_x) - 1.0) > 1e-9:
            self.fail(f"module geom {name!r} must lie along its body's x axis (the swimming "
                      "direction), e.g. zaxis=\"1 0 0\"")
        return g

    def volumes(self) -> dict[str, float]:
        out = {}
        for i in range(self.mj.nnumeric):
            name = element_name(self.mj, self.m.mjtObj.mjOBJ_NUMERIC, i)
            if not name.startswith(VOLUME_PREFIX):
                continue
            body = name.removeprefix(VOLUME_PREFIX)
            adr, size = self.mj.numeric_adr[i], self.mj.numeric_size[i]
            value = self.mj.numeric_data[adr : adr + size]
            if size != 1 or not (math.isfinite(value[0]) and value[0] > 0.0):
                self.fail(f"numeric {name!r} must be one positive volume [m^3], got "
                          f"{value.tolist()}")
            if body not in self.body_names:
                self.fail(f"numeric {name!r}: no body named {body!r}")
            out[body] = float(value[0])
        return out

    def modules(self, order: list[int], joints: dict[int, str]) -> tuple[Module, ...]:
        mj, volumes = self.mj, self.volumes()
        index = {b: i for i, b in enumerate(order)}
        out = []
        for i, b in enumerate(order):
            if not self.body_names[b]:
                self.fail(f"module body {self.body_label(b)} needs a name")
            g = self.module_geom(b)
            radius, half = float(mj.geom_size[g, 0]), float(mj.geom_size[g, 1])
            capsule = int(mj.geom_type[g]) == int(self.m.mjtGeom.mjGEOM_CAPSULE)
            volume = math.pi * radius**2 * 2.0 * half + (4.0 / 3.0 * math.pi * radius**3
                                                         if capsule else 0.0)
            parent = int(mj.body_parentid[b])
            out.append(Module(
                index=i, name=element_name(mj, self.m.mjtObj.mjOBJ_GEOM, g),
                joint_frame=self.body_names[b], length=2.0 * half, radius=radius,
                mass=float(mj.body_mass[b]), body=self.body_names[b],
                parent=index.get(parent), joint=joints.get(b),
                volume=volumes.get(self.body_names[b], volume),
                shape="capsule" if capsule else "cylinder"))
        stray = set(volumes) - {m.body for m in out}
        if stray:
            self.fail(f"numeric {VOLUME_PREFIX}{sorted(stray)[0]}: not a module body")
        return tuple(out)
