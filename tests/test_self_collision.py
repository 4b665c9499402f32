"""Self-collision: module-module distances (Coal) and the SelfCollision task's two forms.

References: the capsules' end points from MuJoCo (geom_xpos / geom_xmat, not
Pinocchio), a plain-numpy segment-segment distance, Coal's own ``coal.distance``,
finite differences on the manifold (pin.integrate), and kinematic loops (robot.integrate)
that fold the Eely into a coil with and without the task.
"""

from __future__ import annotations

import itertools

import coal
import mujoco
import numpy as np
import pinocchio as pin
import pytest

from usm_qp import Robot
from usm_qp.collision.self_pairs import ModulePairs
from usm_qp.errors import ModelError, StateError, TaskError
from usm_qp.kinematics.mujoco_convert import qpos_from_q
from usm_qp.resolutions import HQP, SRMTP
from usm_qp.stack import Stack
from usm_qp.tasks import JointLimits, JointPosture
from usm_qp.tasks.base import TaskKind
from usm_qp.tasks.self_collision import SelfCollision

# head on the tail: every yaw joint at its limit, the pitch joints bending the ends
# towards each other (joint_names order); module_0 and module_8 come to ~0.03 m
COIL = np.deg2rad([65.0, -41.0, 65.0, -4.0, -65.0, 65.0, -65.0, 19.0])
EPS = 1e-6

# another USM, written by hand: 6 capsule modules with their own names, the root in the
# middle of a 3-module rear chain and a 2-module front chain, yaw joints of +-2 rad (it
# can coil into itself), one thruster with asymmetric limits
COIL6 = """\
<mujoco model="coil6">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <geom type="capsule" contype="1" conaffinity="0"/>
    <joint type="hinge" axis="0 0 1" range="-2 2" damping="1"/>
  </default>
  <worldbody>
    <body name="torso" pos="0 0 0">
      <freejoint name="root"/>
      <site name="base"/>
      <site name="prop" pos="-0.1 0 0"/>
      <geom name="torso_hull" pos="0 0 0" zaxis="1 0 0" size="0.06 0.25"/>
      <body name="neck" pos="0.25 0 0">
        <joint name="neck_yaw"/>
        <geom name="neck_hull" pos="0.15 0 0" zaxis="1 0 0" size="0.06 0.15"/>
        <body name="head" pos="0.3 0 0">
          <joint name="head_yaw"/>
          <geom name="head_hull" pos="0.2 0 0" zaxis="1 0 0" size="0.06 0.2"/>
          <site name="end_effector" pos="0.4 0 0"/>
        </body>
      </body>
      <body name="waist" pos="-0.25 0 0">
        <joint name="waist_yaw"/>
        <geom name="waist_hull" pos="-0.15 0 0" zaxis="1 0 0" size="0.06 0.15"/>
        <body name="hip" pos="-0.3 0 0">
          <joint name="hip_yaw"/>
          <geom name="hip_hull" pos="-0.15 0 0" zaxis="1 0 0" size="0.06 0.15"/>
          <body name="tail" pos="-0.3 0 0">
            <joint name="tail_yaw"/>
            <geom name="tail_hull" pos="-0.2 0 0" zaxis="1 0 0" size="0.06 0.2"/>
            <site name="rear" pos="-0.4 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="prop" site="prop" gear="1 0 0 0 0 0" ctrlrange="-20 30"/>
    <position joint="neck_yaw" kp="50"/>
    <position joint="head_yaw" kp="50"/>
    <position joint="waist_yaw" kp="50"/>
    <position joint="hip_yaw" kp="50"/>
    <position joint="tail_yaw" kp="50"/>
  </actuator>
</mujoco>
"""


@pytest.fixture(scope="module")
def pairs(robot):
    return ModulePairs(robot, safety=0.05)


@pytest.fixture(scope="module")
def coil6_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("coil6") / "coil6.xml"
    path.write_text(COIL6)
    return path


