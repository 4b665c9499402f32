"""Generate ``robots/eely.xml``, the Eely USM, from its parameter table.

Run ``python robots/make_eely.py`` after editing the table; the generated MJCF is
committed too, so neither MuJoCo nor Pinocchio ever needs this script at run time. The
conventions (frames, numbering, joint signs, thruster positions) are those of
:mod:`usm_qp.kinematics.generator`, which writes the file.

Table: the Eely as modelled in Vortex by Sverdrup-Thygeson (public parameter file
``USM_params.m``): 9 modules, 8 joints (yaw/pitch alternating, +-65 deg), 7 thrusters of
+-40 N (the thesis' saturation, fig. 5.3), neutral buoyancy (mass = volume x 1026 kg/m^3).
"""

from __future__ import annotations

import math
from pathlib import Path

from usm_qp.kinematics.generator import ThrusterSpec, USMSpec, total_mass, usm_xml

LENGTHS = (0.620, 0.104, 0.584, 0.104, 0.726, 0.104, 0.584, 0.104, 0.370)  # [m], tail -> front
VOLUMES_L = (14.3, 6.0, 12.7, 6.0, 9.8, 6.0, 12.7, 6.0, 7.8)  # [L]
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

EELY = USMSpec(
    name="eely",
    lengths=LENGTHS,
    centre=4,
    joint_axes="ZYZYZYZY",  # joints 1..8
    thrusters=tuple(ThrusterSpec(m, pos, axis, -THRUST_LIMIT, THRUST_LIMIT)
                    for m, pos, axis in THRUSTERS),
    radius=0.085,
    volumes=tuple(v * 1e-3 for v in VOLUMES_L),
    joint_limit=math.radians(65.0),
    source="robots/make_eely.py",
)


def main() -> None:
    out = Path(__file__).with_name("eely.xml")
    out.write_text(usm_xml(EELY))
    print(f"wrote {out} (mass {total_mass(EELY):.3f} kg, length {sum(LENGTHS):.3f} m)")


if __name__ == "__main__":
    main()
