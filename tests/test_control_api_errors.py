"""Bad input to the control and simulation API (hypothesis).

As tests/test_api_errors.py: one argument at a time is replaced by a bad value (it must
raise the UsmQpError subclass of the table naming the argument) or a valid one (it must
be accepted). Per-tick calls (``Simulator.step``, a controller's ``__call__``,
``DynamicController.wrench``, ...) trust their arrays, as the house rules ask of the hot
path; their boundaries are checked here (tests/test_public_api_errors.py lists them).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from api_fuzz import (
    Arg,
    Case,
    Fresh,
    choice,
    fixed,
    instance,
    integer,
    matrix,
    number,
    property_test,
    vector,
)
from hypothesis import strategies as st

from usm_qp import (
    DEFAULT_ROBOT,
    ROBOTS_DIR,
    Robot,
)
from usm_qp.collision import World
from usm_qp.control import (
    AllocationParams,
    AvoidanceParams,
    CollisionAvoidanceController,
    ConfigurationParams,
    DynamicController,
    DynamicParams,
    OpenLoopThrust,
    PathFollowing,
    PoseLoop,
    PoseParams,
    StationKeeping,
    ThrustAllocator,
)
from usm_qp.control.added_mass import BaseInertia, added_mass_table, module_added_mass
from usm_qp.control.deadlock import DeadlockMonitor, EscapePlanner
from usm_qp.errors import (
    AllocationError,
    ControlError,
    ModelError,
    SimulationError,
    SolverNotFound,
    StateError,
)
from usm_qp.guidance import (
    GuidanceParams,
    LineOfSightGuidance,
    WaypointPath,
)
from usm_qp.paths import SCENES_DIR
from usm_qp.resolutions import SRMTP
from usm_qp.simulation import (
    HydroParams,
    Simulator,
    ThrusterFault,
    constant_current,
    simulation_model,
    table_current,
)
from usm_qp.simulation.faults import FaultSchedule
from usm_qp.solvers import available_solvers

ROBOT = Robot.from_mjcf(DEFAULT_ROBOT)
OTHER = Robot.from_mjcf(ROBOTS_DIR / "usm7.xml")
STATE = ROBOT.state(ROBOT.neutral())
SCENE = SCENES_DIR / "single_cylinder.xml"
WORLD = World.from_mjcf(SCENE)
PATH = WaypointPath([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [5.0, 5.0, 0.0]])
NJ, M = ROBOT.n_joints, ROBOT.n_thrusters
T0 = STATE.thruster_matrix()
SOLVERS = available_solvers()
MISSING = SCENES_DIR / "no_such_scene.xml"
FILES = [None, 1, b"x", SCENES_DIR, MISSING, SCENES_DIR / "make_scenes.py"]


def _allocator():
    return ThrustAllocator("pinv")


ALLOCATOR = Arg(instance(_allocator(), extra_bad=[AllocationParams(), "pinv"]),
                ControlError, "allocator")
ROBOT_CONTROL = Arg(instance(ROBOT, extra_bad=[STATE, DEFAULT_ROBOT]), ControlError, "robot")
DYNAMIC = Arg(instance(DynamicController(), extra_bad=[DynamicParams(), PoseLoop()]),
              ControlError, "dynamic")
LIMIT = vector(M, gt=0.0, lo=1.0, hi=60.0, broadcast=True, any_length=True)
CONTROL = [
    Case("ThrustAllocator", ThrustAllocator, {
        "method": "qp", "u_max": 40.0, "u_min": None, "solver": "daqp", "damping": 0.05,
        "weights": None, "rate_limit": None, "min_singular_value": 0.0}, {
        "method": Arg(choice(["pinv", "qp"]), AllocationError, "method"),
        "u_max": Arg(LIMIT, AllocationError, "u_max"),
        "u_min": Arg(vector(M, le=0.0, lo=-60.0, hi=-1.0, broadcast=True, optional=True,
                            any_length=True), AllocationError, "u_min"),
        "solver": Arg(choice(SOLVERS), (AllocationError, SolverNotFound), "solver"),
        "damping": Arg(number(0.0, 1.0, ge=0.0), AllocationError, "damping"),
        "weights": Arg(vector(6, gt=0.0, lo=0.1, optional=True), AllocationError, "weights"),
        "rate_limit": Arg(number(0.1, 10.0, gt=0.0, optional=True), AllocationError,
                          "rate_limit"),
        "min_singular_value": Arg(number(0.0, 1.0, ge=0.0), AllocationError,
                                  "min_singular_value")}),
    Case("AllocationParams", lambda method, u_max: AllocationParams(method=method,
                                                                      u_max=u_max),
         {"method": "pinv", "u_max": None}, {
             "method": Arg(choice(["pinv", "qp"]), AllocationError, "method"),
             "u_max": Arg(vector(M, gt=0.0, lo=1.0, broadcast=True, optional=True,
                                 any_length=True), AllocationError, "u_max")}),
    Case("ThrustAllocator.from_params", ThrustAllocator.from_params, {
        "params": AllocationParams(), "robot": ROBOT}, {
        "params": Arg(instance(AllocationParams(), AllocationParams(u_max=30.0), extra_bad=[
            {"u_max": 30.0}, _allocator()]), AllocationError, "params"),
        "robot": Arg(instance(ROBOT, OTHER, extra_bad=[STATE, DEFAULT_ROBOT]),
                     AllocationError, "robot")}),
    Case("ThrustAllocator.fail_thruster", lambda index, mode, u_stuck: _allocator(
        ).fail_thruster(index, mode, u_stuck), {"index": 0, "mode": "stuck", "u_stuck": 1.0}, {
        "index": Arg(integer(0, M - 1, ge=0), AllocationError, "index"),
        "mode": Arg(choice(["zero", "stuck"]), AllocationError, "mode"),
        "u_stuck": Arg(number(-40.0, 40.0), AllocationError, "u_stuck")}),
    Case("ThrustAllocator.limits", lambda m: _allocator().limits(m), {"m": M},
         {"m": Arg(integer(1, 10, ge=1), AllocationError, "m")}),
    Case("ThrustAllocator.allocate", lambda T, tau: ThrustAllocator("pinv", u_max=[40.0] * M
                                                                    ).allocate(T, tau),
         {"T": T0, "tau": np.zeros(6)}, {
             "T": Arg(matrix(6, M, good=st.just(T0)), (StateError, AllocationError), "T"),
             "tau": Arg(vector(6), StateError, "tau")}),
    Case("DynamicController", DynamicController, {"params": None}, {
        "params": Arg(instance(DynamicParams(), optional=True, extra_bad=[PoseParams(),
                                                                          {"kp": 1.0}]),
                      ControlError, "params")}),
    Case("DynamicParams", lambda kp, ki, integral_limit: DynamicParams(
        kp=kp, ki=ki, integral_limit=integral_limit),
        {"kp": 1.0, "ki": [0.25] * 6, "integral_limit": 1.0}, {
        "kp": Arg(vector(6, ge=0.0, broadcast=True), ControlError, "kp"),
        "ki": Arg(vector(6, ge=0.0, broadcast=True), ControlError, "ki"),
        "integral_limit": Arg(number(0.1, 5.0, gt=0.0), ControlError, "integral_limit")}),
    Case("PoseLoop", PoseLoop, {"params": None}, {
        "params": Arg(instance(PoseParams(), optional=True, extra_bad=[DynamicParams()]),
                      ControlError, "params")}),
    Case("PoseParams", lambda gain, v_max, w_max: PoseParams(gain=gain, v_max=v_max,
                                                             w_max=w_max),
         {"gain": 0.5, "v_max": 0.5, "w_max": 0.5}, {
             "gain": Arg(vector(6, ge=0.0, broadcast=True), ControlError, "gain"),
             "v_max": Arg(number(0.1, 2.0, gt=0.0), ControlError, "v_max"),
             "w_max": Arg(number(0.1, 2.0, gt=0.0), ControlError, "w_max")}),
    Case("OpenLoopThrust", OpenLoopThrust, {"thrust": np.zeros(M), "joint_ref": np.zeros(NJ)},
         {"thrust": Arg(vector(M, any_length=True), ControlError, "thrust"),
          "joint_ref": Arg(vector(NJ, any_length=True, optional=True), ControlError,
                           "joint_ref")}),
    Case("StationKeeping", StationKeeping, {
        "robot": ROBOT, "target": pin.SE3.Identity(), "pose_loop": PoseLoop(),
        "dynamic": DynamicController(), "allocator": Fresh(_allocator),
        "joint_ref": np.zeros(NJ), "reuse_tol": 0.0}, {
        "robot": ROBOT_CONTROL,
        "target": Arg(instance(pin.SE3.Identity(), extra_bad=[np.eye(4)]), ControlError,
                      "target"),
        "pose_loop": Arg(instance(PoseLoop(), extra_bad=[DynamicController()]), ControlError,
                         "pose_loop"),
        "dynamic": DYNAMIC, "allocator": ALLOCATOR,
        "joint_ref": Arg(vector(NJ), ControlError, "joint_ref"),
        "reuse_tol": Arg(number(0.0, 0.1, ge=0.0), ControlError, "reuse_tol")}),
    Case("PathFollowing", PathFollowing, {
        "robot": ROBOT, "guidance": LineOfSightGuidance(PATH), "dynamic": DynamicController(),
        "allocator": Fresh(_allocator), "resolution": SRMTP(),
        "configuration": ConfigurationParams()}, {
        "robot": ROBOT_CONTROL,
        "guidance": Arg(instance(LineOfSightGuidance(PATH), extra_bad=[PATH]), ControlError,
                        "guidance"),
        "dynamic": DYNAMIC, "allocator": ALLOCATOR,
        "resolution": Arg(instance(SRMTP(), extra_bad=[ROBOT]), ControlError, "resolution"),
        "configuration": Arg(instance(ConfigurationParams(), optional=True, extra_bad=[
            GuidanceParams()]), ControlError, "configuration")}),
    Case("ConfigurationParams", lambda curve_factor, gain: ConfigurationParams(
        curve_factor=curve_factor, gain=gain), {"curve_factor": 0.3, "gain": 0.5}, {
        "curve_factor": Arg(number(0.0, 1.0, ge=0.0, le=1.0), ControlError, "curve_factor"),
        "gain": Arg(number(0.0, 2.0, ge=0.0), ControlError, "gain")}),
    Case("CollisionAvoidanceController", CollisionAvoidanceController, {
        "robot": ROBOT, "world": WORLD, "goal": [10.0, 0.0, 0.0], "resolution": SRMTP(),
        "dynamic": DynamicController(), "allocator": Fresh(_allocator),
        "params": AvoidanceParams()}, {
        "robot": ROBOT_CONTROL,
        "world": Arg(instance(WORLD, extra_bad=[SCENE, ROBOT]), ControlError, "world"),
        "goal": Arg(vector(3), ControlError, "goal"),
        "resolution": Arg(instance(SRMTP(), extra_bad=[ROBOT]), ControlError, "resolution"),
        "dynamic": DYNAMIC, "allocator": ALLOCATOR,
        "params": Arg(instance(AvoidanceParams(), AvoidanceParams(points=("module_4",)),
                               optional=True, extra_bad=[AvoidanceParams(points=("nope",)),
                                                         GuidanceParams()]),
                      ControlError, ("params", "points"))}, examples=20),
    Case("AvoidanceParams", lambda radius, points, form: AvoidanceParams(
        radius=radius, points=points, form=form), {"radius": 1.0, "points": None,
                                                   "form": None}, {
        "radius": Arg(number(0.1, 3.0, gt=0.0), ControlError, "radius"),
        "points": Arg(fixed([[], "cap_e", [1], 1], [None, ["cap_e"], ("cap_b", "module_2")]),
                      ControlError, "points"),
        "form": Arg(choice(["tasks", "damper"], optional=True), ControlError, "form")}),
]

SIMULATOR = Simulator(ROBOT)
SIMULATION = [
    Case("HydroParams", lambda rho, axial_added_mass, cross_flow: HydroParams(
        rho=rho, axial_added_mass=axial_added_mass, cross_flow=cross_flow),
        {"rho": 1026.0, "axial_added_mass": 0.1, "cross_flow": 1.1}, {
        "rho": Arg(number(900.0, 1100.0, gt=0.0), SimulationError, "rho"),
        "axial_added_mass": Arg(number(0.0, 1.0, ge=0.0, le=1.0), SimulationError,
                                "axial_added_mass"),
        "cross_flow": Arg(number(0.0, 2.0, ge=0.0), SimulationError, "cross_flow")}),
    Case("ThrusterFault", ThrusterFault, {"thruster": 2, "time": 1.0, "mode": "zero"}, {
        "thruster": Arg(integer(0, 6, ge=0), SimulationError, "thruster"),
        "time": Arg(number(0.0, 10.0, ge=0.0), SimulationError, "time"),
        "mode": Arg(choice(["zero", "stuck"]), SimulationError, "mode")}),
    Case("FaultSchedule", FaultSchedule, {"faults": [ThrusterFault(0, 1.0)]}, {
        "faults": Arg(fixed([1, None, [1], ["zero"], [ROBOT], ThrusterFault(0, 1.0)],
                            [(), [ThrusterFault(0, 1.0), ThrusterFault(3, 0.5, "stuck")]]),
                      SimulationError, "faults")}),
    Case("simulation_model", simulation_model, {"robot": ROBOT, "scene": None}, {
        "robot": Arg(fixed([None, 1, STATE, MISSING, SCENES_DIR],
                           [ROBOT, DEFAULT_ROBOT, str(DEFAULT_ROBOT)]), ModelError,
                     ("robot", "{value}")),
        "scene": Arg(fixed(FILES[1:] + [ROBOTS_DIR / "usm7.xml"], [None, SCENE]), ModelError,
                     ("scene", "{value}"))}, examples=12),
    Case("Simulator", Simulator, {"robot": ROBOT, "hydro": None, "physics_dt": 0.002,
                                  "hydro_substeps": 1, "thruster_tau": 0.0, "current": None,
                                  "model_path": None}, {
        "robot": Arg(instance(ROBOT, OTHER, extra_bad=[STATE, DEFAULT_ROBOT]),
                     SimulationError, "robot"),
        "hydro": Arg(instance(HydroParams(), optional=True, extra_bad=[DynamicParams()]),
                     SimulationError, "hydro"),
        "physics_dt": Arg(number(1e-4, 0.01, gt=0.0), SimulationError, "physics_dt"),
        "hydro_substeps": Arg(integer(1, 5, ge=1), SimulationError, "hydro_substeps"),
        "thruster_tau": Arg(number(0.0, 0.5, ge=0.0), SimulationError, "thruster_tau"),
        "current": Arg(instance(constant_current((0.1, 0.0, 0.0)), optional=True, extra_bad=[
            (0.1, 0.0, 0.0)]), SimulationError, "current"),
        "model_path": Arg(fixed(FILES[1:] + [ROBOTS_DIR / "usm7.xml"], [None, SCENE]),
                          ModelError, ("model_path", "scene", "{value}"))},
         examples=12),
    Case("Simulator.reset", lambda q, zeta: SIMULATOR.reset(q, zeta),
         {"q": ROBOT.neutral(), "zeta": None}, {
             "q": Arg(vector(ROBOT.nq), StateError, "configuration"),
             "zeta": Arg(vector(ROBOT.nv, optional=True), StateError, "velocity")}),
    Case("Simulator.fail_thruster", lambda index, mode: Simulator(ROBOT).fail_thruster(
        index, mode), {"index": 0, "mode": "zero"}, {
        "index": Arg(integer(0, M - 1, ge=0, lt=M), SimulationError, "index"),
        "mode": Arg(choice(["zero", "stuck"]), SimulationError, "mode")}, examples=12),
    Case("constant_current", constant_current, {"velocity": (0.1, 0.0, 0.0)}, {
        "velocity": Arg(vector(3), SimulationError, "velocity")}),
    Case("table_current", table_current, {"times": [0.0, 1.0], "velocities": np.zeros((2, 3))},
         {"times": Arg(vector(2, ge=0.0), SimulationError, "times"),
          "velocities": Arg(matrix(2, 3), SimulationError, "velocities")}),
    Case("BaseInertia", BaseInertia, {"robot": ROBOT, "params": None}, {
        "robot": Arg(instance(ROBOT, OTHER, extra_bad=[STATE]), ControlError, "robot"),
        "params": Arg(instance(HydroParams(), optional=True, extra_bad=[DynamicParams()]),
                      ControlError, "params")}),
    Case("module_added_mass", module_added_mass, {"module": ROBOT.modules[0], "params": None},
         {"module": Arg(instance(*ROBOT.modules, extra_bad=[ROBOT]), ControlError, "module"),
          "params": Arg(instance(HydroParams(), optional=True, extra_bad=[DynamicParams()]),
                        ControlError, "params")}),
    Case("added_mass_table", added_mass_table, {"modules": ROBOT.modules, "params": None}, {
        "modules": Arg(fixed([None, 1, [ROBOT], ROBOT], [ROBOT.modules, ROBOT.modules[:2], []]),
                       ControlError, "modules"),
        "params": Arg(instance(HydroParams(), optional=True, extra_bad=[DynamicParams()]),
                      ControlError, "params")}),
    Case("DeadlockMonitor", DeadlockMonitor, {"window": 8.0, "progress": 0.25}, {
        "window": Arg(number(0.0, 20.0, ge=0.0), ControlError, "window"),
        "progress": Arg(number(0.01, 1.0, gt=0.0), ControlError, "progress")}),
    Case("EscapePlanner", EscapePlanner, {"world": WORLD, "radius": 1.0, "distance": 1.5,
                                          "forward": 0.5}, {
        "world": Arg(instance(WORLD, extra_bad=[SCENE, ROBOT]), ControlError, "world"),
        "radius": Arg(number(0.1, 2.0, gt=0.0), ControlError, "radius"),
        "distance": Arg(number(0.1, 3.0, gt=0.0), ControlError, "distance"),
        "forward": Arg(number(-1.0, 1.0), ControlError, "forward")}),
]

CASES = CONTROL + SIMULATION


test_one_bad_argument_is_refused_and_named = property_test(CASES)