@pytest.fixture(scope="module")
def coil6(coil6_path):
    return Robot.from_mjcf(coil6_path)


def segment_distance(a0, a1, b0, b1) -> float:
    """Plain-numpy reference: distance between segments [a0, a1] and [b0, b1].

    The minimum of |a0 + s u - b0 - t v| over the unit square is at the interior
    stationary point or on one of the four edges (a 1-D clamped projection each).
    """
    u, v, r = a1 - a0, b1 - b0, a0 - b0
    candidates = []
    M = np.array([[u @ u, -u @ v], [-u @ v, v @ v]])
    if abs(np.linalg.det(M)) > 1e-12:
        s, t = np.linalg.solve(M, [-u @ r, v @ r])
        if 0 <= s <= 1 and 0 <= t <= 1:
            candidates.append((s, t))
    for s in (0.0, 1.0):
        candidates.append((s, float(np.clip((r + s * u) @ v / (v @ v), 0, 1))))
    for t in (0.0, 1.0):
        candidates.append((float(np.clip((t * v - r) @ u / (u @ u), 0, 1)), t))
    return min(np.linalg.norm(r + s * u - t * v) for s, t in candidates)


def point_segment_distance(p, a0, a1) -> float:
    """Plain-numpy reference: distance from point p to the segment [a0, a1]."""
    u = a1 - a0
    s = float(np.clip((p - a0) @ u / (u @ u), 0.0, 1.0))
    return float(np.linalg.norm(p - a0 - s * u))


def mujoco_capsules(mj_model, data, names):
    """(a0, a1, radius) of each module capsule from MuJoCo's compiled geoms."""
    out = {}
    for name in names:
        g = mj_model.geom(name)
        axis = data.geom_xmat[g.id].reshape(3, 3)[:, 2]
        half = g.size[1]
        centre = data.geom_xpos[g.id]
        out[name] = (centre - half * axis, centre + half * axis, g.size[0])
    return out


def test_distances_match_mujoco_capsules_and_a_numpy_segment_distance(robot, mj_model,
                                                                      pairs, rng):
    data = mujoco.MjData(mj_model)
    for _ in range(20):
        q = robot.random_configuration(rng)
        data.qpos[:] = qpos_from_q(q)
        mujoco.mj_kinematics(mj_model, data)
        caps = mujoco_capsules(mj_model, data, pairs.names)
        D = pairs.distances(robot.state(q))
        assert D.pairs == pairs.pairs  # every guarded pair without an influence limit
        for k, (a, b) in enumerate(D.pairs):
            (a0, a1, ra), (b0, b1, rb) = caps[a], caps[b]
            expected = segment_distance(a0, a1, b0, b1) - ra - rb
            assert D.distance[k] == pytest.approx(expected, abs=1e-9), (a, b)
            # witness points on the capsule surfaces, n = (p_a - p_b) / d, unit
            np.testing.assert_allclose(D.point_first[k] - D.point_second[k],
                                       D.distance[k] * D.normal[k], atol=1e-12)
            assert np.linalg.norm(D.normal[k]) == pytest.approx(1.0, abs=1e-12)
            on_a = point_segment_distance(D.point_first[k], a0, a1)
            on_b = point_segment_distance(D.point_second[k], b0, b1)
            assert on_a == pytest.approx(ra, abs=1e-9) and on_b == pytest.approx(rb, abs=1e-9)


def test_distances_match_coal_distance_on_the_same_shapes(robot, mj_model, pairs):
    """Coal's own call on capsules placed by MuJoCo, in the coil (the closest pairs)."""
    data = mujoco.MjData(mj_model)
    q = robot.neutral()
    q[7:] = COIL
    data.qpos[:] = qpos_from_q(q)
    mujoco.mj_kinematics(mj_model, data)
    D = pairs.distances(robot.state(q))
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    for k, (a, b) in enumerate(D.pairs):
        shapes = []
        for name in (a, b):
            g = mj_model.geom(name)
            shapes += [coal.Capsule(g.size[0], 2 * g.size[1]),
                       coal.Transform3s(data.geom_xmat[g.id].reshape(3, 3),
                                        data.geom_xpos[g.id].copy())]
        d = coal.distance(*shapes, request, coal.DistanceResult())
        assert D.distance[k] == pytest.approx(d, abs=1e-9)
    assert D.distance.min() < 0.05  # the coil does bring the head to the tail


