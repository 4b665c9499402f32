"""A new task in 15 lines: hold a frame at a depth (one row), solved by the HQP.

A task supplies its value sigma(q) and Jacobian J (thesis eq. 3.1-3.2); FeedbackTask
validates the name, dimension and gain and turns them into the CLIK rows
J zeta = K (sigma_d - sigma) (eq. 3.4). The script checks the Jacobian against finite
differences on the manifold, then solves a stack with it and checks the row holds.

    python examples/custom_task.py
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from usm_qp import DEFAULT_ROBOT, Robot
from usm_qp.resolutions import HQP
from usm_qp.stack import Stack
from usm_qp.tasks import FeedbackTask, FramePosition, JointPosture


class Depth(FeedbackTask):
    """z of a frame in the world [m] (depth is -z), desired -depth (thesis eq. 3.4)."""

    def __init__(self, robot: Robot, frame: str, depth: float, gain: float = 1.0):
        super().__init__(f"depth[{frame}]", dim=1, gain=gain, desired=[-depth])
        self.frame = robot.frame_id(frame)  # FrameNotFound on a bad name

    def value(self, state) -> np.ndarray:
        """sigma = z [m] of the frame origin in the world."""
        return state.data.oMf[self.frame].translation[2:3].copy()

    def jacobian(self, state) -> np.ndarray:
        """The z row of the frame's world-aligned position Jacobian, 1 x nv."""
        return state.frame_jacobian(self.frame, "world")[2:3]


def main() -> None:
    robot = Robot.from_mjcf(DEFAULT_ROBOT)
    rng = np.random.default_rng(0)
    q = robot.random_configuration(rng, margin=0.2)
    state = robot.state(q)
    task = Depth(robot, "end_effector", depth=2.0, gain=0.5)

    zeta = rng.normal(size=robot.nv)  # finite differences along a random direction
    h = 1e-6
    plus = robot.state(pin.integrate(robot.model, q, h * zeta))
    minus = robot.state(pin.integrate(robot.model, q, -h * zeta))
    fd = (task.value(plus) - task.value(minus)) / (2 * h)
    assert np.allclose(task.jacobian(state) @ zeta, fd, atol=1e-7), "Jacobian is wrong"

    rear = FramePosition(robot, "rear", state.position("rear"), gain=0.5)
    stack = Stack([task, rear, JointPosture(robot, gain=0.1)])
    solution = HQP(solver="daqp").solve(stack, state)
    rows = task.rows(state)
    assert np.allclose(rows.J @ solution.zeta, rows.target, atol=1e-8)
    print(f"depth {-task.value(state)[0]:.3f} m -> commanded rate "
          f"{(rows.J @ solution.zeta)[0]:+.4f} m/s (target {rows.target[0]:+.4f}); "
          f"residuals {np.round(solution.residuals, 6).tolist()}")


if __name__ == "__main__":
    main()
