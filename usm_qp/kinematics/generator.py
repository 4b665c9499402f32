"""Generate the MJCF of a family of USMs (docs/robot.md): serial chains of cylinders with
hinge joints and thrusters, written to the contract :mod:`usm_qp.kinematics.layout`
checks.

A :class:`USMSpec` says, tail -> front, the module lengths, the radius (one or per
module), the displaced volumes (default: the cylinders'), the root module (the base,
where the free joint sits), the joint axes and limits, and the thrusters (module,
position, thrust axis, limits). :func:`usm_xml` writes it with these conventions
(thesis ch. 2):

* body axes x forward, y starboard, z down; ``Robot.neutral()`` turns the robot upright
  in the z-up world (thesis 4.1.1);
* modules are numbered 0 (tail) .. n-1 (front); joint i joins modules i-1 and i at the
  rear end of module i; the tree is rooted at module ``centre``, whose body frame is its
  centre of mass (the base frame F_b);
* front chain (modules above ``centre``): each module body's origin is its rear joint;
  it extends along +x. Rear chain (below ``centre``): each body's origin is its front
  end, where the joint with its front neighbour sits; it extends along -x. The rear
  chain's joint axes are negated, so that a positive angle q_i always rotates module i
  relative to module i-1 about the axis given (the thesis' sign convention);
* thruster positions are in the module frame placed at the module's rear end;
* masses are rho V unless given (neutral buoyancy), each module a solid cylinder for
  its inertia, written with ``<custom><numeric name="volume_module_i">`` so that the
  simulator's buoyancy is rho V (volumes are written as mass / rho to the last digit,
  so that neutral is neutral to the bit);
* joints are position servos (``servo_i``); thrusters ``motor`` actuators
  (``thruster_j``) on sites ``thruster_j``, thrusters first.

``robots/make_eely.py`` (the Eely) and ``robots/make_usm7.py`` are its two users.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usm_qp.checks import as_choice, as_float, as_int, as_name, as_vector
from usm_qp.errors import ModelError

# quaternions (w x y z) that turn a site's x axis onto the thrust axis
AXIS_QUAT = {
    "+x": (1.0, 0.0, 0.0, 0.0),
    "-x": (0.0, 0.0, 0.0, 1.0),  # 180 deg about z
    "+y": (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)),  # +90 deg about z
    "-y": (math.sqrt(0.5), 0.0, 0.0, -math.sqrt(0.5)),  # -90 deg about z
    "+z": (math.sqrt(0.5), 0.0, -math.sqrt(0.5), 0.0),  # -90 deg about y
    "-z": (math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0),  # +90 deg about y
}
JOINT_AXIS = {"Z": (0.0, 0.0, 1.0), "Y": (0.0, 1.0, 0.0)}


@dataclass(frozen=True)
class ThrusterSpec:
    """One thruster: its module, position from the module's rear end (module axes) [m],
    thrust axis (``"+x"``, ``"-y"``, ...) and limits [N]."""

    module: int
    position: tuple[float, float, float]
    axis: str
    lower: float = -40.0
    upper: float = 40.0


@dataclass(frozen=True)
class USMSpec:
    """A USM to generate (see the module docstring for the conventions)."""

    name: str
    lengths: tuple[float, ...]  # [m], tail -> front
    centre: int  # the root module (the base)
    joint_axes: str  # one letter per joint 1..n-1: "Z" (yaw) or "Y" (pitch)
    thrusters: tuple[ThrusterSpec, ...]
    radius: float | tuple[float, ...] = 0.085  # [m]
    volumes: tuple[float, ...] | None = None  # [m^3]; None: the cylinders' volumes
    masses: tuple[float, ...] | None = None  # [kg]; None: rho V (neutral)
    joint_limit: float = math.radians(65.0)  # [rad], symmetric
    rho: float = 1026.0  # [kg/m^3]
    servo_kp: float = 400.0  # [N m / rad]
    servo_kv: float = 20.0  # [N m s / rad]
    joint_damping: float = 1.0  # [N m s / rad]
    armature: float = 0.01  # [kg m^2]
    source: str = "usm_qp.kinematics.generator"  # named in the file's first line
    module_rgba: str = "0.95 0.75 0.1 1"  # colour of the module geoms

    def __post_init__(self) -> None:
        name = as_name(self.name, "USMSpec: name", error=ModelError)
        if set(name) & set('<>&"\''):
            raise ModelError(f"USMSpec: name {name!r} must not hold XML markup (< > & quotes)")
        what = f"USMSpec {name!r}:"
        lengths = as_vector(self.lengths, f"{what} lengths [m]", error=ModelError)
        n = len(lengths)
        if n < 2 or not (lengths > 0.0).all():
            raise ModelError(f"{what} lengths: need at least 2 modules of positive length, "
                             f"got {self.lengths!r}")
        object.__setattr__(self, "lengths", tuple(lengths.tolist()))
        as_int(self.centre, f"{what} centre (the base: an index into lengths)", ge=0, lt=n,
               error=ModelError)
        if not isinstance(self.joint_axes, str) or len(self.joint_axes) != n - 1 \
                or set(self.joint_axes) - set(JOINT_AXIS):
            raise ModelError(f"{what} joint_axes needs {n - 1} letters Y or Z (one per joint "
                             f"between the {n} modules of lengths), got {self.joint_axes!r}")
        for field_name in ("radius", "volumes", "masses"):
            self._check_per_module(field_name, n, what)
        for field_name, low in (("joint_limit", 0.0), ("rho", 0.0)):
            as_float(getattr(self, field_name), f"{what} {field_name}", gt=low,
                     le=math.pi if field_name == "joint_limit" else None, error=ModelError)
        for field_name in ("servo_kp", "servo_kv", "joint_damping", "armature"):
            as_float(getattr(self, field_name), f"{what} {field_name}", ge=0.0,
                     error=ModelError)
        if isinstance(self.thrusters, str) or not isinstance(self.thrusters, list | tuple):
            raise ModelError(f"{what} thrusters must be a list of ThrusterSpec, got "
                             f"{self.thrusters!r}")
        object.__setattr__(self, "thrusters", tuple(self.thrusters))
        for j, t in enumerate(self.thrusters, start=1):
            _check_thruster(t, n, f"{what} thruster {j}:")

    def _check_per_module(self, field_name: str, n: int, what: str) -> None:
        """``radius`` (one number or n), ``volumes`` and ``masses`` (None or n): > 0."""
        value = getattr(self, field_name)
        if value is None and field_name != "radius":
            return
        if field_name == "radius" and not isinstance(value, list | tuple | np.ndarray):
            as_float(value, f"{what} radius [m]", gt=0.0, error=ModelError)
            return
        v = as_vector(value, f"{what} {field_name}", error=ModelError)
        if len(v) != n or not (v > 0.0).all():
            raise ModelError(f"{what} {field_name} needs {n} positive numbers (one per module "
                             f"of lengths), got {value!r}")
        object.__setattr__(self, field_name, tuple(v.tolist()))

    def radius_of(self, i: int) -> float:
        return self.radius[i] if isinstance(self.radius, tuple) else self.radius

    def volume(self, i: int) -> float:
        """Displaced volume of module i [m^3] (as written, before the mass rounding)."""
        if self.volumes is not None:
            return self.volumes[i]
        return math.pi * self.radius_of(i) ** 2 * self.lengths[i]

    def exact_mass(self, i: int) -> float:
        """Mass of module i [kg]: given, or rho V."""
        return self.masses[i] if self.masses is not None else self.volume(i) * self.rho

    def mass(self, i: int) -> float:
        """Mass of module i [kg], as written to the MJCF (10 significant digits)."""
        return float(f"{self.exact_mass(i):.10g}")

    def written_volume(self, i: int) -> float:
        """The volume written: mass / rho for a neutral robot (so rho V is the mass)."""
        return self.mass(i) / self.rho if self.masses is None else self.volume(i)


def _check_thruster(t, n: int, what: str) -> None:
    """A ThrusterSpec on one of n modules: position (3), a known axis, lower < 0 < upper."""
    if not isinstance(t, ThrusterSpec):
        raise ModelError(f"{what} must be a ThrusterSpec, got {t!r}")
    as_int(t.module, f"{what} module", ge=0, lt=n, error=ModelError)
    as_vector(t.position, f"{what} position [m]", 3, error=ModelError)
    as_choice(t.axis, f"{what} axis", AXIS_QUAT, error=ModelError)
    as_float(t.lower, f"{what} lower [N]", lt=0.0, error=ModelError)
    as_float(t.upper, f"{what} upper [N]", gt=0.0, error=ModelError)


def fmt(*values: float) -> str:
    return " ".join(f"{v:.10g}" for v in values)


def cylinder_inertia(mass: float, radius: float, length: float) -> tuple[float, float, float]:
    """Principal inertia of a solid cylinder along x: (m r^2/2, m(3r^2+l^2)/12, same)."""
    axial = 0.5 * mass * radius**2
    transverse = mass * (3.0 * radius**2 + length**2) / 12.0
    return axial, transverse, transverse


def rear_end_offset(spec: USMSpec, i: int) -> float:
    """x of module i's rear end in module i's body frame."""
    if i == spec.centre:
        return -spec.lengths[i] / 2.0
    return 0.0 if i > spec.centre else -spec.lengths[i]


def module_centre(spec: USMSpec, i: int) -> float:
    """x of module i's geometric centre (its CM) in its body frame."""
    return rear_end_offset(spec, i) + spec.lengths[i] / 2.0