def test_jacobian_rows_match_finite_differences_on_the_manifold(robot, pairs, rng):
    checked = 0
    for _ in range(10):
        q = robot.random_configuration(rng, margin=0.01)
        zeta = rng.normal(size=robot.nv)
        D = pairs.distances(robot.state(q))
        plus = pairs.distances(robot.state(pin.integrate(robot.model, q, EPS * zeta)))
        minus = pairs.distances(robot.state(pin.integrate(robot.model, q, -EPS * zeta)))
        fd = (plus.distance - minus.distance) / (2 * EPS)
        np.testing.assert_allclose(D.J @ zeta, fd, atol=2e-6)
        checked += len(D)
    assert checked == 10 * len(pairs.pairs)


def test_rows_do_not_depend_on_the_base_and_shared_joints(robot, pairs, rng):
    """Moving the whole body rigidly (base columns) leaves every pair distance unchanged:
    their Jacobian columns are exactly 0, as are those of joints that move both modules."""
    q = robot.random_configuration(rng)
    state = robot.state(q)
    D = pairs.distances(state)
    assert np.all(D.J[:, :6] == 0.0)
    support = pairs._support
    for k, (i, j) in enumerate(D.pair_index.tolist()):
        shared = (support[i] != 0) & (support[j] != 0)
        assert np.all(D.J[k, shared] == 0.0)


def test_guard_rule_on_the_eely(robot, pairs):
    """Joint neighbours and the pairs across a 0.104 m joint module are left out; the
    36 module pairs are 8 + 4 + 24 guarded."""
    why = {(e.first, e.second): e.reason for e in pairs.excluded}
    neighbours = [p for p, r in why.items() if r == "joint neighbours"]
    across = [p for p, r in why.items() if r == "within the safety distance when straight"]
    assert len(neighbours) == 8 and len(across) == 4 and len(pairs.pairs) == 24
    assert ("module_3", "module_4") in neighbours and ("module_4", "module_5") in neighbours
    assert set(across) == {("module_0", "module_2"), ("module_2", "module_4"),
                           ("module_4", "module_6"), ("module_6", "module_8")}
    for e in pairs.excluded:  # joint neighbours touch at the joint, i + 2 overlap by 6.6 cm
        assert e.straight_distance < 0.05
    assert np.all(pairs.straight_distance >= 0.05)
    assert ("module_3", "module_5") in pairs.pairs  # siblings on the base: guarded


def coil_loop(robot, resolution, task=None, steps=300, dt=0.05, target=COIL):
    """Joint limits > [task] > a posture that folds the body (by default the Eely's head
    onto its tail); the minimum guarded distance over the loop (ModulePairs with the
    default rule at d_s 0.05 measures), and the final q."""
    measure = ModulePairs(robot, safety=0.05)
    levels = [JointLimits(robot, gain=1.0, margin=0.0)]
    if task is not None:
        levels.append(task)
    levels.append(JointPosture(robot, target, gain=0.5))
    stack = Stack(levels)
    q = robot.neutral()
    closest = np.inf
    for _ in range(steps):
        state = robot.state(q)
        closest = min(closest, float(measure.distances(state).distance.min()))
        q = robot.integrate(q, resolution.solve(stack, state).zeta, dt)
    return closest, q


@pytest.mark.parametrize("safety", [0.05, 0.1])
def test_hqp_damper_keeps_the_coil_beyond_the_safety_distance(robot, safety):
    without, _ = coil_loop(robot, HQP(solver="daqp"))
    task = SelfCollision(robot, safety=safety, influence=safety + 0.25)
    with_task, q = coil_loop(robot, HQP(solver="daqp"), task)
    assert without < 0.035  # the coil alone brings module_0 and module_8 to ~0.03 m
    assert with_task >= safety - 1e-4
    assert with_task < safety + 5e-3  # the damper let it come close: it was binding
    np.testing.assert_allclose(q[7:], COIL, atol=np.deg2rad(5))  # and the rest follows


