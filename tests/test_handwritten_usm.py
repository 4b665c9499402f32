"""A USM the project did not generate (tests/data/lamprey.xml: 5 modules, 4 joints, 5
thrusters, asymmetric limits, its own names mapped with ``frames=``): its thrusters,
limits, allocation and simulation, and a collision-avoidance scenario with relative
paths run from another folder."""

from __future__ import annotations

import json
import math
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

from usm_qp import Robot
from usm_qp.control.allocation import AllocationParams, ThrustAllocator
from usm_qp.kinematics.mujoco_convert import qpos_from_q, tau_from_qfrc
from usm_qp.simulation import Simulator

LAMPREY = Path(__file__).resolve().parent / "data" / "lamprey.xml"
FRAMES = {"base": "hub_origin", "end_effector": "nose", "rear": "tail_tip"}


@pytest.fixture(scope="module")
def lamprey() -> Robot:
    return Robot.from_mjcf(LAMPREY, frames=FRAMES)


@pytest.fixture(scope="module")
def mj() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(LAMPREY))


def _bent(robot, rng):
    return robot.random_configuration(rng, margin=0.1)


def test_layout_from_the_file_in_its_own_names(lamprey):
    assert [m.name for m in lamprey.modules] == ["stern_hull", "hub_hull", "mid_hull",
                                                 "fore_hull", "head_hull"]
    assert lamprey.rear_modules == ("stern_hull",)
    assert lamprey.thruster_names == ["hub_port", "stern_vert", "hub_stbd", "fore_lat",
                                      "head_vert"]  # actuator order, servos interleaved
    assert (lamprey.n_joints, lamprey.n_thrusters) == (4, 5)
    assert lamprey.roles == {**FRAMES, "cap_e": "nose", "cap_b": "hub_origin",
                             "cap_r": "tail_tip"}
    mid = lamprey.modules[2]  # no volume numeric: its capsule's volume
    assert mid.shape == "capsule" and mid.length == pytest.approx(0.4)
    assert mid.volume == pytest.approx(math.pi * 0.09**2 * 0.4 + 4 / 3 * math.pi * 0.09**3,
                                       rel=1e-12)
    assert 1026.0 * lamprey.total_volume == pytest.approx(lamprey.total_mass, rel=1e-9)


def test_thrust_limits_are_the_files_ctrlranges_within_its_forceranges(lamprey):
    """Read from the XML text here, independently of MuJoCo's compiler."""
    lower, upper = [], []
    for motor in ET.parse(LAMPREY).getroot().iter("motor"):
        lo, hi = (float(v) for v in motor.get("ctrlrange").split())
        if motor.get("forcerange"):
            flo, fhi = (float(v) for v in motor.get("forcerange").split())
            lo, hi = max(lo, flo), min(hi, fhi)
        lower.append(lo)
        upper.append(hi)
    np.testing.assert_array_equal(lamprey.thrust_limits[0], lower)
    np.testing.assert_array_equal(lamprey.thrust_limits[1], upper)
    assert lower == [-25.0, -20.0, -20.0, -30.0, -15.0] and upper[2] == 45.0


def test_thruster_matrix_is_mujocos_actuator_wrench(lamprey, mj, rng):
    """T(q) column j = the base rows of MuJoCo's generalised force for a unit control of
    thruster j: from qfrc_actuator and from the actuator moment matrix; at a control
    beyond the forcerange, MuJoCo's force is the limit that thrust_limits reports."""
    data = mujoco.MjData(mj)
    for _ in range(10):
        q = _bent(lamprey, rng)
        T = lamprey.thruster_matrix(q)
        data.qpos[:] = qpos_from_q(q)
        mujoco.mj_forward(mj, data)
        moment = np.zeros((mj.nu, mj.nv))
        mujoco.mju_sparse2dense(moment, data.actuator_moment, data.moment_rownnz,
                                data.moment_rowadr, data.moment_colind)
        for j, a in enumerate(lamprey.layout.thrusters.actuator_ids):
            np.testing.assert_allclose(T[:, j], tau_from_qfrc(q, moment[a])[:6], atol=1e-12)
            data.ctrl[:] = 0.0
            for i, joint in enumerate(lamprey.joint_names):
                data.ctrl[lamprey.layout.servo_ids[joint]] = q[7 + i]
            data.ctrl[a] = 1.0
            mujoco.mj_forward(mj, data)
            np.testing.assert_allclose(T[:, j], tau_from_qfrc(q, data.qfrc_actuator)[:6],
                                       atol=1e-12)
        stbd = lamprey.thruster_names.index("hub_stbd")
        data.ctrl[lamprey.layout.thrusters.actuator_ids[stbd]] = 50.0  # forcerange: 45 N
        mujoco.mj_forward(mj, data)
        assert data.actuator_force[lamprey.layout.thrusters.actuator_ids[stbd]] == 45.0


