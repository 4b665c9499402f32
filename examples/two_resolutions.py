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

    solutions = {}
    for resolution in (SRMTP(damping=0.0), HQP(solver="daqp")):
        sol = solutions[resolution.name] = resolution.solve(stack, state)
        print(f"{sol.resolution}: |zeta| = {np.linalg.norm(sol.zeta):.4f}, "
              f"solve {1e6 * sol.time_s:.0f} us")
        for level in sol.levels:
            print(f"  {level.name:34s} residual {level.residual:.2e}  rank {level.rank}  "
                  f"active {list(level.active)}  {level.status}")
    # what the two resolutions promise: the top levels are met by both, and the HQP's
    # residuals are lexicographically no worse than eq. 3.5's
    srmtp, hqp = solutions["srmtp"].residuals, solutions["hqp"].residuals
    assert srmtp[0] < 1e-6 and hqp[0] < 1e-6, (srmtp, hqp)
    first_difference = next((k for k in range(len(hqp)) if abs(hqp[k] - srmtp[k]) > 1e-6),
                            None)
    assert first_difference is None or hqp[first_difference] < srmtp[first_difference]
    print("checked: top level met by both; HQP lexicographically no worse than SRMTP")


if __name__ == "__main__":
    main()