def test_srmtp_switched_task_keeps_the_coil_near_the_safety_distance(robot):
    task = SelfCollision(robot, safety=0.1, influence=0.35, form="switched")
    with_task, _ = coil_loop(robot, SRMTP(damping=1e-2), task)
    assert 0.1 - 5e-3 < with_task < 0.1  # activation at d < R_o: one tick's dip below
    assert task.active_pairs == (("module_0", "module_8"),)  # still pressed at the end


def test_switched_form_activation_rule(robot, pairs):
    """Eq. 4.19: on when d < R_o; eq. 4.20 without a goal direction: off when d >= R_o
    (folding into the coil and back out); the row is d_dot = K (R_o - d) with the pair's
    distance Jacobian; evaluating one state twice gives one answer."""
    task = SelfCollision(robot, safety=0.1, influence=0.3, gain=0.4, form="switched")
    assert task.kind is TaskKind.EQUALITY and task.feedback_gain == pytest.approx(2.0)
    q = robot.neutral()
    seen = []
    for s in np.linspace(0.0, 1.0, 41).tolist() + np.linspace(1.0, 0.0, 41).tolist():
        q[7:] = s * COIL
        state = robot.state(q)
        D = pairs.distances(state)
        k = D.pairs.index(("module_0", "module_8"))
        d = D.distance[k]
        rows = task.rows(state)
        again = task.rows(state)
        assert rows.dim == again.dim and np.array_equal(rows.J, again.J)
        on = d < 0.1
        assert task.active_pairs == ((("module_0", "module_8"),) if on else ())
        assert rows.dim == int(on)
        if on:
            np.testing.assert_allclose(rows.J[0], D.J[k], atol=0)
            assert rows.lower[0] == pytest.approx(2.0 * (0.1 - d))
            assert rows.upper[0] == rows.lower[0]
        seen.append(bool(on))
    assert not seen[0] and any(seen) and not seen[-1]
    task.rows(robot.state(np.r_[robot.neutral()[:7], COIL]))
    assert task.active_pairs
    task.reset()
    assert task.active_pairs == ()


def test_damper_rows_are_the_velocity_damper(robot, pairs, rng):
    task = SelfCollision(robot, safety=0.05, influence=0.6, gain=0.5)
    assert task.kind is TaskKind.INEQUALITY
    q = robot.neutral()
    q[7:] = 0.8 * COIL
    state = robot.state(q)
    rows = task.rows(state)
    D = pairs.distances(state)
    near = D.distance < 0.6
    assert rows.dim == near.sum() > 0
    np.testing.assert_allclose(rows.J, -D.J[near])
    np.testing.assert_allclose(rows.upper, 0.5 * (D.distance[near] - 0.05) / 0.55)
    assert np.all(np.isneginf(rows.lower))
    assert rows.info["minimum"] == pytest.approx(D.distance.min())


def test_a_pair_inside_the_safety_distance_at_the_start_is_pushed_out(robot):
    """Started in the coil (d ~ 0.03 < d_s 0.1) and still commanded into it: the damper
    raises d every tick until d_s, and the switched task does the same."""
    for resolution, form in ((HQP(solver="daqp"), "damper"), (SRMTP(damping=1e-2), "switched")):
        task = SelfCollision(robot, safety=0.1, influence=0.35, form=form)
        measure = ModulePairs(robot, pairs=[("module_0", "module_8")])
        stack = Stack([JointLimits(robot, gain=1.0, margin=0.0), task,
                       JointPosture(robot, COIL, gain=0.5)])
        q = np.r_[robot.neutral()[:7], COIL]
        d = [float(measure.distances(robot.state(q)).distance[0])]
        for _ in range(60):
            q = robot.integrate(q, resolution.solve(stack, robot.state(q)).zeta, 0.05)
            d.append(float(measure.distances(robot.state(q)).distance[0]))
        assert d[0] < 0.04
        assert np.all(np.diff(d[:20]) > 0), form  # rising while inside
        assert d[-1] == pytest.approx(0.1, abs=2e-3), form


