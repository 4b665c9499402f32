"""Seeded cluttered worlds for Monte-Carlo collision-avoidance runs.

Generator (:func:`obstacle_field`), for seed s:

* the corridor runs from the start (base at the origin, heading +x) to the goal at
  (``length``, 0, 0); obstacles are drawn in x in [``clear``, ``length`` - ``clear``],
  y in [-``width``/2, ``width``/2], z in [-``height``/2, ``height``/2];
* each obstacle is, with equal probability, an upright cylinder, a horizontal cylinder
  (axis along y), a box (random yaw) or a sphere, of radius / half-size in
  [``size_min``, ``size_max``] (cylinders and boxes span the full corridor height or
  width so that the robot must go around, over or under them);
* an obstacle is rejected and redrawn (up to 200 tries) when its bounding sphere comes
  closer than ``gap`` to another's, so a passage of at least ``gap`` metres (about four
  robot diameters at the default) always exists between any two obstacles;
* a world is an obstacle-only scene (angles in radians): the simulator attaches it to
  the scenario's robot, whichever it is (:mod:`usm_qp.simulation.scene_model`), and
  :class:`usm_qp.collision.World` reads its obstacles. It names no file, so it can be
  sent anywhere. The same seed always gives the same text.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

OBSTACLE_STYLE = 'contype="0" conaffinity="1" group="2" rgba="0.45 0.5 0.55 1"'


@dataclass(frozen=True)
class FieldParams:
    """Size of the corridor and of the obstacles [m] (see the module docstring)."""

    n_obstacles: int = 6
    length: float = 16.0
    width: float = 6.0
    height: float = 4.0
    clear: float = 3.5
    size_min: float = 0.3
    size_max: float = 0.6
    gap: float = 1.6


def _geom(kind: str, centre: np.ndarray, size: float, yaw: float, p: FieldParams) -> str:
    pos = " ".join(f"{v:.4f}" for v in centre)
    if kind == "upright_cylinder":
        return f'<geom type="cylinder" pos="{pos}" size="{size:.4f} {p.height:.4f}"'
    if kind == "horizontal_cylinder":
        return (f'<geom type="cylinder" pos="{pos}" size="{size:.4f} {p.width:.4f}" '
                f'zaxis="0 1 0"')
    if kind == "box":
        return (f'<geom type="box" pos="{pos}" size="{size:.4f} {size:.4f} {p.height:.4f}" '
                f'euler="0 0 {yaw:.4f}"')
    return f'<geom type="sphere" pos="{pos}" size="{size:.4f}"'


def obstacle_field(seed: int, params: FieldParams | None = None) -> str:
    """The MJCF text of world ``seed`` (obstacles only), reproducible from the seed."""
    p = params or FieldParams()
    rng = np.random.default_rng(seed)
    kinds = ("upright_cylinder", "horizontal_cylinder", "box", "sphere")
    placed: list[tuple[np.ndarray, float, str]] = []
    geoms = []
    for _ in range(p.n_obstacles):
        for _attempt in range(200):
            centre = rng.uniform([p.clear, -p.width / 2, -p.height / 2],
                                 [p.length - p.clear, p.width / 2, p.height / 2])
            size = rng.uniform(p.size_min, p.size_max)
            kind = kinds[rng.integers(len(kinds))]
            if kind == "upright_cylinder" or kind == "box":
                centre[2] = 0.0  # spans the corridor height
            if kind == "horizontal_cylinder":
                centre[1] = 0.0  # spans the corridor width
            if all(_apart((centre, size, kind), other, p.gap) for other in placed):
                break
        else:
            continue  # the corridor is full: fewer obstacles this time
        placed.append((centre, size, kind))
        geoms.append(_geom(kind, centre, size, rng.uniform(0, np.pi), p))
    bodies = "\n".join(
        f'    <body name="obstacle_{i}">\n      {g} name="obstacle_{i}_0" {OBSTACLE_STYLE}/>\n'
        f"    </body>" for i, g in enumerate(geoms))
    return (f'<!-- usm_qp.scenarios.worlds.obstacle_field(seed={seed}) -->\n'
            f'<mujoco model="field_{seed}">\n  <compiler angle="radian"/>\n'
            f"  <worldbody>\n{bodies}\n  </worldbody>\n</mujoco>\n")


def _apart(a: tuple, b: tuple, gap: float) -> bool:
    """Two obstacles at least ``gap`` apart, conservatively: in x alone when either is a
    full-width horizontal cylinder, else in the x-y plane (full-height shapes meet
    everything at some height); a box counts with its half-diagonal."""
    (c1, s1, k1), (c2, s2, k2) = a, b
    r1 = s1 * np.sqrt(2.0) if k1 == "box" else s1
    r2 = s2 * np.sqrt(2.0) if k2 == "box" else s2
    if "horizontal_cylinder" in (k1, k2):
        return abs(float(c1[0] - c2[0])) - r1 - r2 >= gap
    return float(np.linalg.norm((c1 - c2)[:2])) - r1 - r2 >= gap


def write_field(path: str | Path, seed: int, params: FieldParams | None = None) -> Path:
    """Write world ``seed`` to ``path`` and return it."""
    path = Path(path)
    path.write_text(obstacle_field(seed, params))
    return path
