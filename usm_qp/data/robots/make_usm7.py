"""Generate ``robots/usm7.xml``: a second USM, smaller than the Eely, from its table.

Run ``python robots/make_usm7.py`` after editing the table (conventions:
:mod:`usm_qp.kinematics.generator`). It differs from the Eely where a toolbox written
for one robot would break: 7 modules, 6 joints and 6 thrusters (Eely: 9 / 8 / 7); the
base is module 2, so the rear chain has 2 modules and the front chain 4; a thicker hull
(r = 0.09 m, neutral by the cylinders' volumes); joints limited to +-60 deg; and
asymmetric thrust limits: the two surge thrusters push 50 N forward but only 25 N back
(a propeller is weaker in reverse), the four others +-30 N.
"""

from __future__ import annotations

import math
from pathlib import Path

from usm_qp.kinematics.generator import ThrusterSpec, USMSpec, total_mass, usm_xml

LENGTHS = (0.60, 0.12, 0.65, 0.12, 0.55, 0.12, 0.40)  # [m], tail -> front
USM7 = USMSpec(
    name="usm7",
    lengths=LENGTHS,
    centre=2,
    joint_axes="ZYZYZY",  # joints 1..6
    thrusters=(
        ThrusterSpec(0, (0.30, 0.0, 0.0), "+z", -30.0, 30.0),  # tail: heave / pitch
        ThrusterSpec(0, (0.45, 0.0, 0.0), "+y", -30.0, 30.0),  # tail: sway / yaw
        ThrusterSpec(2, (0.30, -0.1, 0.0), "+x", -25.0, 50.0),  # base, port: surge
        ThrusterSpec(2, (0.30, 0.1, 0.0), "+x", -25.0, 50.0),  # base, starboard: surge
        ThrusterSpec(4, (0.20, 0.0, 0.0), "+y", -30.0, 30.0),  # front: sway / yaw
        ThrusterSpec(4, (0.35, 0.0, 0.0), "+z", -30.0, 30.0),  # front: heave / pitch
    ),
    radius=0.09,
    joint_limit=math.radians(60.0),
    module_rgba="0.2 0.7 0.75 1",
    source="robots/make_usm7.py",
)


def main() -> None:
    out = Path(__file__).with_name("usm7.xml")
    out.write_text(usm_xml(USM7))
    print(f"wrote {out} (mass {total_mass(USM7):.3f} kg, length {sum(LENGTHS):.3f} m)")


if __name__ == "__main__":
    main()
