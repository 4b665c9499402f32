"""The USM generator: the shipped robots are its output, the Eely is physically the
hand-written model it replaced, and every member of the family meets the MJCF contract
with the thesis' joint-sign convention and MuJoCo-equal thruster wrenches."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from usm_qp import Robot
from usm_qp.kinematics.generator import ThrusterSpec, USMSpec, usm_xml
from usm_qp.kinematics.mujoco_convert import qpos_from_q, tau_from_qfrc
from usm_qp.paths import DEFAULT_ROBOT, ROBOTS_DIR

HERE = Path(__file__).resolve().parent
REFERENCE = HERE / "data" / "eely_reference.xml"  # the Eely as written before the generator
SKIP = ("name", "numeric", "nnumeric", "text", "tuple", "signature")


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROBOTS_DIR / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def model_arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Every numeric array of a compiled MuJoCo model (names and custom data left out)."""
    out = {}
    for key in dir(model):
        if key.startswith("_") or key.startswith(SKIP):
            continue
        value = getattr(model, key)
        if isinstance(value, np.ndarray):
            out[key] = value
    return out


@pytest.mark.parametrize("script, robot", [("make_eely", "eely.xml"), ("make_usm7", "usm7.xml")])
def test_shipped_robots_are_the_generators_output(script, robot):
    module = _script(script)
    spec = module.EELY if script == "make_eely" else module.USM7
    assert usm_xml(spec) == (ROBOTS_DIR / robot).read_text()


def test_generated_eely_is_physically_the_hand_written_one():
    """Every compiled MuJoCo array and every Pinocchio inertia and placement are equal
    (bitwise) to those of the Eely as written before the generator existed."""
    new, old = (mujoco.MjModel.from_xml_path(str(p)) for p in (DEFAULT_ROBOT, REFERENCE))
    a, b = model_arrays(new), model_arrays(old)
    assert a.keys() == b.keys() and len(a) > 100
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    for field in ("timestep", "gravity", "integrator", "density", "viscosity"):
        assert np.array_equal(getattr(new.opt, field), getattr(old.opt, field))
    pn, po = (pin.buildModelFromMJCF(str(p)) for p in (DEFAULT_ROBOT, REFERENCE))
    for i in range(pn.njoints):
        assert pn.inertias[i] == po.inertias[i] and pn.jointPlacements[i] == po.jointPlacements[i]
    assert [f.placement for f in pn.frames] == [f.placement for f in po.frames]


def test_eely_volumes_make_it_neutral_to_the_bit():
    robot = Robot.from_mjcf(DEFAULT_ROBOT)
    table_litres = _script("make_eely").VOLUMES_L
    for module, litres in zip(robot.modules, table_litres, strict=True):
        assert 1026.0 * module.volume == module.mass  # exactly: buoyancy = weight
        assert module.volume == pytest.approx(litres * 1e-3, rel=1e-12)


def _random_spec(rng: np.random.Generator, k: int) -> USMSpec:
    n = int(rng.integers(2, 11))
    lengths = tuple(float(v) for v in rng.uniform(0.1, 0.8, n))
    thrusters = []
    for _ in range(int(rng.integers(1, 8))):
        module = int(rng.integers(0, n))
        pos = (float(rng.uniform(0, lengths[module])), float(rng.uniform(-0.05, 0.05)), 0.0)
        lower = -float(rng.uniform(5, 50))
        thrusters.append(ThrusterSpec(module, pos, str(rng.choice(["+x", "-x", "+y", "-y",
                                                                    "+z", "-z"])),
                                      lower, float(rng.uniform(5, 60))))
    return USMSpec(name=f"random_{k}", lengths=lengths, centre=int(rng.integers(0, n)),
                   joint_axes="".join(rng.choice(["Y", "Z"], n - 1)), thrusters=tuple(thrusters),
                   radius=tuple(float(v) for v in rng.uniform(0.05, 0.12, n)),
                   joint_limit=float(rng.uniform(0.3, 1.5)))