def test_explicit_pairs_and_the_empty_list(robot):
    task = SelfCollision(robot, pairs=[("module_8", "module_0"), ("module_0", "module_8")])
    assert task.pairs.pairs == (("module_0", "module_8"),)  # module order, once
    empty = SelfCollision(robot, pairs=[])
    q = np.r_[robot.neutral()[:7], COIL]
    rows = empty.rows(robot.state(q))
    assert rows.dim == 0 and rows.nv == robot.nv and rows.info["minimum"] == np.inf
    with pytest.raises(TaskError, match="pairs.*'module_2', 'module_4'.*cannot be guarded"):
        SelfCollision(robot, pairs=[("module_2", "module_4")])  # overlap when straight
    with pytest.raises(TaskError, match="joint neighbours"):
        SelfCollision(robot, pairs=[("module_3", "module_4")])


@pytest.mark.parametrize("kwargs, match", [
    ({"safety": -0.1}, "safety must be >= 0"),
    ({"safety": float("nan")}, "safety must be finite"),
    ({"safety": "0.1"}, "safety must be a number"),
    ({"influence": 0.05}, "influence must be > 0.05"),
    ({"influence": True}, "influence must be a number"),
    ({"gain": 0.0}, "gain must be > 0"),
    ({"gain": float("inf")}, "gain must be finite"),
    ({"form": "barrier"}, "form must be one of 'damper', 'switched'"),
    ({"name": ""}, "name must be a non-empty string"),
    ({"pairs": "module_0"}, "pairs must be a list"),
    ({"pairs": [("module_0",)]}, "each entry must be a"),
    ({"pairs": [("module_0", "module_9")]}, "unknown module 'module_9'"),
    ({"pairs": [("module_0", "module_0")]}, "cannot be paired with itself"),
])
def test_bad_parameters_name_the_argument(robot, kwargs, match):
    with pytest.raises(TaskError, match=match):
        SelfCollision(robot, **kwargs)


def test_a_robot_that_is_not_a_robot_is_refused():
    with pytest.raises(TaskError, match="task 'self_collision': robot must be a usm_qp.Robot"):
        SelfCollision("eely.xml")


def test_a_state_of_another_robot_is_refused(robot):
    from usm_qp import DEFAULT_ROBOT, Robot

    other = Robot.from_mjcf(DEFAULT_ROBOT)  # same file, another Robot object
    task = SelfCollision(robot)
    with pytest.raises(StateError, match="state must be a KinematicState of the robot"):
        task.rows(other.state(other.neutral()))
    with pytest.raises(StateError):
        task.rows(None)
    with pytest.raises(StateError):
        task.pairs.distances(other.state(other.neutral()))


def test_every_pair_is_classified_once(pairs):
    names = pairs.names
    every = set(itertools.combinations(names, 2))
    excluded = {(e.first, e.second) for e in pairs.excluded}
    assert excluded | set(pairs.pairs) == every and not excluded & set(pairs.pairs)


def test_release_when_the_fold_is_undone(robot):
    """Fold into the coil, then command the straight posture: the switched task lets go
    (d >= R_o) within a few ticks and the body straightens, under SRMTP and HQP."""
    for resolution in (SRMTP(damping=1e-2), HQP(solver="daqp")):
        task = SelfCollision(robot, safety=0.1, influence=0.35, form="switched")
        posture = JointPosture(robot, COIL, gain=0.5)
        stack = Stack([task, posture])
        q = robot.neutral()
        switches, was = [], False
        for k in range(400):
            if k == 200:
                posture.set_target(np.zeros(robot.n_joints))
            state = robot.state(q)
            zeta = resolution.solve(stack, state).zeta
            if bool(task.active_pairs) != was:
                switches.append(k)
                was = not was
            q = robot.integrate(q, zeta, 0.05)
        assert switches[0] < 200 and 200 <= switches[-1] < 230, switches
        assert not task.active_pairs
        np.testing.assert_allclose(q[7:], 0.0, atol=np.deg2rad(1.5))


