"""Kinematic closed loop (robot.integrate, no dynamics) past an upright cylinder (thesis 5.4.1).

The end-effector is driven by the thesis' directional task towards a goal straight behind
the cylinder of ``single_cylinder.xml``; collision avoidance is either the whole-body
velocity damper under HQP or the thesis' CA tasks with activation rules under SRMTP.
"""

from __future__ import annotations

import numpy as np
import pytest

from usm_qp.collision import World
from usm_qp.paths import SCENES_DIR
from usm_qp.resolutions import HQP, SRMTP
from usm_qp.stack import Stack
from usm_qp.tasks.collision_avoidance import (
    VelocityDamper,
    collision_avoidance_tasks,
    directional_task,
)

GOAL = np.array([12.0, 0.0, 0.0])  # the cylinder's axis is at x = 6, y = 0
DT, STEPS = 0.05, 800  # [s]


@pytest.fixture(scope="module")
def world():
    return World.from_mjcf(SCENES_DIR / "single_cylinder.xml")


def closed_loop(robot, world, stack, resolution):
    """Integrate zeta from the resolution; return per-geometry minimum distances and q."""
    q = robot.neutral()
    q[:3] = [0.0, 0.1, 0.0]  # 0.1 m off the axis: head-on would be a deadlock
    names = world.colliders(robot).names
    closest = dict.fromkeys(names, np.inf)
    for _ in range(STEPS):
        state = robot.state(q)
        for name in names:
            closest[name] = min(closest[name], world.distance(state, name).distance)
        if np.linalg.norm(state.position("cap_e") - GOAL) < 0.05:
            break
        zeta = resolution.solve(stack, state).zeta
        q = robot.integrate(q, zeta, DT)
    return closest, robot.state(q)


def test_hqp_velocity_damper_keeps_every_geometry_beyond_d_s(robot, world):
    d_i, d_s = 0.6, 0.1
    damper = VelocityDamper(world, influence=d_i, safety=d_s, gain=1.0)
    stack = Stack([damper, directional_task(robot, "cap_e", GOAL, gain=0.3)])
    closest, final = closed_loop(robot, world, stack, HQP(solver="daqp"))
    print("HQP damper closest [m]:", {k: round(v, 3) for k, v in closest.items()})
    assert min(closest.values()) >= d_s  # every CAP and every module, at every step
    assert min(closest.values()) < d_s + 0.15  # ... and the damper did have to act
    assert np.linalg.norm(final.position("cap_e") - GOAL) < 0.05  # and it got past


def test_srmtp_thesis_ca_tasks(robot, world):
    """Thesis T_b = {CA_e, CA_b, CA_r, D_e}, R_o = 1, gains 1 (fig. 5.10 b)."""
    cas = collision_avoidance_tasks(world, radius=1.0, gain=1.0, goal=GOAL)
    stack = Stack([cas, directional_task(robot, "cap_e", GOAL, gain=0.3)])
    closest, final = closed_loop(robot, world, stack, SRMTP(damping=1e-2))
    print("SRMTP CA closest [m]:", {k: round(v, 3) for k, v in closest.items()})
    caps = [closest[c] for c in ("cap_e", "cap_b", "cap_r")]
    assert min(caps) > 0.85  # R_o = 1 overshot by K_CA = 1 at this speed (docs/collision.md)
    assert min(closest.values()) > 0.0  # no module collides either, here
    assert np.linalg.norm(final.position("cap_e") - GOAL) < 0.05


def test_without_collision_avoidance_the_same_loop_collides(robot, world):
    """The control run: the directional task alone drives the robot into the cylinder."""
    stack = Stack([directional_task(robot, "cap_e", GOAL, gain=0.3)])
    closest, _ = closed_loop(robot, world, stack, HQP(solver="daqp"))
    assert min(closest.values()) < 0.0


def test_srmtp_whole_body_ca_tasks(robot, world):
    """One thesis CA task per CAP and per module (whole body, R_o = 1) on one level."""
    names = world.colliders(robot).names
    cas = collision_avoidance_tasks(world, names, radius=1.0, gain=1.0, goal=GOAL)
    stack = Stack([cas, directional_task(robot, "cap_e", GOAL, gain=0.3)])
    closest, final = closed_loop(robot, world, stack, SRMTP(damping=1e-2))
    print("SRMTP whole-body CA closest [m]:", {k: round(v, 3) for k, v in closest.items()})
    assert min(closest.values()) > 0.9  # every module now stays near R_o as well
    assert np.linalg.norm(final.position("cap_e") - GOAL) < 0.05
