"""Self-collision closed loop in MuJoCo: the shipped fold scenario (tasks/ca_fold.toml)
on the shipped long robot (robots/usm13.xml), shortened.

The runs start from the body already half folded (the front chain's yaw joints where
the full run has them after 7 s) and last 6 s. Without the self-collision task the
head's hull runs into the tail's; with it no guarded module pair comes closer than
d_s, up to the closed loop's tolerance (the task constrains the joint references, the
servos follow with a lag; docs/collision.md, "Self-collision"). The distances are
checked independently of Pinocchio and Coal: MuJoCo's geom placements of the logged
configurations and a plain-numpy segment-segment distance, over the pairs picked by
the same rule recomputed from MuJoCo's body tree.
"""

from __future__ import annotations

import importlib.util
import itertools

import mujoco
import numpy as np
import pytest

from usm_qp import Robot
from usm_qp.collision import ModulePairs
from usm_qp.kinematics.generator import usm_xml
from usm_qp.kinematics.mujoco_convert import qpos_from_q
from usm_qp.paths import ROBOTS_DIR, TASKS_DIR
from usm_qp.scenarios import load_scenario, run_scenario

ROBOT = ROBOTS_DIR / "usm13.xml"
SCENARIO = TASKS_DIR / "ca_fold.toml"
# the full run's front-chain yaw joints after 7 s [deg] (every other joint at 0)
HALF_FOLDED = {"joint_3": -34.6, "joint_5": -47.3, "joint_7": -47.8, "joint_9": -36.2,
               "joint_11": -18.1}
DURATION = 6.0  # [s]
TOLERANCE = 0.01  # [m] below d_s that the closed loop may dip with the task (docs)


def segment_distances(a0, a1, b0, b1) -> np.ndarray:
    """Plain-numpy reference: distances between segments [a0, a1] and [b0, b1], row by row.

    The minimum of |a0 + s u - b0 - t v| over the unit square is at the interior
    stationary point or on one of the four edges (a 1-D clamped projection each).
    """
    u, v, r = a1 - a0, b1 - b0, a0 - b0
    uu, vv, uv = (u * u).sum(1), (v * v).sum(1), (u * v).sum(1)
    ur, vr = (u * r).sum(1), (v * r).sum(1)
    det = uu * vv - uv * uv
    inner = np.abs(det) > 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        s_in = np.where(inner, (-ur * vv + uv * vr) / det, -1.0)
        t_in = np.where(inner, (uu * vr - uv * ur) / det, -1.0)
    candidates = [(np.clip(s_in, 0, 1), np.clip(t_in, 0, 1), (s_in >= 0) & (s_in <= 1)
                   & (t_in >= 0) & (t_in <= 1))]
    for s in (0.0, 1.0):
        candidates.append((np.full_like(uu, s), np.clip((vr + s * uv) / vv, 0, 1), True))
    for t in (0.0, 1.0):
        candidates.append((np.clip((t * uv - ur) / uu, 0, 1), np.full_like(uu, t), True))
    best = np.full(len(uu), np.inf)
    for s, t, valid in candidates:
        d = np.linalg.norm(r + s[:, None] * u - t[:, None] * v, axis=1)
        best = np.minimum(best, np.where(valid, d, np.inf))
    return best


class MujocoCapsules:
    """The module capsules (cylinder axis segments, radius) from MuJoCo's placements."""

    def __init__(self, path):
        self.model = mujoco.MjModel.from_xml_path(str(path))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.geoms = [g for g in range(m.ngeom) if mujoco.mj_id2name(
            m, mujoco.mjtObj.mjOBJ_GEOM, g).startswith("module_")]
        self.radius = m.geom_size[self.geoms, 0]
        self.half = m.geom_size[self.geoms, 1]

    def segments(self, qpos) -> tuple[np.ndarray, np.ndarray]:
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        axis = self.data.geom_xmat[self.geoms].reshape(-1, 3, 3)[:, :, 2]
        centre = self.data.geom_xpos[self.geoms]
        return centre - self.half[:, None] * axis, centre + self.half[:, None] * axis

    def distances(self, qpos, pairs) -> np.ndarray:
        """Capsule distances [m] of ``pairs`` (index pairs into the module geoms)."""
        p0, p1 = self.segments(qpos)
        i, j = np.array(pairs).T
        return segment_distances(p0[i], p1[i], p0[j], p1[j]) - self.radius[i] - self.radius[j]

    def guarded(self, safety: float) -> list[tuple[int, int]]:
        """The guard rule from MuJoCo's tree: not parent and child, not within d_s straight."""
        parent = self.model.body_parentid
        body = self.model.geom_bodyid[self.geoms]
        every = list(itertools.combinations(range(len(self.geoms)), 2))
        straight = self.distances(self.model.qpos0, every)  # every joint at 0
        return [(i, j) for (i, j), d in zip(every, straight, strict=True)
                if parent[body[i]] != body[j] and parent[body[j]] != body[i] and d >= safety]


