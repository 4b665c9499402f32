"""Generate ``robots/eely.xml``, the Eely USM of SPEC section 2, from its parameter table.

Run ``python robots/make_eely.py`` after editing the table; the generated MJCF is
committed too, so neither MuJoCo nor Pinocchio ever needs this script at run time.

Conventions (thesis ch. 2 and SPEC section 2):

* body axes x forward, y starboard, z down; the world is z-up, so the upright robot is
  rotated by pi about the world x axis (thesis 4.1.1); ``neutral()`` places it so;
* modules are numbered 0 (tail) .. 8 (front); joint i joins modules i-1 and i at the
  rear end of module i; the tree is rooted at the centre module 4, whose body frame is
  its centre of mass (the base frame F_b, where the free joint sits);
* front chain (modules 5..8): each module body's origin is its rear joint; it extends
  along +x;
* rear chain (modules 3..0): each module body's origin is its front end, where the joint
  with its front neighbour sits; it extends along -x.  The rear-chain joint axes are
  negated so that a positive angle q_i always rotates module i relative to module i-1
  about +z (yaw joints) or +y (pitch joints), the thesis' sign convention;
* thruster positions are given in the module frame placed at the module's rear end.
"""

from __future__ import annotations

import math
from pathlib import Path

RHO_WATER = 1026.0  # [kg/m^3]
RADIUS = 0.085  # [m], every module
LENGTHS = (0.620, 0.104, 0.584, 0.104, 0.726, 0.104, 0.584, 0.104, 0.370)  # [m], tail -> front
VOLUMES_L = (14.3, 6.0, 12.7, 6.0, 9.8, 6.0, 12.7, 6.0, 7.8)  # [L]
CENTRE = 4
JOINT_AXES = "ZYZYZYZY"  # joints 1..8
JOINT_LIMIT = math.radians(65.0)  # [rad]
THRUST_LIMIT = 40.0  # [N]
# thruster j: (module, position from the module's rear end [m], thrust axis)
THRUSTERS = (
    (2, (0.237, 0.0, 0.0), "+z"),
    (2, (0.347, 0.0, 0.0), "+y"),
    (4, (0.278, -0.1, 0.0), "+x"),
    (4, (0.278, 0.1, 0.0), "+x"),
    (4, (0.488, 0.0, 0.0), "+z"),
    (6, (0.237, 0.0, 0.0), "+y"),
    (6, (0.347, 0.0, 0.0), "+z"),
)
# joint servo: stiff position control (the thesis' joints track references closely)
SERVO_KP = 400.0  # [N m / rad]
SERVO_KV = 20.0  # [N m s / rad]
JOINT_DAMPING = 1.0  # [N m s / rad]
ARMATURE = 0.01  # [kg m^2]

# quaternions (w x y z) that turn a site's x axis onto the thrust axis
AXIS_QUAT = {
    "+x": (1.0, 0.0, 0.0, 0.0),
    "+y": (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)),  # +90 deg about z
    "+z": (math.sqrt(0.5), 0.0, -math.sqrt(0.5), 0.0),  # -90 deg about y
}


def fmt(*values: float) -> str:
    return " ".join(f"{v:.10g}" for v in values)


def module_mass(i: int) -> float:
    return VOLUMES_L[i] * 1e-3 * RHO_WATER


def cylinder_inertia(mass: float, length: float) -> tuple[float, float, float]:
    """Principal inertia of a solid cylinder along x: (m r^2/2, m(3r^2+l^2)/12, same)."""
    axial = 0.5 * mass * RADIUS**2
    transverse = mass * (3.0 * RADIUS**2 + length**2) / 12.0
    return axial, transverse, transverse


def rear_end_offset(i: int) -> float:
    """x of module i's rear end in module i's body frame."""
    if i == CENTRE:
        return -LENGTHS[i] / 2.0
    if i > CENTRE:
        return 0.0
    return -LENGTHS[i]


def module_centre(i: int) -> float:
    """x of module i's geometric centre (its CM) in its body frame."""
    return rear_end_offset(i) + LENGTHS[i] / 2.0


def body_xml(i: int, indent: str) -> list[str]:
    """Inner elements (inertial, geom, thruster sites) of module i."""
    mass = module_mass(i)
    cx = module_centre(i)
    lines = [
        f'{indent}<inertial pos="{fmt(cx, 0, 0)}" mass="{mass:.10g}" '
        f'diaginertia="{fmt(*cylinder_inertia(mass, LENGTHS[i]))}"/>',
        # zaxis on the geom itself: Pinocchio 4.1 ignores orientations inherited from a class
        f'{indent}<geom name="module_{i}" class="module" pos="{fmt(cx, 0, 0)}" zaxis="1 0 0" '
        f'size="{fmt(RADIUS, LENGTHS[i] / 2.0)}"/>',
    ]
    for j, (module, pos, axis) in enumerate(THRUSTERS, start=1):
        if module == i:
            x = rear_end_offset(i) + pos[0]
            lines.append(
                f'{indent}<site name="thruster_{j}" class="thruster" '
                f'pos="{fmt(x, pos[1], pos[2])}" quat="{fmt(*AXIS_QUAT[axis])}"/>'
            )
    return lines