def test_another_robot_pairs_from_its_tree(coil6):
    """Its own module names, the root in the middle: the neighbours are the tree's
    parent/child bodies, the two modules hanging from the root are guarded."""
    mp = ModulePairs(coil6, safety=0.05)
    assert mp.names == ("tail_hull", "hip_hull", "waist_hull", "torso_hull", "neck_hull",
                        "head_hull")
    neighbours = {(e.first, e.second) for e in mp.excluded}
    assert all(e.reason == "joint neighbours" for e in mp.excluded)
    assert neighbours == {("tail_hull", "hip_hull"), ("hip_hull", "waist_hull"),
                          ("waist_hull", "torso_hull"), ("torso_hull", "neck_hull"),
                          ("neck_hull", "head_hull")}
    assert ("waist_hull", "neck_hull") in mp.pairs and len(mp.pairs) == 10


def test_another_robot_distances_and_jacobians(coil6, coil6_path, rng):
    mj_model = mujoco.MjModel.from_xml_path(str(coil6_path))
    data = mujoco.MjData(mj_model)
    mp = ModulePairs(coil6)
    for _ in range(10):
        q = coil6.random_configuration(rng, margin=0.01)
        data.qpos[:] = qpos_from_q(q)
        mujoco.mj_kinematics(mj_model, data)
        caps = mujoco_capsules(mj_model, data, mp.names)
        D = mp.distances(coil6.state(q))
        for k, (a, b) in enumerate(D.pairs):
            (a0, a1, ra), (b0, b1, rb) = caps[a], caps[b]
            assert D.distance[k] == pytest.approx(segment_distance(a0, a1, b0, b1) - ra - rb,
                                                  abs=1e-9)
        zeta = rng.normal(size=coil6.nv)
        plus = mp.distances(coil6.state(pin.integrate(coil6.model, q, EPS * zeta)))
        minus = mp.distances(coil6.state(pin.integrate(coil6.model, q, -EPS * zeta)))
        separated = D.distance > 1e-3  # crossing axes have no unique witness points
        fd = (plus.distance - minus.distance) / (2 * EPS)
        np.testing.assert_allclose((D.J @ zeta)[separated], fd[separated], atol=2e-6)


@pytest.mark.parametrize("resolution, form", [(HQP(solver="daqp"), "damper"),
                                              (SRMTP(damping=1e-2), "switched")])
def test_another_robot_coils_through_itself_without_the_task_and_not_with_it(coil6,
                                                                             resolution, form):
    """Every joint commanded to 1.9 rad: the tail capsule passes through the torso's
    (d = -0.12, the axes cross) without the task; with it the pair stays at d_s (the
    damper) or dips one tick's approach below it (the switched task)."""
    target = np.full(coil6.n_joints, 1.9)
    without, _ = coil_loop(coil6, resolution, target=target)
    task = SelfCollision(coil6, safety=0.05, form=form)
    with_task, _ = coil_loop(coil6, resolution, task, target=target)
    assert without < -0.1
    assert with_task >= (0.05 - 1e-4 if form == "damper" else 0.03)


