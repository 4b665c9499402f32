"""Per-thruster thrust allocation on a USM of your own (not the Eely).

A 4-module USM is generated (usm_qp.kinematics.generator) with four thrusters of
different, asymmetric limits; its T(q) (thesis eq. 3.10-3.12) comes from the MJCF's
site-attached motors, its limits from their ctrlranges. The damped pseudoinverse + clip
(thesis eq. 3.13) and the saturated QP then allocate the same wrenches: the QP
reproduces every wrench the limits allow exactly, and both keep each thruster within its
own limits. Run: python examples/thrust_allocation.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from usm_qp import Robot, ThrustAllocator
from usm_qp.control.allocation import AllocationParams
from usm_qp.kinematics.generator import ThrusterSpec, USMSpec, usm_xml

SPEC = USMSpec(
    name="usm4", lengths=(0.5, 0.15, 0.6, 0.45), centre=2, joint_axes="ZYZ", radius=0.08,
    thrusters=(
        ThrusterSpec(0, (0.25, 0.0, 0.0), "+z", -10.0, 30.0),   # tail: heave, pitch
        ThrusterSpec(2, (0.30, -0.1, 0.0), "+x", -20.0, 60.0),  # base, port: surge
        ThrusterSpec(2, (0.30, 0.1, 0.0), "+x", -20.0, 60.0),   # base, starboard: surge
        ThrusterSpec(3, (0.20, 0.0, 0.0), "+y", -25.0, 25.0),   # front: sway, yaw
    ))


def main() -> None:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "usm4.xml"
        path.write_text(usm_xml(SPEC))
        robot = Robot.from_mjcf(path)
    lower, upper = robot.thrust_limits  # [N], from each motor's ctrlrange
    q = robot.neutral()
    q[7:] = np.radians([25.0, -15.0, 20.0])
    T = robot.thruster_matrix(q)  # 6 x 4: base wrench per newton of each thruster
    qp = ThrustAllocator.from_params(AllocationParams(method="qp"), robot)
    pinv = ThrustAllocator.from_params(AllocationParams(method="pinv"), robot)
    print(f"{robot.n_thrusters} thrusters, limits [N]: "
          + ", ".join(f"[{lo:g}, {hi:g}]" for lo, hi in zip(lower, upper, strict=True)))
    rng = np.random.default_rng(0)
    for label, u_true in (("reachable", rng.uniform(lower, upper)),
                          ("too strong", 2.0 * upper)):
        tau = T @ u_true  # a wrench made by thrust inside (or beyond) the limits
        for name, allocator in (("qp", qp), ("pinv", pinv)):
            result = allocator.allocate(T, tau)
            assert np.all(result.u >= lower - 1e-9) and np.all(result.u <= upper + 1e-9)
            print(f"{label:10s} {name:4s} u = {np.round(result.u, 2)} N, "
                  f"wrench error {result.error:.2e}, at a limit: "
                  f"{result.saturated_thrusters.astype(int)}")
        if label == "reachable":
            assert qp.allocate(T, tau).error < 1e-6  # the QP reproduces it exactly
    # limits of your own: one number for all thrusters, or one per thruster, within the robot's
    gentle = ThrustAllocator.from_params(AllocationParams(method="qp", u_max=(20, 40, 40, 15)),
                                         robot)
    print("u_max (20, 40, 40, 15), u_min -u_max within the robot's:", gentle.limits(4))


if __name__ == "__main__":
    main()