def joint_xml(i: int, indent: str, rear_chain: bool) -> str:
    sign = -1.0 if rear_chain else 1.0
    axis = (0.0, 0.0, sign) if JOINT_AXES[i - 1] == "Z" else (0.0, sign, 0.0)
    return f'{indent}<joint name="joint_{i}" class="servo" axis="{fmt(*axis)}"/>'


def front_chain(i: int, depth: int) -> list[str]:
    ind = "  " * depth
    parent_length = LENGTHS[i - 1] if i - 1 != CENTRE else LENGTHS[CENTRE] / 2.0
    lines = [f'{ind}<body name="module_{i}" pos="{fmt(parent_length, 0, 0)}">']
    lines.append(joint_xml(i, ind + "  ", rear_chain=False))
    lines += body_xml(i, ind + "  ")
    if i == len(LENGTHS) - 1:
        lines.append(f'{ind}  <site name="end_effector" pos="{fmt(LENGTHS[i], 0, 0)}"/>')
        lines.append(f'{ind}  <site name="cap_e" class="cap" pos="{fmt(LENGTHS[i], 0, 0)}"/>')
    else:
        lines += front_chain(i + 1, depth + 1)
    lines.append(f"{ind}</body>")
    return lines


def rear_chain(i: int, depth: int) -> list[str]:
    ind = "  " * depth
    parent_rear = rear_end_offset(i + 1)
    lines = [f'{ind}<body name="module_{i}" pos="{fmt(parent_rear, 0, 0)}">']
    lines.append(joint_xml(i + 1, ind + "  ", rear_chain=True))
    lines += body_xml(i, ind + "  ")
    if i == 0:
        lines.append(f'{ind}  <site name="rear" pos="{fmt(-LENGTHS[0], 0, 0)}"/>')
        lines.append(f'{ind}  <site name="cap_r" class="cap" pos="{fmt(-LENGTHS[0], 0, 0)}"/>')
    else:
        lines += rear_chain(i - 1, depth + 1)
    lines.append(f"{ind}</body>")
    return lines


def actuators_xml() -> list[str]:
    lines = ["  <actuator>"]
    for j in range(1, len(THRUSTERS) + 1):
        lines.append(
            f'    <motor name="thruster_{j}" site="thruster_{j}" gear="1 0 0 0 0 0" '
            f'ctrllimited="true" ctrlrange="{fmt(-THRUST_LIMIT, THRUST_LIMIT)}"/>'
        )
    for i in range(1, len(LENGTHS)):
        lines.append(
            f'    <position name="servo_{i}" joint="joint_{i}" kp="{SERVO_KP:g}" kv="{SERVO_KV:g}" '
            f'ctrllimited="true" ctrlrange="{fmt(-JOINT_LIMIT, JOINT_LIMIT)}"/>'
        )
    lines.append("  </actuator>")
    return lines


def eely_xml() -> str:
    lim = fmt(-JOINT_LIMIT, JOINT_LIMIT)
    head = f"""<!-- Generated by robots/make_eely.py: edit the table there, not this file. -->
<mujoco model="eely">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>
  <default>
    <default class="module">
      <geom type="cylinder" rgba="0.95 0.75 0.1 1" contype="1" conaffinity="0" group="1"/>
    </default>
    <default class="servo">
      <joint type="hinge" limited="true" range="{lim}" damping="{JOINT_DAMPING:g}"
             armature="{ARMATURE:g}"/>
    </default>
    <default class="thruster">
      <site type="cylinder" size="0.02 0.01" rgba="0.2 0.2 0.9 1" group="3"/>
    </default>
    <default class="cap">
      <site type="sphere" size="0.03" rgba="0.9 0.1 0.1 1" group="4"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 10" dir="0 0 -1" directional="true"/>
    <body name="module_{CENTRE}" pos="0 0 0">
      <freejoint name="base"/>
      <site name="base" pos="0 0 0"/>
      <site name="cap_b" class="cap" pos="0 0 0"/>"""
    lines = [head]
    lines += body_xml(CENTRE, "      ")
    lines += front_chain(CENTRE + 1, 3)
    lines += rear_chain(CENTRE - 1, 3)
    lines.append("    </body>")
    lines.append("  </worldbody>")
    lines += actuators_xml()
    lines.append("</mujoco>")
    return "\n".join(lines) + "\n"


def main() -> None:
    out = Path(__file__).with_name("eely.xml")
    out.write_text(eely_xml())
    total_mass = sum(module_mass(i) for i in range(len(LENGTHS)))
    print(f"wrote {out} (mass {total_mass:.3f} kg, length {sum(LENGTHS):.3f} m)")


if __name__ == "__main__":
    main()