@pytest.mark.parametrize("k", range(8))
def test_every_generated_usm_meets_the_contract(tmp_path, k):
    """Random members of the family: they load (the contract holds), have the spec's
    counts, limits and neutral buoyancy, T(q) equals MuJoCo's actuator wrench, and a
    positive q_i turns module i relative to module i-1 about the joint's +axis."""
    rng = np.random.default_rng(100 + k)
    spec = _random_spec(rng, k)
    path = tmp_path / f"{spec.name}.xml"
    path.write_text(usm_xml(spec))
    robot = Robot.from_mjcf(path)
    n = len(spec.lengths)
    assert (len(robot.modules), robot.n_joints, robot.n_thrusters) == (n, n - 1,
                                                                        len(spec.thrusters))
    assert [m.body for m in robot.modules] == [f"module_{i}" for i in range(n)]
    assert robot.rear_modules == tuple(f"module_{i}" for i in range(spec.centre))
    lower, upper = robot.thrust_limits
    np.testing.assert_allclose(lower, [t.lower for t in spec.thrusters], rtol=1e-9)  # 10 digits
    np.testing.assert_allclose(upper, [t.upper for t in spec.thrusters], rtol=1e-9)
    assert 1026.0 * robot.total_volume == pytest.approx(robot.total_mass, rel=1e-12)
    mj = mujoco.MjModel.from_xml_path(str(path))
    q = robot.random_configuration(rng)
    _check_thruster_wrenches(robot, mj, q)
    _check_joint_signs(robot, spec, rng)


def _check_thruster_wrenches(robot: Robot, mj: mujoco.MjModel, q: np.ndarray) -> None:
    T = robot.thruster_matrix(q)
    for j, actuator in enumerate(robot.layout.thrusters.actuator_ids):
        data = mujoco.MjData(mj)
        data.qpos[:] = qpos_from_q(q)
        for i, joint in enumerate(robot.joint_names):  # servos at their setpoint
            data.ctrl[robot.layout.servo_ids[joint]] = q[7 + i]
        data.ctrl[actuator] = 1.0
        mujoco.mj_forward(mj, data)
        np.testing.assert_allclose(T[:, j], tau_from_qfrc(q, data.qfrc_actuator)[:6],
                                   atol=1e-9)


def _check_joint_signs(robot: Robot, spec: USMSpec, rng: np.random.Generator) -> None:
    axes = {"Y": np.array([0.0, 1.0, 0.0]), "Z": np.array([0.0, 0.0, 1.0])}
    for i in range(1, len(spec.lengths)):
        q = robot.neutral()
        angle = float(rng.uniform(-spec.joint_limit, spec.joint_limit))
        q[7 + robot.joint_names.index(f"joint_{i}")] = angle
        state = robot.state(q)
        R = [state.data.oMf[robot.model.getFrameId(f"module_{k}", pin.FrameType.BODY)].rotation
             for k in (i - 1, i)]
        expected = pin.AngleAxis(angle, axes[spec.joint_axes[i - 1]]).toRotationMatrix()
        np.testing.assert_allclose(R[0].T @ R[1], expected, atol=1e-12)


@pytest.mark.parametrize("change, message", [
    ({"lengths": (0.5,)}, "at least 2 modules"),
    ({"centre": 9}, "centre"),
    ({"joint_axes": "ZX"}, "joint_axes"),
    ({"radius": (0.1,)}, "radius"),
    ({"thrusters": (ThrusterSpec(0, (0, 0, 0), "+w"),)}, "thruster 1"),
])
def test_bad_specs_are_refused(change, message):
    from usm_qp.errors import ModelError

    base = {"name": "bad", "lengths": (0.5, 0.5), "centre": 0, "joint_axes": "Z",
            "thrusters": (ThrusterSpec(0, (0.1, 0, 0), "+x"),)}
    with pytest.raises(ModelError, match=message):
        USMSpec(**(base | change))


def test_the_joint_limit_is_written_in_radians(tmp_path):
    spec = USMSpec(name="two", lengths=(0.5, 0.5), centre=0, joint_axes="Y",
                   thrusters=(ThrusterSpec(1, (0.1, 0, 0), "+x", -10.0, 20.0),),
                   joint_limit=math.radians(30.0))
    path = tmp_path / "two.xml"
    path.write_text(usm_xml(spec))
    robot = Robot.from_mjcf(path)
    np.testing.assert_allclose(robot.joint_upper, [math.radians(30.0)], rtol=1e-9)
    assert robot.rear_modules == () and robot.roles["rear"] == "rear"
