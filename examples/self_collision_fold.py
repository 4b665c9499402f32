"""Fold the Eely into itself, with and without the self-collision task, under both resolutions.

A pure-Python kinematic loop (q = robot.integrate(q, zeta, dt), no dynamics) on the
joints only (the base is not commanded); two cases make the body fold:

* ``coil``: a joint posture that brings the head onto the tail (every yaw joint at its
  65 deg limit, the pitch joints bending the two ends towards each other);
* ``head to tail``: the end effector and the tail tip both sent to one point beside the
  body (position tasks on the joints only, thesis eq. 4.13).

Stack: joint limits > [SelfCollision] > the case's task(s). HQP with the damper form,
SRMTP with the switched form, the task's defaults (d_s = 0.05 m, d_i = 0.3 m, xi = 0.5
m/s). Prints the minimum distance between guarded (non-adjacent) modules over each run
and checks that the task keeps it at d_s (the switched form: within one tick's approach)
wherever the run without it comes closer. Run headless:

    python examples/self_collision_fold.py
"""

from __future__ import annotations

import numpy as np

from usm_qp import DEFAULT_ROBOT, HQP, SRMTP, Robot, SelfCollision, Stack
from usm_qp.collision import ModulePairs
from usm_qp.tasks import FramePosition, JointLimits, JointPosture, JointsOnly

COIL = np.deg2rad([65.0, -41.0, 65.0, -4.0, -65.0, 65.0, -65.0, 19.0])  # joint_names order
MEETING_POINT = np.array([0.17, -0.84, -0.53])  # [m] world, beside the upright body
DT, STEPS = 0.05, 300  # [s]
SAFETY = 0.05  # [m], SelfCollision's default d_s


def case_tasks(robot: Robot, case: str) -> list:
    """The task(s) that fold the body in ``case``."""
    if case == "coil":
        return [JointPosture(robot, COIL, gain=0.5)]
    return [JointsOnly(FramePosition(robot, frame, MEETING_POINT, gain=0.5))
            for frame in ("end_effector", "rear")]


def closest_approach(robot: Robot, case: str, resolution, form: str | None) -> float:
    """Minimum guarded module-module distance [m] over the loop (None: no task)."""
    levels = [JointLimits(robot, gain=1.0, margin=0.0)]
    if form is not None:
        levels.append(SelfCollision(robot, form=form))
    levels.append(case_tasks(robot, case))
    stack = Stack(levels)
    measure = ModulePairs(robot, safety=SAFETY)  # the same guarded pairs as the task's
    q = robot.neutral()
    closest = np.inf
    for _ in range(STEPS):
        state = robot.state(q)  # kinematics once per tick, shared by every task
        closest = min(closest, float(measure.distances(state).distance.min()))
        zeta = resolution.solve(stack, state).zeta
        q = robot.integrate(q, zeta, DT)
    return closest


def main() -> None:
    """Print the table of docs/collision.md and check the task's promise."""
    robot = Robot.from_mjcf(DEFAULT_ROBOT)
    print("| case | resolution (form) | closest, without [m] | closest, with [m] |")
    print("|---|---|---|---|")
    for case in ("coil", "head to tail"):
        for resolution, form in ((HQP(solver="daqp"), "damper"),
                                 (SRMTP(damping=1e-2), "switched")):
            without = closest_approach(robot, case, resolution, None)
            with_task = closest_approach(robot, case, resolution, form)
            print(f"| {case} | {resolution.name} ({form}) | {without:.4f} | {with_task:.4f} |")
            if without < SAFETY:  # the body did fold: the task must have held it off
                dip = 0.0 if form == "damper" else 2e-3  # one tick's approach at most
                assert with_task >= SAFETY - dip - 1e-4, (case, form, with_task)
    print(f"checked: wherever the body folds closer than d_s = {SAFETY} m without the task, "
          "the task keeps every guarded pair at d_s")


if __name__ == "__main__":
    main()