def test_crossing_capsule_axes_give_finite_rows_and_a_unit_normal(coil6):
    """Where two capsule axes meet, Coal's normal is 0 or an arbitrary unit vector; the
    row takes the axes' common normal: unit, across both axes, p_first - p_second = d n."""
    mp = ModulePairs(coil6)
    q = coil6.neutral()
    for _ in range(400):  # the uncontrolled coil of the test above, until the axes cross
        q[7:] = np.minimum(q[7:] + 0.01, 1.9)
        D = mp.distances(coil6.state(q))
        if D.distance.min() < -0.1199:
            break
    k = int(D.distance.argmin())
    assert D.distance[k] == pytest.approx(-0.12, abs=1e-9)  # -(r_a + r_b): axes cross
    n = D.normal[k]
    assert np.linalg.norm(n) == pytest.approx(1.0) and np.all(np.isfinite(D.J))
    np.testing.assert_allclose(D.point_first[k] - D.point_second[k], D.distance[k] * n,
                               atol=1e-12)
    i, j = D.pair_index[k]
    axes = mp._placement_rows()[[i, j], 6:9]
    np.testing.assert_allclose(axes @ n, 0.0, atol=1e-9)  # the axes' common normal


def test_jacobian_rows_equal_the_point_jacobians_of_both_witness_points(robot, pairs, rng):
    """The compiled rows = n^T (J_p,a(p_a) - J_p,b(p_b)) with each point Jacobian from
    Pinocchio's joint Jacobian (LOCAL_WORLD_ALIGNED, shifted to the point)."""
    model = robot.model
    joint = {o.name: o.parentJoint for o in pairs.model.geometryObjects}
    for _ in range(5):
        q = robot.random_configuration(rng)
        state = robot.state(q)
        D = pairs.distances(state)
        for k, (a, b) in enumerate(D.pairs):
            rows = []
            for name, point in ((a, D.point_first[k]), (b, D.point_second[k])):
                j = joint[name]
                J = pin.getJointJacobian(model, state.data, j,
                                         pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
                offset = point - state.data.oMi[j].translation
                rows.append(D.normal[k] @ (J[:3] - pin.skew(offset) @ J[3:]))
            np.testing.assert_allclose(D.J[k], rows[0] - rows[1], atol=1e-12)


def test_module_pairs_bad_input_names_the_argument(robot):
    state = robot.state(robot.neutral())
    cases = [
        (ModelError, "ModulePairs: safety must be >= 0", lambda: ModulePairs(robot, safety=-1)),
        (ModelError, "ModulePairs: tolerance must be > 0",
         lambda: ModulePairs(robot, tolerance=0.0)),
        (ModelError, "ModulePairs: robot must be a usm_qp.Robot", lambda: ModulePairs("eely")),
        (ModelError, "ModulePairs: pairs: unknown module 'nose'",
         lambda: ModulePairs(robot, pairs=[("nose", "module_0")])),
        (ModelError, "distances: influence must be positive",
         lambda: ModulePairs(robot).distances(state, influence=0.0)),
        (StateError, "state must be a KinematicState",
         lambda: ModulePairs(robot).distances(robot.neutral())),
    ]
    for error, match, call in cases:
        with pytest.raises(error, match=match):
            call()


@pytest.mark.parametrize("resolution, form, floor", [
    (SRMTP(damping=1e-2), "damper", 0.1 - 1e-4),  # SRMTP's activation of inequality rows
    (HQP(solver="daqp"), "switched", 0.1 - 5e-3),  # equality rows at their HQP level
    (HQP(solver="osqp"), "damper", 0.1 - 1e-4),  # another back-end
])
def test_either_form_under_either_resolution(robot, resolution, form, floor):
    task = SelfCollision(robot, safety=0.1, influence=0.35, form=form)
    closest, _ = coil_loop(robot, resolution, task)
    assert floor <= closest < 0.1 + 5e-3


def test_per_object_reads_give_the_rows_of_the_memory_maps(robot, rng):
    """The live maps of Coal's results and the placements (verified at construction)
    and the accessors' per-object reads give bitwise the same rows."""
    mapped, read = ModulePairs(robot), ModulePairs(robot)
    assert mapped._results is not None and mapped._placements is not None
    read._results = read._placements = None  # what a layout that fails its check uses
    for _ in range(5):
        state = robot.state(robot.random_configuration(rng))
        np.testing.assert_array_equal(mapped.distances(state).F, read.distances(state).F)
