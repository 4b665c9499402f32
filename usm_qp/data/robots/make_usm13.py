"""Generate ``robots/usm13.xml``: a long USM whose body can fold back onto itself.

Run ``python robots/make_usm13.py`` after editing the table (conventions:
:mod:`usm_qp.kinematics.generator`). An Eelume-like long snake (4.02 m, 0.2 m diameter)
made to show self-collision avoidance closed loop (``tasks/ca_fold.toml``,
docs/collision.md "Self-collision"): with the Eely's +-65 deg joints only the head can
reach the tail, and the controller never folds it that far; this robot's joints reach
+-90 deg and the base is module 2, so its front chain (10 modules, 5 yaw and 5 pitch
joints, 3.2 m) can curl back 180 deg along the rear of the body and further.

Table: 13 modules (7 hull modules of 0.40-0.70 m and 6 joint modules of 0.104 m, as the
Eely's), radius 0.1 m, neutral by the cylinders' volumes; 12 joints Z, Y alternating,
+-90 deg; 10 thrusters of +-40 N: tail heave and sway, on the base two surge, heave and
sway, then heave on module 6, sway on module 8, heave and sway on module 10. The joint
servos are stiffer than the Eely's (kp = 4000 N m/rad, kv = 150 N m s/rad): in the fold
scenario (HQP, with the self-collision task) the 3.2 m chain swung through water lags
the Eely's 400 N m/rad servos by up to 19 deg and the head's hull runs 31 mm into the
tail's although the references keep d_s; these servos lag by at most 7 deg (median
0.7 deg) and the pair stays at d_s.
"""

from __future__ import annotations

import math
from pathlib import Path

from usm_qp.kinematics.generator import ThrusterSpec, USMSpec, total_mass, usm_xml

JOINT_MODULE = 0.104  # [m], as the Eely's
LENGTHS = (0.50, JOINT_MODULE, 0.70, JOINT_MODULE, 0.45, JOINT_MODULE, 0.45, JOINT_MODULE,
           0.45, JOINT_MODULE, 0.45, JOINT_MODULE, 0.40)  # [m], tail -> front
THRUST_LIMIT = 40.0  # [N]
# thruster j: (module, position from the module's rear end [m], thrust axis)
THRUSTERS = (
    (0, (0.20, 0.0, 0.0), "+z"),  # tail: heave / pitch
    (0, (0.35, 0.0, 0.0), "+y"),  # tail: sway / yaw
    (2, (0.35, -0.12, 0.0), "+x"),  # base, port: surge
    (2, (0.35, 0.12, 0.0), "+x"),  # base, starboard: surge
    (2, (0.20, 0.0, 0.0), "+z"),  # base: heave
    (2, (0.50, 0.0, 0.0), "+y"),  # base: sway
    (6, (0.22, 0.0, 0.0), "+z"),  # front chain: heave / pitch
    (8, (0.22, 0.0, 0.0), "+y"),  # front chain: sway / yaw
    (10, (0.15, 0.0, 0.0), "+z"),  # near the head: heave / pitch
    (10, (0.30, 0.0, 0.0), "+y"),  # near the head: sway / yaw
)

USM13 = USMSpec(
    name="usm13",
    lengths=LENGTHS,
    centre=2,
    joint_axes="ZY" * 6,  # joints 1..12
    thrusters=tuple(ThrusterSpec(m, pos, axis, -THRUST_LIMIT, THRUST_LIMIT)
                    for m, pos, axis in THRUSTERS),
    radius=0.1,
    joint_limit=math.radians(90.0),
    servo_kp=4000.0,
    servo_kv=150.0,
    module_rgba="0.85 0.35 0.2 1",
    source="robots/make_usm13.py",
)


def main() -> None:
    out = Path(__file__).with_name("usm13.xml")
    out.write_text(usm_xml(USM13))
    print(f"wrote {out} (mass {total_mass(USM13):.3f} kg, length {sum(LENGTHS):.3f} m)")


if __name__ == "__main__":
    main()
