"""Bad robot input fails with one clear message naming the file and what is wrong."""

from __future__ import annotations

import numpy as np
import pytest

from usm_qp import DEFAULT_ROBOT, FrameNotFound, ModelError, Robot
from usm_qp.kinematics.mujoco_convert import (
    q_from_qpos,
    qfrc_from_tau,
    qpos_from_q,
    qvel_from_zeta,
    tau_from_qfrc,
    zeta_from_qvel,
)


def test_missing_file(tmp_path):
    path = tmp_path / "nope.xml"
    with pytest.raises(ModelError, match="nope.xml.*not found"):
        Robot.from_mjcf(path)


def test_malformed_file(tmp_path):
    path = tmp_path / "bad.xml"
    path.write_text("<mujoco><worldbody><body></worldbody>")
    with pytest.raises(ModelError, match="bad.xml.*malformed"):
        Robot.from_mjcf(path)


def test_missing_sites_named(tmp_path):
    text = DEFAULT_ROBOT.read_text().replace('name="cap_r"', 'name="somewhere"')
    path = tmp_path / "no_cap.xml"
    path.write_text(text)
    with pytest.raises(ModelError, match="no_cap.xml: missing required sites: cap_r"):
        Robot.from_mjcf(path)


def test_unknown_frame_lists_valid_names(robot):
    with pytest.raises(FrameNotFound, match="unknown frame 'nose'.*end_effector"):
        robot.placement(robot.neutral(), "nose")


def test_bad_configuration(robot):
    with pytest.raises(ValueError, match="shape"):
        robot.state(np.zeros(3))
    q = robot.neutral()
    q[8] = np.nan
    with pytest.raises(ValueError, match="NaN"):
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