def body_xml(spec: USMSpec, i: int, indent: str) -> list[str]:
    """Inner elements (inertial, geom, thruster sites) of module i."""
    mass, cx, r, length = spec.exact_mass(i), module_centre(spec, i), spec.radius_of(i), \
        spec.lengths[i]
    lines = [
        f'{indent}<inertial pos="{fmt(cx, 0, 0)}" mass="{mass:.10g}" '
        f'diaginertia="{fmt(*cylinder_inertia(mass, r, length))}"/>',
        # zaxis on the geom itself: Pinocchio 4.1 ignores orientations inherited from a class
        f'{indent}<geom name="module_{i}" class="module" pos="{fmt(cx, 0, 0)}" zaxis="1 0 0" '
        f'size="{fmt(r, length / 2.0)}"/>',
    ]
    for j, t in enumerate(spec.thrusters, start=1):
        if t.module == i:
            x = rear_end_offset(spec, i) + t.position[0]
            lines.append(
                f'{indent}<site name="thruster_{j}" class="thruster" '
                f'pos="{fmt(x, t.position[1], t.position[2])}" quat="{fmt(*AXIS_QUAT[t.axis])}"/>'
            )
    return lines


def joint_xml(spec: USMSpec, i: int, indent: str, rear_chain: bool) -> str:
    sign = -1.0 if rear_chain else 1.0
    axis = tuple(sign * a for a in JOINT_AXIS[spec.joint_axes[i - 1]])
    axis = tuple(0.0 if a == 0.0 else a for a in axis)  # no "-0"
    return f'{indent}<joint name="joint_{i}" class="servo" axis="{fmt(*axis)}"/>'


