"""Compose a priority stack on the Eely and solve it with SRMTP (eq. 3.5) and HQP.

Level 1: joint limits (set-based); level 2: end-effector position; level 3: rear
position on the joints only (eq. 4.13); level 4: a straight posture. Run headless:

    python examples/two_resolutions.py
"""

from __future__ import annotations

import numpy as np

from usm_qp import DEFAULT_ROBOT, Robot
from usm_qp.resolutions import HQP, SRMTP
from usm_qp.stack import Stack
from usm_qp.tasks import FramePosition, JointLimits, JointPosture, JointsOnly


def main() -> None:
    """Build the stack at one configuration and print both resolutions' diagnostics."""
    robot = Robot.from_mjcf(DEFAULT_ROBOT)
    q = robot.neutral()
    q[7:] = np.deg2rad([20, -10, 15, 5, -20, 10, -5, 15])
    state = robot.state(q)  # kinematics once per tick, shared by every task

    ee_goal = state.position("end_effector") + [0.2, 0.3, -0.1]  # [m], world
    rear_goal = state.position("rear") + [0.0, -0.2, 0.0]
    stack = Stack([
        JointLimits(robot, gain=1.0, margin=0.05),
        FramePosition(robot, "end_effector", ee_goal, gain=0.5),
        JointsOnly(FramePosition(robot, "rear", rear_goal, gain=0.5)),
        JointPosture(robot, gain=0.1),
    ])

    for resolution in (SRMTP(damping=1e-3), HQP(solver="daqp")):
        sol = resolution.solve(stack, state)
        print(f"{sol.resolution}: |zeta| = {np.linalg.norm(sol.zeta):.4f}, "
              f"solve {1e6 * sol.time_s:.0f} us")
        for level in sol.levels:
            print(f"  {level.name:34s} residual {level.residual:.2e}  rank {level.rank}  "
                  f"active {list(level.active)}  {level.status}")


if __name__ == "__main__":
    main()
