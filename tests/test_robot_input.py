"""The USM contract of docs/robot.md: what a user may name and order freely, and one clear
one-line ModelError (naming the file and the element) for every violation."""

from __future__ import annotations

import numpy as np
import pytest

from usm_qp import DEFAULT_ROBOT, FrameNotFound, ModelError, Robot
from usm_qp.errors import StateError
from usm_qp.kinematics.mujoco_convert import (
    q_from_qpos,
    qfrc_from_tau,
    qpos_from_q,
    qvel_from_zeta,
    tau_from_qfrc,
    zeta_from_qvel,
)
from usm_qp.simulation import Simulator

EELY = DEFAULT_ROBOT.read_text()
FREE_BODY = '<body name="extra" pos="5 0 0"><freejoint/><geom type="sphere" size="0.1"/></body>'


def _write(tmp_path, text: str, name: str = "robot.xml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _edited(tmp_path, *pairs: tuple[str, str]):
    text = EELY
    for old, new in pairs:
        assert old in text, old
        text = text.replace(old, new, 1)
    return _write(tmp_path, text)


def _refused(path, match: str, frames=None) -> str:
    with pytest.raises(ModelError, match=match) as info:
        Robot.from_mjcf(path, frames=frames)
    message = str(info.value)
    assert "\n" not in message and str(path.name) in message
    return message


VIOLATIONS = {
    "a body without a collision geom": (
        [('<geom name="module_5" class="module"', '<geom name="module_5" class="module" '
          'contype="0"')], "module body 'module_5' has 0 collision geoms"),
    "a joint without a servo": (
        [('<position name="servo_3" joint="joint_3" kp="400" kv="20" ctrllimited="true" '
          'ctrlrange="-1.134464014 1.134464014"/>', "")], "joint 'joint_3' has no servo"),
    "two free joints": ([("  </worldbody>", f"  {FREE_BODY}\n  </worldbody>")],
                        "exactly one free joint"),
    "a body outside the robot": (
        [("  </worldbody>", '  <body name="rock" pos="5 0 0"><geom type="box" size="1 1 1"/>'
          "</body>\n  </worldbody>")], "body 'rock' is not part of the USM"),
    "a ball joint": ([('<joint name="joint_5" class="servo" axis="0 0 1"/>',
                       '<joint name="joint_5" type="ball"/>')], "joint 'joint_5' is a ball"),
    "a branching tree": (
        [('<body name="module_7" pos="0.584 0 0">', '<body name="fin" pos="0.3 0 0">'
          '<joint name="fin_joint" class="servo" axis="0 0 1"/><geom name="fin" '
          'class="module" zaxis="1 0 0" size="0.02 0.05"/></body>'
          '<body name="module_7" pos="0.584 0 0">')], "body 'module_6' has 2 child bodies"),
    "a box module": ([('<geom name="module_5" class="module" pos="0.052 0 0" zaxis="1 0 0" '
                       'size="0.085 0.052"/>', '<geom name="module_5" class="module" '
                       'type="box" size="0.05 0.05 0.05"/>')],
                     "module geom 'module_5' .* is a box"),
    "an unnamed module geom": ([('<geom name="module_5" class="module"', '<geom '
                                 'class="module"')], "body 'module_5' needs a name"),
    "a module across its body": ([('class="module" pos="0.052 0 0" zaxis="1 0 0"',
                                   'class="module" pos="0.052 0 0" zaxis="0 0 1"')],
                                 "module geom 'module_5' must lie along its body's x axis"),
    "a thruster without limits": (
        [('site="thruster_1" gear="1 0 0 0 0 0" ctrllimited="true"',
          'site="thruster_1" gear="1 0 0 0 0 0" ctrllimited="false"')],
        "thruster actuator 'thruster_1' on site 'thruster_1' has no ctrlrange"),
    "a thruster range without 0": (
        [('site="thruster_1" gear="1 0 0 0 0 0" ctrllimited="true" ctrlrange="-40 40"',
          'site="thruster_1" gear="1 0 0 0 0 0" ctrllimited="true" ctrlrange="5 40"')],
        "thruster actuator 'thruster_1' .* range \\[5, 40\\] N must contain 0"),
    "a thruster that is not a motor": (
        [('<motor name="thruster_1" site="thruster_1"',
          '<general name="thruster_1" gainprm="2" site="thruster_1"')],
        "thruster actuator 'thruster_1' on site 'thruster_1' must be a <motor>"),
    "a thruster with a refsite": (
        [('<motor name="thruster_1" site="thruster_1"',
          '<motor name="thruster_1" refsite="base" site="thruster_1"')],
        "thruster actuator 'thruster_1' has a refsite"),
    "a joint motor instead of a servo": (
        [('<position name="servo_2" joint="joint_2" kp="400" kv="20"',
          '<motor name="servo_2" joint="joint_2"')],
        "actuator 'servo_2' on joint 'joint_2' is not a position servo"),
    "two servos on one joint": (
        [("  </actuator>", '    <position name="servo_2b" joint="joint_2" kp="10"/>\n'
          "  </actuator>")], "joint 'joint_2' has two servos, 'servo_2' and 'servo_2b'"),
    "a joint without a range": (
        [('<joint name="joint_4" class="servo" axis="0 -1 0"/>',
          '<joint name="joint_4" class="servo" limited="false" axis="0 -1 0"/>')],
        "joint 'joint_4' has no range"),
    "no rear site": ([('<site name="rear"', '<site name="tail"')],
                     "no site for the role 'rear'"),
    "a base site off the root": (
        [('<site name="base" pos="0 0 0"/>', ""),
         ('<site name="end_effector"', '<site name="base" pos="0 0 0"/><site '
          'name="end_effector"')], "site 'base' .* must sit on the root body 'module_4'"),
    "a non-positive volume": (
        [("<custom>", '<custom>\n    <numeric name="volume_module_9" data="-1"/>')],
        "numeric 'volume_module_9' must be one positive volume"),
    "a volume of no body": (
        [("<custom>", '<custom>\n    <numeric name="volume_fin" data="0.1"/>')],
        "numeric 'volume_fin': no body named 'fin'"),
}


@pytest.mark.parametrize("case", VIOLATIONS, ids=list(VIOLATIONS))
def test_each_violation_is_one_model_error_naming_the_element(tmp_path, case):
    edits, match = VIOLATIONS[case]
    _refused(_edited(tmp_path, *edits), match)


@pytest.mark.parametrize("frames, match", [
    ({"nose": "end_effector"}, "unknown role 'nose'"),
    ({"end_effector": "tip"}, "role 'end_effector' maps to 'tip', which is not a site"),
    ({"base": "cap_b"}, "role 'base' maps to site 'cap_b', but a site named 'base' exists"),
    ({"end_effector": "thruster_6", "rear": "tail"},
     "end_effector site sits on body 'module_6', which is not the end of its chain"),
    ({"end_effector": "nose", "rear": "cap_e"}, "lie on the same chain"),
])
def test_bad_frames_are_refused(tmp_path, frames, match):
    text = EELY.replace('<site name="rear"', '<site name="tail"')
    _refused(_write(tmp_path, text.replace('<site name="end_effector"', '<site name="nose"')),
             match, frames)


def test_missing_and_malformed_files(tmp_path):
    _refused(tmp_path / "nope.xml", "nope.xml.*not found")
    _refused(_write(tmp_path, "<mujoco><worldbody><body></worldbody>", "bad.xml"),
             "bad.xml.*malformed")


def test_own_names_for_geoms_thruster_sites_and_bodies(tmp_path, robot):
    """Modules take their collision geoms' names (whatever they are), thrusters their
    sites' names; bodies and geoms may be named apart; the simulator follows."""
    text = EELY
    for i in range(9):
        text = text.replace(f'<geom name="module_{i}"', f'<geom name="hull_{i}"')
    for j in range(1, 8):
        text = text.replace(f'"thruster_{j}"', f'"prop_{chr(96 + j)}"')
    renamed = Robot.from_mjcf(_write(tmp_path, text))
    assert [m.name for m in renamed.modules] == [f"hull_{i}" for i in range(9)]
    assert [m.body for m in renamed.modules] == [m.body for m in robot.modules]
    assert renamed.thruster_names == [f"prop_{c}" for c in "abcdefg"]
    assert renamed.rear_modules == ("hull_0", "hull_1", "hull_2", "hull_3")
    q = robot.random_configuration(np.random.default_rng(3))
    np.testing.assert_array_equal(renamed.thruster_matrix(q), robot.thruster_matrix(q))
    a, b = Simulator(robot), Simulator(renamed)
    for sim in (a, b):
        sim.reset(q)
        sim.step(0.2, np.linspace(-30, 30, 7), q[7:] + 0.1)
    np.testing.assert_array_equal(a.data.qpos, b.data.qpos)


def test_servos_before_thrusters_simulate_the_same(tmp_path, robot):
    """Actuators in any order: the same commands give the same motion."""
    head, rest = EELY.split("  <actuator>\n")
    block, tail = rest.split("  </actuator>\n")
    lines = block.splitlines(keepends=True)
    shuffled = lines[7:][::-1] + lines[:7][::-1]  # servos first, both reversed
    reordered = Robot.from_mjcf(_write(tmp_path, head + "  <actuator>\n" + "".join(shuffled)
                                       + "  </actuator>\n" + tail))
    assert reordered.thruster_names == robot.thruster_names[::-1]
    assert list(reordered.layout.thrusters.actuator_ids) == list(range(8, 15))
    q = robot.random_configuration(np.random.default_rng(4))
    cmd = np.linspace(-30, 30, 7)
    a, b = Simulator(robot), Simulator(reordered)
    for sim, u in ((a, cmd), (b, cmd[::-1])):
        sim.reset(q)
        sim.step(0.3, u, q[7:] + 0.2)
    np.testing.assert_allclose(a.data.qpos, b.data.qpos, atol=1e-12)
    np.testing.assert_array_equal(a.thrust, b.thrust[::-1])


def test_roles_map_the_users_own_site_names(tmp_path, robot):
    text = EELY.replace('<site name="base"', '<site name="centre"')
    text = text.replace('<site name="end_effector"', '<site name="nose"')
    text = text.replace('<site name="rear"', '<site name="tail"')
    for cap in ("cap_e", "cap_b", "cap_r"):  # no CAP sites: they default to the roles
        text = text.replace(f'<site name="{cap}"', f'<site name="x_{cap}"')
    path = _write(tmp_path, text)
    _refused(path, "no site for the role 'base'")
    mine = Robot.from_mjcf(path, frames={"base": "centre", "end_effector": "nose",
                                         "rear": "tail"})
    assert mine.roles["cap_e"] == "nose" and mine.roles["cap_r"] == "tail"
    assert mine.cap_names == ("cap_e", "cap_b", "cap_r")
    assert mine.frame_id("base") == mine.frame_id("centre") == mine.frame_id("cap_b")
    q = robot.random_configuration(np.random.default_rng(5))
    for role, original in (("base", "base"), ("end_effector", "end_effector"),
                           ("rear", "rear"), ("cap_e", "end_effector"), ("cap_r", "rear")):
        np.testing.assert_array_equal(mine.placement(q, role), robot.placement(q, original))
        np.testing.assert_array_equal(mine.jacobian(q, role, "world"),
                                      robot.jacobian(q, original, "world"))
    with pytest.raises(FrameNotFound, match="unknown frame 'base_link'.*centre"):
        mine.frame_id("base_link")


def test_unknown_frame_lists_valid_names(robot):
    with pytest.raises(FrameNotFound, match="unknown frame 'nose'.*end_effector"):
        robot.placement(robot.neutral(), "nose")


@pytest.mark.parametrize("bad, match", [(np.zeros(3), "shape"), ("q", "not a numeric"),
                                        (None, "shape"), ([[1.0] * 16], "shape")])
def test_bad_configuration_is_a_state_error(robot, bad, match):
    with pytest.raises(StateError, match=match):
        robot.state(bad)
    q = robot.neutral()
    q[8] = np.nan
    with pytest.raises(StateError, match="NaN"):
        robot.state(q)


def test_state_q_is_read_only(robot):
    state = robot.state(robot.neutral())
    with pytest.raises(ValueError):
        state.q[0] = 1.0


def test_conversions_round_trip(robot, rng):
    q = robot.random_configuration(rng)
    qpos = qpos_from_q(q)
    assert qpos[3] == q[6] and np.all(qpos[4:7] == q[3:6])
    np.testing.assert_array_equal(q_from_qpos(qpos), q)
    zeta = rng.normal(size=robot.nv)
    np.testing.assert_allclose(zeta_from_qvel(q, qvel_from_zeta(q, zeta)), zeta, atol=1e-14)
    tau = rng.normal(size=robot.nv)
    qvel = qvel_from_zeta(q, zeta)
    qfrc = qfrc_from_tau(q, tau)
    assert qfrc @ qvel == pytest.approx(tau @ zeta)  # power is frame-independent
    np.testing.assert_allclose(tau_from_qfrc(q, qfrc), tau, atol=1e-14)


def test_neutral_is_upright(robot):
    R = robot.placement(robot.neutral(), "base")[:3, :3]
    np.testing.assert_allclose(R, np.diag([1.0, -1.0, -1.0]), atol=1e-15)  # z down, x forward


@pytest.mark.parametrize("path, frames, match", [
    (3, None, "path must be a file path, got 3"),
    (DEFAULT_ROBOT, [("base", "base")], "frames must map roles to site names"),
    (DEFAULT_ROBOT, {"base": 7}, "role 'base' maps to 7, which is not a site"),
])
def test_bad_arguments_are_model_errors(path, frames, match):
    with pytest.raises(ModelError, match=match):
        Robot.from_mjcf(path, frames=frames)
