"""The same HQP stack on every installed QP back-end: agreement and solve time.

Level 1: velocity-damper-like inequalities (raw rows), level 2: end-effector position,
level 3: rear position, level 4: posture. Swapping the back-end is one argument.

    python examples/solver_comparison.py
"""

from __future__ import annotations

import time

import numpy as np

from usm_qp import DEFAULT_ROBOT, Robot
from usm_qp.resolutions import HQP
from usm_qp.solvers import available_solvers
from usm_qp.stack import Stack
from usm_qp.tasks import FramePosition, JointPosture, LinearInequality


def main() -> None:
    robot = Robot.from_mjcf(DEFAULT_ROBOT)
    rng = np.random.default_rng(3)
    q = robot.random_configuration(rng, margin=0.2)
    state = robot.state(q)
    A = rng.normal(size=(4, robot.nv))
    stack = Stack([
        LinearInequality(A, np.full(4, 0.05), name="obstacle-like rows"),
        FramePosition(robot, "end_effector", state.position("end_effector") + [0.3, 0, 0]),
        FramePosition(robot, "rear", state.position("rear") + [0, 0.2, 0]),
        JointPosture(robot, gain=0.2),
    ])
    levels = stack.evaluate(state)
    results = {}
    for name in available_solvers():
        hqp = HQP(solver=name)
        times = []
        for _ in range(20):
            start = time.perf_counter()
            results[name] = hqp.solve_levels(levels).zeta
            times.append(time.perf_counter() - start)
        print(f"{name:9s} median {1e6 * np.median(times):7.0f} us")
    reference = results["daqp"]
    for name, zeta in results.items():
        gap = np.abs(zeta - reference).max()
        print(f"{name:9s} max |zeta - zeta_daqp| = {gap:.1e}")
        assert gap < 1e-4, f"{name} disagrees with daqp by {gap}"
    assert np.all(A @ reference <= 0.05 + 1e-8)  # level 1 holds
    print(f"{len(results)} back-ends agree")


if __name__ == "__main__":
    main()
