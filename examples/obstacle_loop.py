"""A pure-Python kinematic loop past an obstacle: state -> stack -> resolution -> integrate.

The Eely's end effector is sent to a goal straight behind the upright cylinder of
``single_cylinder.xml`` by the thesis' directional task (a position norm with desired 0,
thesis 4.2.1). Two ways to keep it off the cylinder:

* HQP: the whole-body velocity damper d_dot >= -xi (d - d_s) / (d_i - d_s) for every CAP
  and module against the cylinder, with the self-collision damper on the same level;
* SRMTP: the thesis' CA tasks (eq. 4.16-4.20) on the three CAPs, R_o = 1 m.

Each run checks what it promises: the damper keeps every geometry beyond d_s, the CA
tasks keep the CAPs near R_o, and the goal is reached. Run headless:

    python examples/obstacle_loop.py
"""

from __future__ import annotations

import numpy as np

from usm_qp import (
    DEFAULT_ROBOT,
    HQP,
    SRMTP,
    CollisionAvoidance,
    Robot,
    SelfCollision,
    Stack,
    VelocityDamper,
    World,
)
from usm_qp.paths import SCENES_DIR
from usm_qp.tasks.collision_avoidance import directional_task

GOAL = np.array([12.0, 0.0, 0.0])  # [m] world; the cylinder's axis is at x = 6, y = 0
DT, STEPS = 0.05, 800  # [s]


def run(robot: Robot, world: World, stack: Stack, resolution) -> tuple[float, float, bool]:
    """Integrate the resolution's zeta; (closest CAP, closest geometry [m], goal reached)."""
    q = robot.neutral()
    q[:3] = [0.0, 0.1, 0.0]  # 0.1 m off the cylinder's axis (head-on is a deadlock)
    names = world.colliders(robot).names  # CAPs, then modules
    closest = dict.fromkeys(names, np.inf)
    for _ in range(STEPS):
        state = robot.state(q)  # kinematics once per tick, shared by every task
        for row in world.distances(state, influence=np.inf):
            closest[row.geometry] = min(closest[row.geometry], row.distance)
        if np.linalg.norm(state.position("end_effector") - GOAL) < 0.05:
            break
        zeta = resolution.solve(stack, state).zeta  # reference velocity [v_b; w_b; qdot]
        q = robot.integrate(q, zeta, DT)
    reached = np.linalg.norm(robot.state(q).position("end_effector") - GOAL) < 0.05
    caps = min(closest[c] for c in robot.cap_names)
    return caps, min(closest.values()), bool(reached)


def main() -> None:
    robot = Robot.from_mjcf(DEFAULT_ROBOT)
    world = World.from_mjcf(SCENES_DIR / "single_cylinder.xml")
    d_s = 0.1  # [m]

    damper = VelocityDamper(world, influence=0.6, safety=d_s, gain=1.0)  # CAPs + modules
    stack = Stack([[damper, SelfCollision(robot)],  # level 1: both dampers
                   directional_task(robot, "end_effector", GOAL, gain=0.3)])  # level 2
    caps, body, reached = run(robot, world, stack, HQP(solver="daqp"))
    print(f"HQP, velocity dampers: closest CAP {caps:.3f} m, closest geometry {body:.3f} m, "
          f"goal reached: {reached}")
    assert body >= d_s - 1e-6 and reached

    cas = [CollisionAvoidance(world, cap, radius=1.0, gain=1.0, goal=GOAL)
           for cap in robot.cap_names]
    stack = Stack([cas, directional_task(robot, "end_effector", GOAL, gain=0.3)])
    caps, body, reached = run(robot, world, stack, SRMTP(damping=1e-2))
    print(f"SRMTP, thesis CA tasks (R_o = 1 m): closest CAP {caps:.3f} m, closest geometry "
          f"{body:.3f} m, goal reached: {reached}")
    assert caps > 0.85 and body > 0.0 and reached  # R_o overshot at K_CA = 1 (thesis 5.4)
    print("checked: no geometry within d_s under the dampers, no collision under the CA "
          "tasks, goal reached by both")


if __name__ == "__main__":
    main()
