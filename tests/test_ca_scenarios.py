"""The collision-avoidance controller (thesis fig. 4.10) in a fast kinematic closed loop.

zeta_r from :meth:`CollisionAvoidanceController.reference` is integrated on the manifold
(pin.integrate, no dynamics), so these runs take seconds, not the scenarios' minutes.

* A trap: the goal straight behind the upright cylinder of ``single_cylinder.xml`` and the
  robot on its axis. The thesis' CA task holds the end effector at R_o while tau_D pulls it
  straight on, and by symmetry nothing breaks the tie: without the escape the robot stays
  stuck, with it the deadlock is detected and the escape sub-goal takes it past.
* The HQP velocity dampers keep every CAP beyond d_s on a short pass of the cylinder.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from usm_qp.collision import World
from usm_qp.control.allocation import ThrustAllocator
from usm_qp.control.collision_avoidance import AvoidanceParams, CollisionAvoidanceController
from usm_qp.control.dynamic import DynamicController
from usm_qp.paths import SCENES_DIR
from usm_qp.resolutions import HQP, SRMTP

GOAL = np.array([10.0, 0.0, 0.0])  # the cylinder (radius 0.5 m) stands at x = 6, y = 0
DT = 0.05  # [s]
CAPS = ("cap_e", "cap_b", "cap_r")


@pytest.fixture(scope="module")
def world():
    return World.from_mjcf(SCENES_DIR / "single_cylinder.xml")


def closed_loop(robot, world, resolution, params, y0: float, seconds: float):
    """Kinematic loop; returns the controller, per-CAP minimum distances, final state."""
    controller = CollisionAvoidanceController(robot, world, GOAL, resolution,
                                              DynamicController(), ThrustAllocator("pinv"),
                                              params)  # stop_at_goal: true by default
    q = robot.neutral()
    q[:3] = [2.0, y0, 0.0]
    closest = dict.fromkeys(CAPS, np.inf)
    for k in range(int(seconds / DT)):
        state = robot.state(q)
        for name in CAPS:
            closest[name] = min(closest[name], world.distance(state, name).distance)
        zeta = controller.reference(state, k * DT, DT)
        if controller.done:
            break
        q = pin.integrate(robot.model, q, zeta * DT)
    return controller, closest, robot.state(q)


def test_head_on_trap_is_detected_and_escaped(robot, world):
    trap = dict(form="tasks", radius=1.0, cruise_speed=0.5, deadlock_time=4.0)
    stuck, _, final = closed_loop(robot, world, SRMTP(),
                                  AvoidanceParams(**trap | {"deadlock_time": 0.0}),
                                  y0=0.0, seconds=12.0)
    assert stuck.deadlocks == 0 and stuck.reached_at is None  # the monitor was off ...
    assert final.position("end_effector")[0] < 6.0  # ... and the trap is real: still in front
    ctl, closest, final = closed_loop(robot, world, SRMTP(), AvoidanceParams(**trap),
                                      y0=0.0, seconds=32.0)
    assert ctl.deadlocks >= 1
    assert 4.0 < ctl.deadlock_times[0] < 8.0  # after the window, not before
    assert ctl.escape_time > 0.0
    assert ctl.reached_at is not None  # past the cylinder, at the goal
    assert min(closest.values()) > 0.9  # and every CAP kept about R_o on the way


def test_hqp_dampers_keep_every_cap_beyond_d_s(robot, world):
    d_s = 0.6
    params = AvoidanceParams(form="damper", radius=d_s, safety=d_s, influence=d_s + 1.0,
                             damper_gain=1.0, cruise_speed=0.5)
    ctl, closest, final = closed_loop(robot, world, HQP(solver="daqp"), params, y0=0.2,
                                      seconds=12.0)
    assert min(closest.values()) >= d_s - 0.02  # every CAP at every step
    assert min(closest.values()) < d_s + 0.3  # ... and the dampers did have to act
    assert final.position("end_effector")[0] > 6.5  # and it got past


@pytest.mark.parametrize("form", ["tasks", "damper"])
def test_one_world_query_per_tick_timed_by_the_controller(robot, world, form, monkeypatch):
    """Every CA task (three in the tasks form) reads one World query per tick, which the
    controller runs and times itself: ControlOutput.timing's 'collision' covers that
    query, and the four parts add up to at most the tick's wall time."""
    import time

    calls = []
    distances = world.distances

    def counted(*args, **kwargs):
        t0 = time.perf_counter()
        out = distances(*args, **kwargs)
        calls.append(time.perf_counter() - t0)
        return out

    monkeypatch.setattr(world, "distances", counted)
    controller = CollisionAvoidanceController(robot, world, GOAL, SRMTP() if form == "tasks"
                                              else HQP(solver="daqp"), DynamicController(),
                                              ThrustAllocator("pinv"), AvoidanceParams(form=form))
    q = robot.neutral()
    q[:3] = [4.5, 0.3, 0.0]  # near the cylinder: the queries find pairs
    for tick in range(3):
        q[0] += 0.01  # a new state every tick
        t0 = time.perf_counter()
        out = controller(q, np.zeros(robot.nv), 0.0, DT)
        wall = time.perf_counter() - t0
        parts = out.timing
        assert len(calls) == tick + 1  # one query for all the tasks of the tick
        assert parts["collision"] >= calls[-1] > 0
        assert all(v >= 0 for v in parts.values()) and sum(parts.values()) <= wall
    assert len(controller.ca_tasks) == (3 if form == "tasks" else 0)