def tip_sites(name: str, cap: str, x: float, indent: str) -> list[str]:
    """A chain's end: its role site and its CAP, at x along the module axis."""
    return [f'{indent}<site name="{name}" pos="{fmt(x, 0, 0)}"/>',
            f'{indent}<site name="{cap}" class="cap" pos="{fmt(x, 0, 0)}"/>']


def front_chain(spec: USMSpec, i: int, depth: int) -> list[str]:
    ind = "  " * depth
    n = len(spec.lengths)
    parent_length = spec.lengths[i - 1] if i - 1 != spec.centre else spec.lengths[i - 1] / 2.0
    lines = [f'{ind}<body name="module_{i}" pos="{fmt(parent_length, 0, 0)}">']
    lines.append(joint_xml(spec, i, ind + "  ", rear_chain=False))
    lines += body_xml(spec, i, ind + "  ")
    if i == n - 1:
        lines += tip_sites("end_effector", "cap_e", spec.lengths[i], ind + "  ")
    else:
        lines += front_chain(spec, i + 1, depth + 1)
    lines.append(f"{ind}</body>")
    return lines


def rear_chain(spec: USMSpec, i: int, depth: int) -> list[str]:
    ind = "  " * depth
    lines = [f'{ind}<body name="module_{i}" pos="{fmt(rear_end_offset(spec, i + 1), 0, 0)}">']
    lines.append(joint_xml(spec, i + 1, ind + "  ", rear_chain=True))
    lines += body_xml(spec, i, ind + "  ")
    if i == 0:
        lines += tip_sites("rear", "cap_r", -spec.lengths[0], ind + "  ")
    else:
        lines += rear_chain(spec, i - 1, depth + 1)
    lines.append(f"{ind}</body>")
    return lines


