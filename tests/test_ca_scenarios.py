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
def test_timing_splits_the_world_queries_from_the_rest(robot, world, form):
    """ControlOutput.timing: 'collision' is the collision tasks' World queries, measured
    inside the tasks, and the four parts add up to at most the tick's wall time."""
    import time

    controller = CollisionAvoidanceController(robot, world, GOAL, SRMTP() if form == "tasks"
                                              else HQP(solver="daqp"), DynamicController(),
                                              ThrustAllocator("pinv"), AvoidanceParams(form=form))
    q = robot.neutral()
    q[:3] = [4.5, 0.3, 0.0]  # near the cylinder: the queries find pairs
    for _ in range(3):
        t0 = time.perf_counter()
        out = controller(q, np.zeros(robot.nv), 0.0, DT)
        wall = time.perf_counter() - t0
        parts = out.timing
        assert parts["collision"] == sum(t.query_s for t in controller.collision_tasks) > 0
        assert all(v >= 0 for v in parts.values()) and sum(parts.values()) <= wall
    assert len(controller.collision_tasks) == (3 if form == "tasks" else 1)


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
