"""Reading a USM's MJCF against its contract (docs/robot.md): :func:`read_layout` checks
the tree, roles and modules (:class:`~usm_qp.kinematics.layout.MjcfReader`) and the
actuators, thrusters (site motors) and joint servos in any order (here).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from usm_qp.kinematics.layout import Layout, MjcfReader, Module, Thrusters, element_name


def actuator_label(r: MjcfReader, a: int) -> str:
    """An actuator as a message names it."""
    name = element_name(r.mj, r.m.mjtObj.mjOBJ_ACTUATOR, a)
    return repr(name) if name else f"#{a} (unnamed)"


def thruster_limits(r: MjcfReader, a: int, site: str) -> tuple[float, float]:
    """(lower, upper) thrust [N]: the ctrlrange, narrowed by the forcerange."""
    mj = r.mj
    lower, upper = -math.inf, math.inf
    if mj.actuator_ctrllimited[a]:
        lower, upper = (float(v) for v in mj.actuator_ctrlrange[a])
    if mj.actuator_forcelimited[a]:
        lower = max(lower, float(mj.actuator_forcerange[a, 0]))
        upper = min(upper, float(mj.actuator_forcerange[a, 1]))
    if not (math.isfinite(lower) and math.isfinite(upper)):
        r.fail(f"thruster actuator {actuator_label(r, a)} on site {site!r} has no "
               "ctrlrange or forcerange: thrusters need limits [N]")
    if not lower <= 0.0 <= upper or lower == upper:
        r.fail(f"thruster actuator {actuator_label(r, a)} on site {site!r}: its range "
               f"[{lower:g}, {upper:g}] N must contain 0 and not be empty")
    return lower, upper


def thruster(r: MjcfReader, a: int, bodies: set[int]) -> tuple[str, np.ndarray, float, float]:
    """(site, gear, lower, upper) of a site actuator, checked to be a thruster."""
    mj, m = r.mj, r.m
    site_id, ref = (int(v) for v in mj.actuator_trnid[a])
    site = r.site_names[site_id]
    if not site:
        r.fail(f"thruster actuator {actuator_label(r, a)} acts on an unnamed site "
               "(thruster frames are named sites)")
    if ref != -1:
        r.fail(f"thruster actuator {actuator_label(r, a)} has a refsite; a thruster "
               "pushes along its own site's gear direction")
    if int(mj.site_bodyid[site_id]) not in bodies:
        r.fail(f"thruster site {site!r} is not on a module body")
    motor = (int(mj.actuator_gaintype[a]) == int(m.mjtGain.mjGAIN_FIXED)
             and mj.actuator_gainprm[a, 0] == 1.0
             and int(mj.actuator_biastype[a]) == int(m.mjtBias.mjBIAS_NONE)
             and int(mj.actuator_dyntype[a]) == int(m.mjtDyn.mjDYN_NONE))
    if not motor:
        r.fail(f"thruster actuator {actuator_label(r, a)} on site {site!r} must be a "
               "<motor> (gain 1, no bias, no dynamics), so that its control is its "
               "thrust [N]")
    gear = np.array(mj.actuator_gear[a], dtype=float)
    if not np.any(gear):
        r.fail(f"thruster actuator {actuator_label(r, a)} has a zero gear")
    return site, gear, *thruster_limits(r, a, site)


def servo(r: MjcfReader, a: int) -> str:
    """The hinge of a joint actuator, checked to be a position servo."""
    mj, m = r.mj, r.m
    joint = element_name(mj, m.mjtObj.mjOBJ_JOINT, int(mj.actuator_trnid[a, 0]))
    kp = float(mj.actuator_gainprm[a, 0])
    position = (int(mj.actuator_gaintype[a]) == int(m.mjtGain.mjGAIN_FIXED) and kp > 0.0
                and int(mj.actuator_biastype[a]) == int(m.mjtBias.mjBIAS_AFFINE)
                and mj.actuator_biasprm[a, 0] == 0.0 and mj.actuator_biasprm[a, 1] == -kp
                and int(mj.actuator_dyntype[a]) == int(m.mjtDyn.mjDYN_NONE))
    if not position:
        r.fail(f"actuator {actuator_label(r, a)} on joint {joint!r} is not a position "
               "servo (<position kp=...>); USM joints are driven by position servos")
    return joint


def read_actuators(r: MjcfReader,
                   modules: tuple[Module, ...]) -> tuple[Thrusters, dict[str, int]]:
    """The thrusters (in actuator order) and each hinge's servo (joint name -> id)."""
    mj, trn = r.mj, r.m.mjtTrn
    bodies = {r.body_names.index(mod.body) for mod in modules}
    thrusters, servos = [], {}
    for a in range(mj.nu):
        kind = int(mj.actuator_trntype[a])
        if kind == int(trn.mjTRN_SITE):
            thrusters.append((a, *thruster(r, a, bodies)))
        elif kind == int(trn.mjTRN_JOINT):
            joint = servo(r, a)
            if joint in servos:
                first = actuator_label(r, servos[joint])
                r.fail(f"joint {joint!r} has two servos, {first} and "
                       f"{actuator_label(r, a)}")
            servos[joint] = a
        else:
            r.fail(f"actuator {actuator_label(r, a)} is neither a thruster (a motor "
                   "on a site) nor a joint servo (a position actuator on a hinge)")
    for mod in modules:
        if mod.joint is not None and mod.joint not in servos:
            r.fail(f"joint {mod.joint!r} has no servo: every joint of a USM is driven "
                   "by a <position> actuator")
    if not thrusters:
        r.fail("no thrusters: a thruster is a <motor> actuator on a site")
    ids, sites, gear, lower, upper = zip(*thrusters, strict=True)
    names = tuple(element_name(mj, r.m.mjtObj.mjOBJ_ACTUATOR, a) for a in ids)
    return Thrusters(tuple(sites), names, np.array(ids, dtype=int), np.array(gear),
                     np.array(lower), np.array(upper)), servos


def read_layout(mj, path: Path, frames: Mapping[str, str] | None = None) -> Layout:
    """The USM layout of a compiled robot model (the rules: :mod:`usm_qp.kinematics.layout`)."""
    reader = MjcfReader(mj, path)
    root = reader.root()
    kids = reader.children(root)
    joints = reader.joints(root)
    roles = reader.roles(frames, root)
    order = reader.order(root, kids, roles)
    modules = reader.modules(order, joints)
    thrusters, servos = read_actuators(reader, modules)
    rear = tuple(mod.name for mod in modules[: order.index(root)])
    return Layout(modules, rear, thrusters, servos, roles)