def _fold_run(resolution: str, task: bool):
    robot = Robot.from_mjcf(ROBOT)
    joints = [HALF_FOLDED.get(name, 0.0) for name in robot.joint_names]
    sets = [f"initial.joints_deg={joints}", f"duration_s={DURATION}",
            f"avoidance.self_collision={str(task).lower()}"]
    scenario = load_scenario(SCENARIO, sets=sets, resolution=resolution)
    return scenario, run_scenario(scenario, robot)


@pytest.fixture(scope="module")
def capsules() -> MujocoCapsules:
    return MujocoCapsules(ROBOT)


@pytest.fixture(scope="module", params=["hqp", "srmtp"])
def fold(request, capsules):
    """Without and with the task, each run's closest guarded pair recomputed from MuJoCo."""
    runs = {}
    for task in (False, True):
        scenario, result = _fold_run(request.param, task)
        pairs = capsules.guarded(scenario.avoidance.self_safety)
        closest = np.array([capsules.distances(qpos_from_q(q), pairs).min()
                            for q in result.log.q])
        runs[task] = (scenario, result, closest)
    return runs


def test_usm13_is_its_generators_output():
    spec = importlib.util.spec_from_file_location("make_usm13", ROBOTS_DIR / "make_usm13.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert usm_xml(module.USM13) == ROBOT.read_text()
    robot = Robot.from_mjcf(ROBOT)  # the MJCF contract, checked on load
    assert (len(robot.modules), robot.n_joints, robot.n_thrusters) == (13, 12, 10)
    np.testing.assert_allclose(robot.joint_upper, np.radians(90.0))
    lower, upper = robot.thrust_limits
    assert np.all(lower == -40.0) and np.all(upper == 40.0)


def test_the_metric_is_the_closest_guarded_pair(fold, capsules):
    """metrics.json's min_self_distance (Coal, Pinocchio placements, every logged tick)
    equals the MuJoCo / numpy recomputation over the same guarded pairs, and so does the
    per-tick series."""
    names = [mujoco.mj_id2name(capsules.model, mujoco.mjtObj.mjOBJ_GEOM, g)
             for g in capsules.geoms]
    rule = {frozenset((names[i], names[j])) for i, j in capsules.guarded(0.05)}
    task_pairs = ModulePairs(Robot.from_mjcf(ROBOT), safety=0.05).pairs
    assert len(rule) == 60 and rule == {frozenset(p) for p in task_pairs}
    for _, result, closest in fold.values():
        np.testing.assert_allclose(result.series["self_distance"], closest, atol=1e-7)
        assert result.metrics["min_self_distance"] == pytest.approx(closest.min(), abs=1e-7)
        k = int(np.argmin(closest))
        assert result.metrics["min_self_distance_time_s"] == pytest.approx(result.log.t[k])


def test_without_the_task_the_body_runs_into_itself(fold):
    scenario, result, closest = fold[False]
    d_s = scenario.avoidance.self_safety
    assert closest.min() < d_s - 0.02  # well inside d_s: the hulls overlap or nearly
    assert result.metrics["collisions"] == 0  # nothing else in the way


def test_with_the_task_no_pair_comes_closer_than_the_safety_distance(fold):
    scenario, result, closest = fold[True]
    d_s = scenario.avoidance.self_safety
    assert scenario.avoidance.self_collision
    assert closest.min() >= d_s - TOLERANCE
    assert closest.min() > fold[False][2].min() + 0.05  # the task made the difference
    assert result.metrics["goal_reached"]  # and the head still got to the tail's side
    assert result.metrics["collisions"] == 0
