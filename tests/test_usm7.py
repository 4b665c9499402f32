"""The second shipped robot, usm7 (7 modules, 6 joints, 6 thrusters with asymmetric
limits; base = module 2): IK against references, and its two shipped scenarios (path
following and collision avoidance) run closed-loop in MuJoCo.

Its allocation is tested with the others (tests/test_allocation.py, usm7's asymmetric
limits), its kinematics and T(q) against MuJoCo in tests/test_model_agreement.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from usm_qp import HQP, SRMTP, LinearTask, Robot, Stack
from usm_qp.paths import ROBOTS_DIR, TASKS_DIR
from usm_qp.scenarios import load_scenario, run_scenario
from usm_qp.tasks import FramePosition


@pytest.fixture(scope="module")
def usm7() -> Robot:
    return Robot.from_mjcf(ROBOTS_DIR / "usm7.xml")


def _pinv(J: np.ndarray) -> np.ndarray:
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    keep = s > 1e-9 * max(1.0, s[0])
    return Vt[keep].T @ np.diag(1.0 / s[keep]) @ U[:, keep].T


def recursive_null_space(levels) -> np.ndarray:
    """Siciliano-Slotine: zeta_k = zeta_k-1 + (J_k N_k-1)^+ (v_k - J_k zeta_k-1)."""
    n = levels[0][0].shape[1]
    zeta, N = np.zeros(n), np.eye(n)
    for J, v in levels:
        JN = J @ N
        zeta = zeta + _pinv(JN) @ (v - J @ zeta)
        N = N - _pinv(JN) @ JN
    return zeta


def test_ik_on_usm7_matches_the_recursive_null_space_solution(usm7, rng):
    """End-effector velocity, then the rear tip by the joints only, then joint rates: HQP
    equals the exact lexicographic solution; SRMTP (eq. 3.5) meets the top level."""
    for _ in range(5):
        state = usm7.state(usm7.random_configuration(rng, margin=0.2))
        J_ee = state.jacobian("end_effector", "world")[:3]
        J_rear = state.jacobian("rear", "world")[:3].copy()
        J_rear[:, :6] = 0.0  # joints only (thesis eq. 4.13)
        J_post = np.hstack([np.zeros((6, 6)), np.eye(6)])
        levels = [(J_ee, rng.normal(size=3)), (J_rear, rng.normal(size=3)),
                  (J_post, rng.normal(size=6))]
        stack = Stack([LinearTask(J, v, name=f"L{k}") for k, (J, v) in enumerate(levels)])
        reference = recursive_null_space(levels)
        hqp = HQP("daqp", damping=0.0).solve(stack, state).zeta
        np.testing.assert_allclose(hqp, reference, atol=1e-7)
        srmtp = SRMTP(damping=0.0).solve(stack, state).zeta
        np.testing.assert_allclose(J_ee @ srmtp, levels[0][1], atol=1e-9)


def test_frame_task_on_usm7_is_achieved_by_both_resolutions(usm7, rng):
    """A position task on the end effector: the velocity it commands, J zeta, is exactly
    its desired rate K (p_d - p) for both resolutions (top level, feasible)."""
    state = usm7.state(usm7.random_configuration(rng, margin=0.2))
    target = state.position("end_effector") + np.array([0.3, -0.2, 0.1])
    task = FramePosition(usm7, "end_effector", target)
    stack = Stack([task])
    J = state.jacobian("end_effector", "world")[:3]
    for resolution in (SRMTP(damping=0.0), HQP("daqp", damping=0.0)):
        zeta = resolution.solve(stack, state).zeta
        rate = J @ zeta
        np.testing.assert_allclose(rate / np.linalg.norm(rate), [0.3, -0.2, 0.1] /
                                   np.linalg.norm([0.3, -0.2, 0.1]), atol=1e-9)


def _within_limits(log, robot) -> None:
    lower, upper = robot.thrust_limits
    np.testing.assert_array_equal(log.thrust_lower, lower)
    for series in (log.thrust, log.thrust_cmd):
        assert np.all(series >= lower - 1e-9) and np.all(series <= upper + 1e-9)


def test_path_following_on_usm7_converges(usm7):
    """The waypoint course with the configuration controller: from 5 m off the path the
    deviation decays and stays small (90 s of the shipped scenario); the reverse limit
    of the surge thrusters (-25 N) is used and never exceeded."""
    scenario = load_scenario(TASKS_DIR / "usm7_pf_waypoints.toml", sets=["duration_s=90"])
    result = run_scenario(scenario)
    log, deviation = result.log, result.series["path_deviation"]
    assert deviation[0] > 4.0
    late = log.t >= 40.0
    assert deviation[late].max() < 0.2
    assert np.median(deviation[late]) < 0.02
    _within_limits(log, usm7)
    assert log.thrust_cmd[:, 2:4].min() == pytest.approx(-25.0, abs=1e-6)  # its own limit


def test_collision_avoidance_on_usm7_reaches_the_goal_without_contact(usm7):
    """T_b past the cylinder of an obstacle-only scene attached to usm7: goal reached, no
    MuJoCo contact, every CAP outside the obstacle, thrust within the MJCF's limits."""
    result = run_scenario(load_scenario(TASKS_DIR / "usm7_ca_single.toml"))
    m = result.metrics
    assert m["goal_reached"] and m["collisions"] == 0 and result.log.contacts.sum() == 0
    assert m["min_distance"] > 0.5 and m["min_distance_whole_body"] > 0.4
    _within_limits(result.log, usm7)