def actuators_xml(spec: USMSpec) -> list[str]:
    lim = fmt(-spec.joint_limit, spec.joint_limit)
    lines = ["  <actuator>"]
    for j, t in enumerate(spec.thrusters, start=1):
        lines.append(
            f'    <motor name="thruster_{j}" site="thruster_{j}" gear="1 0 0 0 0 0" '
            f'ctrllimited="true" ctrlrange="{fmt(t.lower, t.upper)}"/>'
        )
    for i in range(1, len(spec.lengths)):
        lines.append(
            f'    <position name="servo_{i}" joint="joint_{i}" kp="{spec.servo_kp:g}" '
            f'kv="{spec.servo_kv:g}" ctrllimited="true" ctrlrange="{lim}"/>'
        )
    lines.append("  </actuator>")
    return lines


def custom_xml(spec: USMSpec) -> list[str]:
    """The displaced volumes, one ``volume_module_i`` numeric per module [m^3]."""
    lines = ["  <custom>"]
    for i in range(len(spec.lengths)):
        lines.append(f'    <numeric name="volume_module_{i}" data="{spec.written_volume(i)!r}"/>')
    lines.append("  </custom>")
    return lines


def usm_xml(spec: USMSpec) -> str:
    """The MJCF text of ``spec``."""
    if not isinstance(spec, USMSpec):
        raise ModelError(f"usm_xml: spec must be a USMSpec, got {type(spec).__name__}")
    lim, c = fmt(-spec.joint_limit, spec.joint_limit), spec.centre
    head = f"""<!-- Generated by {spec.source}: edit the table there, not this file. -->
<mujoco model="{spec.name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>
  <default>
    <default class="module">
      <geom type="cylinder" rgba="{spec.module_rgba}" contype="1" conaffinity="0" group="1"/>
    </default>
    <default class="servo">
      <joint type="hinge" limited="true" range="{lim}" damping="{spec.joint_damping:g}"
             armature="{spec.armature:g}"/>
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
    <body name="module_{c}" pos="0 0 0">
      <freejoint name="base"/>
      <site name="base" pos="0 0 0"/>
      <site name="cap_b" class="cap" pos="0 0 0"/>"""
    lines = [head]
    lines += body_xml(spec, c, "      ")
    half = spec.lengths[c] / 2.0
    if c < len(spec.lengths) - 1:
        lines += front_chain(spec, c + 1, 3)
    else:  # the root is the front module
        lines += tip_sites("end_effector", "cap_e", half, "      ")
    if c > 0:
        lines += rear_chain(spec, c - 1, 3)
    else:  # the root is the tail module
        lines += tip_sites("rear", "cap_r", -half, "      ")
    lines.append("    </body>")
    lines.append("  </worldbody>")
    lines += actuators_xml(spec)
    lines += custom_xml(spec)
    lines.append("</mujoco>")
    return "\n".join(lines) + "\n"


def total_mass(spec: USMSpec) -> float:
    """Sum of the module masses as written [kg]."""
    return sum(spec.mass(i) for i in range(len(spec.lengths)))