def test_shared_query_gives_each_ca_task_its_own_nearest_obstacle(robot):
    """The tasks form's one query: each CA task's row is World.distance of its own CAP
    (the nearest obstacle of the batched rows), on the obstacle course."""
    from usm_qp.tasks.collision_avoidance import CollisionAvoidance, WorldQuery

    course = World.from_mjcf(SCENES_DIR / "course.xml")
    query = WorldQuery(course, CAPS)
    rng = np.random.default_rng(4)
    for _ in range(5):
        q = robot.random_configuration(rng)
        q[:3] = rng.uniform([-2.0, -2.0, -1.0], [2.0, 2.0, 1.0])
        state = robot.state(q)
        for cap in CAPS:
            shared = CollisionAvoidance(course, cap, radius=10.0, query=query).rows(state)
            alone = course.distance(state, cap)
            assert shared.info["distance"] == alone.distance
            assert shared.info["obstacle"] == alone.obstacle
            np.testing.assert_array_equal(shared.J[0], alone.J)


@pytest.mark.parametrize("robot_file", ["eely.xml", "usm7.xml"])
def test_rear_points_come_from_the_kinematic_tree(robot_file):
    """The points of the thesis' rear problem are the geometries on the chain from the
    base to the rear frame: the robot's rear modules (read from its MJCF) and the CAPs
    on them, for the Eely and for a robot with another module count."""
    from usm_qp.control.collision_avoidance import rear_points
    from usm_qp.kinematics import Robot
    from usm_qp.paths import ROBOTS_DIR

    robot = Robot.from_mjcf(ROBOTS_DIR / robot_file)
    world = World.from_mjcf(SCENES_DIR / "obstacles" / "single_cylinder.xml")
    rear = rear_points(robot, world)
    colliders = world.colliders(robot)
    assert rear & set(colliders.module_names) == set(robot.rear_modules)
    caps = set(colliders.names[:colliders.n_caps])
    state = robot.state(robot.neutral())
    behind = {c for c in caps  # CAPs behind the base along the body's x axis, straight
              if (state.rotation("base").T @ (state.position(c) - state.position("base")))[0]
              < -0.05}
    assert rear & caps == behind == {"cap_r"}


def test_points_default_to_the_robots_caps_and_unknown_ones_are_refused(robot, world):
    from usm_qp.errors import ControlError

    ctl = CollisionAvoidanceController(robot, world, GOAL, SRMTP(), DynamicController(),
                                       ThrustAllocator("pinv"))
    colliders = world.colliders(robot)
    assert ctl.points == colliders.names[:colliders.n_caps] == ("cap_e", "cap_b", "cap_r")
    with pytest.raises(ControlError, match="unknown geometry 'module_99'; valid: cap_e"):
        CollisionAvoidanceController(robot, world, GOAL, SRMTP(), DynamicController(),
                                     ThrustAllocator("pinv"),
                                     AvoidanceParams(points=("module_99",)))


def test_world_query_runs_once_per_state_update(robot, world, monkeypatch):
    """WorldQuery.at queries the World on the first call after each state update and
    returns that result until the next update (the same state object updated in place
    gets a new read-only q each time); a query that cannot serve a task is refused."""
    from usm_qp.errors import TaskError
    from usm_qp.tasks.collision_avoidance import CollisionAvoidance, WorldQuery

    calls = []
    distances = world.distances
    monkeypatch.setattr(world, "distances",
                        lambda *a, **k: calls.append(1) or distances(*a, **k))
    query = WorldQuery(world, CAPS)
    q = robot.neutral()
    q[:3] = [3.0, 0.3, 0.0]  # cap_e 1.5 m before the cylinder's surface
    state = robot.state(q)
    first = query.at(state)
    assert query.at(state) is first and len(calls) == 1
    q[0] += 0.2
    robot.state(q, out=state)  # updated in place: a new q, so a new query
    moved = query.at(state)
    assert moved is not first and len(calls) == 2
    assert moved.distance.min() < first.distance.min()  # closer to the cylinder at x = 6
    for bad in (WorldQuery(world, ("cap_b",)), WorldQuery(world, CAPS, influence=1.0),
                "not a query"):
        with pytest.raises(TaskError, match="query"):
            CollisionAvoidance(world, "cap_e", query=bad)