def test_qp_allocation_within_asymmetric_bounds_and_exact_when_feasible(lamprey, rng):
    qp = ThrustAllocator.from_params(AllocationParams(method="qp"), lamprey)
    pinv = ThrustAllocator.from_params(AllocationParams(method="pinv"), lamprey)
    lower, upper = lamprey.thrust_limits
    for _ in range(20):
        T = lamprey.thruster_matrix(_bent(lamprey, rng))
        for _ in range(20):
            feasible = T @ rng.uniform(lower, upper)
            a = qp.allocate(T, feasible)
            assert a.error <= 1e-6
            assert np.all(a.u >= lower - 1e-9) and np.all(a.u <= upper + 1e-9)
            far = T @ rng.uniform(3 * lower, 3 * upper) + rng.normal(size=6)
            b, c = qp.allocate(T, far), pinv.allocate(T, far)
            assert np.all(b.u >= lower - 1e-9) and np.all(b.u <= upper + 1e-9)
            assert b.error <= c.error + 1e-9


def test_simulator_drives_interleaved_servos_and_clips_each_thruster(lamprey):
    sim = Simulator(lamprey)
    q = lamprey.neutral()
    sim.reset(q)
    ref = np.array([0.3, -0.2, 0.25, -0.4])
    sim.step(3.0, np.zeros(5), ref)
    np.testing.assert_allclose(sim.q[7:], ref, atol=np.radians(1.0))
    sim.step(0.01, np.full(5, 1e3))
    np.testing.assert_array_equal(sim.thrust, lamprey.thrust_limits[1])
    sim.step(0.01, np.full(5, -1e3))
    np.testing.assert_array_equal(sim.thrust, lamprey.thrust_limits[0])


SCENARIO = """name = "lamprey_ca"
description = "hand-written USM past a post (relative robot and scene paths)"
duration_s = 60.0
robot = "../robot/lamprey.xml"
resolution = "srmtp"

[frames]
base = "hub_origin"
end_effector = "nose"
rear = "tail_tip"

[initial]
position = [0.0, 0.0, 0.0]

[simulation]
thruster_tau_s = 0.1
hydro_hz = 100.0

[control]
mode = "collision_avoidance"

[control.dynamic]
kp = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
ki = [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]

[avoidance]
scene = "../scene/post.xml"
goal = [9.0, 0.4, 0.0]
radius = 0.8

[allocation]
method = "qp"
min_singular_value = 0.01
"""
POST = """<mujoco model="post">
  <worldbody>
    <body name="obstacle_post" pos="5 0 0">
      <geom name="obstacle_post_0" type="cylinder" size="0.4 3" contype="0" conaffinity="1"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_collision_avoidance_scenario_from_another_folder(tmp_path, monkeypatch, lamprey):
    """The scenario names its robot and an obstacle-only scene by paths relative to itself;
    run with the CLI from an unrelated folder: exit 0, no contact, goal reached, thrust
    within the MJCF's own limits."""
    from usm_qp.cli import main

    for folder in ("robot", "scene", "tasks", "elsewhere"):
        (tmp_path / folder).mkdir()
    shutil.copy(LAMPREY, tmp_path / "robot" / "lamprey.xml")
    (tmp_path / "scene" / "post.xml").write_text(POST)
    (tmp_path / "tasks" / "lamprey_ca.toml").write_text(SCENARIO)
    monkeypatch.chdir(tmp_path / "elsewhere")
    assert main(["run", "../tasks/lamprey_ca.toml", "--out", "out"]) == 0
    metrics = json.loads(Path("out/metrics.json").read_text())
    assert metrics["collisions"] == 0 and metrics["goal_reached"]
    assert metrics["min_distance"] > 0.3
    series = np.load("out/timeseries.npz")
    lower, upper = lamprey.thrust_limits
    for key in ("thrust", "thrust_cmd"):
        assert np.all(series[key] >= lower - 1e-9) and np.all(series[key] <= upper + 1e-9)
    assert series["contacts"].sum() == 0
