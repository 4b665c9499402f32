"""The figures behind docs/collision.md's "Coal facts" and "How the step is built".

Every number that page quotes besides the benchmark table comes from this script:

1. broad phase: pairs handed to Coal by the sphere-AABB test alone, by the full broad
   phase (+ bounding capsules), and truly within d_i, on benchmarks/collision.py's 20
   configurations;
2. timing on those configurations (taking turns, or each repeated in a row) and on a
   slow trajectory, with Pinocchio's cached GJK guesses off (the World) and on;
3. GJK/EPA tolerance 1e-6 vs the default 1e-9: largest change in distances and points;
4. deep penetration on 400 seeded random course configurations: penetrating rows and
   how many Coal's EPA put below the capsule bound (rows replaced by the bound);
5. EPA accuracy for a straight robot lying along a horizontal course cylinder, at
   EPA's default 128 iterations and at 1000;
6. self-collision: how close each guarded module pair of the Eely can come within its
   joint limits (projected gradient descent on the joint angles from seeded starts);
7. Coal's normal for two capsules whose axes cross (0 or an arbitrary unit vector);
8. (``--closed-loop``) the collision-avoidance controller in MuJoCo (ca_single_tb with
   other goals and starts) with and without ``[avoidance] self_collision``: the closest
   guarded module pair over each run, both resolutions.

    .venv/bin/python benchmarks/collision_facts.py [--closed-loop]     (~35 s, +~80 s)
"""

from __future__ import annotations

import importlib.util
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from usm_qp import DEFAULT_ROBOT, Robot
from usm_qp.collision import ModulePairs, World, kernels
from usm_qp.paths import SCENES_DIR

COURSE = SCENES_DIR / "course.xml"


def _configurations(robot, world):
    spec = importlib.util.spec_from_file_location(
        "collision_benchmark", Path(__file__).with_name("collision.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return [robot.state(q) for q in module.configurations(robot, world, 20)]


def _median_us(world, states, rounds=500, repeat_one=False) -> float:
    """Median step [us]: the states taking turns call by call, or (``repeat_one``) each
    state ``rounds`` times in a row."""
    for s in states:
        world.distances(s)
    order = ([s for s in states for _ in range(rounds)] if repeat_one
             else [s for _ in range(rounds) for s in states])
    times, perf = [], time.perf_counter
    for s in order:
        t0 = perf()
        world.distances(s)
        times.append(perf() - t0)
    return 1e6 * float(np.median(times))


def broad_phase(robot, states) -> None:
    world = World.from_mjcf(COURSE)
    world.colliders(robot)
    within = sum(len(world.distances(s)) for s in states)
    full = sum(len(world.candidates(s)) for s in states)
    loose = world._bounds.copy()
    loose[:, 12] = 1e9  # bounding capsules that contain everything: sphere-AABB only
    world._bounds = loose
    sphere_only = sum(len(world.candidates(s)) for s in states)
    print(f"1. pairs to Coal: sphere-AABB alone {sphere_only}, with the capsule test {full}; "
          f"within d_i = 1 m: {within}")


def _cached(robot) -> World:
    """A course World with Pinocchio's default back: cached GJK guesses on."""
    world = World.from_mjcf(COURSE)
    world.colliders(robot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        for request in world._pairs.data.distanceRequests:
            request.enable_cached_gjk_guess = True
    return world


def _trajectory(robot, states, ticks=400) -> list:
    """A slow motion through the course (5 mm and ~0.1 deg per tick), as a control loop."""
    q = states[10].q.copy()
    out = []
    for i in range(ticks):
        q = q.copy()
        q[0] += 0.005
        q[7:] += 0.002 * np.sin(i / 10 + np.arange(robot.n_joints))
        out.append(robot.state(q))
    return out


def timing(robot, states) -> None:
    world = World.from_mjcf(COURSE)
    turns, repeated = _median_us(world, states), _median_us(world, states, repeat_one=True)
    print(f"2. median step: configurations taking turns {turns:.1f} us, each repeated in a "
          f"row {repeated:.1f} us; cached GJK guesses on (Pinocchio's default): taking turns "
          f"{_median_us(_cached(robot), states):.1f} us, repeated in a row "
          f"{_median_us(_cached(robot), states, repeat_one=True):.1f} us")
    path = _trajectory(robot, states)
    print(f"   a slow trajectory (400 ticks): cached guesses off "
          f"{_median_us(world, path, rounds=5):.1f} us, on "
          f"{_median_us(_cached(robot), path, rounds=5):.1f} us")


def tolerance(robot, states) -> None:
    a, b = World.from_mjcf(COURSE), World.from_mjcf(COURSE, tolerance=1e-6)
    dd = dp = 0.0
    for s in states:
        A, B = a.distances(s), b.distances(s)
        dd = max(dd, float(np.abs(A.distance - B.distance).max()))
        dp = max(dp, float(np.abs(A.point_robot - B.point_robot).max()))
    print(f"3. tolerance 1e-6 vs 1e-9: distances differ by up to {dd:.1e} m, robot witness "
          f"points by up to {dp:.1e} m")


def deep_penetration(robot) -> None:
    world = World.from_mjcf(COURSE)
    replaced = []
    capsule_rows = world._capsule_rows
    world._capsule_rows = lambda pairs: replaced.append(len(pairs)) or capsule_rows(pairs)
    rng = np.random.default_rng(0)
    penetrating = 0
    for _ in range(400):
        q = robot.random_configuration(rng, margin=0.3)
        q[:3] = rng.uniform([3.0, -1.0, -0.8], [13.0, 1.0, 0.8])
        penetrating += int((world.distances(robot.state(q)).distance < 0).sum())
    print(f"4. 400 random course configurations (default_rng(0)): {penetrating} penetrating "
          f"rows, {sum(replaced)} below the capsule bound (replaced by it)")


def coaxial(robot) -> None:
    q = robot.neutral()
    q[3:7] = [0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5)]  # straight, along world y
    for iterations in (128, 1000):
        world = World.from_mjcf(COURSE)
        world.colliders(robot)
        for request in world._pairs.data.distanceRequests:
            request.epa_max_iterations = iterations
        errors = []
        for offset in (0.0, 1e-3):
            q[:3] = [5.0 + offset, 0.0, -0.5]  # on obstacle_h0's axis, then 1 mm off it
            D = world.distances(robot.state(q))
            rows = [k for k in range(len(D)) if D.obstacles[k] == "obstacle_h0"
                    and D.geometries[k].startswith("module")]
            expected = offset - 0.085 - 0.5  # dist(axis, axis) - r - R
            errors.append(float(np.abs(D.distance[rows] - expected).max()))
        print(f"5. robot along a cylinder's axis, EPA {iterations} iterations: error "
              f"{errors[0]:.1e} m on the axis, {errors[1]:.1e} m 1 mm off it")


def fold_reach(robot, starts: int = 16, steps: int = 300) -> None:
    """Per guarded pair: the smallest distance found by descending it along its own
    Jacobian row (step 0.02 rad, clipped to the joint limits) from seeded starts."""
    pairs = ModulePairs(robot, safety=0.05)
    lower, upper = robot.joint_lower, robot.joint_upper
    rng = np.random.default_rng(0)
    best = {}
    for k, pair in enumerate(pairs.pairs):
        i, j = pairs._first[k], pairs._second[k]
        for _ in range(starts):
            q = robot.neutral()
            q[7:] = rng.uniform(lower, upper)
            for _ in range(steps):
                D = pairs.distances(robot.state(q))
                row = int(np.flatnonzero((D.pair_index[:, 0] == i) & (D.pair_index[:, 1] == j))[0])
                g = D.J[row, 6:]
                q[7:] = np.clip(q[7:] - 0.02 * g / (np.linalg.norm(g) + 1e-12), lower, upper)
                best[pair] = min(best.get(pair, np.inf), float(D.distance[row]))
    order = sorted(best, key=best.get)
    print(f"6. closest approach within the joint limits ({starts} starts x {steps} steps per "
          f"pair): {order[0]} {best[order[0]]:.3f} m, next {order[1]} {best[order[1]]:.3f} m; "
          f"pairs that reach below 0.05 / 0.1 / 0.3 m: "
          f"{sum(v < 0.05 for v in best.values())} / {sum(v < 0.1 for v in best.values())} / "
          f"{sum(v < 0.3 for v in best.values())} of {len(best)}")


def crossing_normals() -> None:
    """Coal's result for two r = 0.085 capsules whose axes cross (no unique normal)."""
    import coal

    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    a, b = coal.Capsule(0.085, 0.5), coal.Capsule(0.085, 0.5)
    found = []
    for angle in (np.pi / 2, np.pi / 3, 0.3):
        c, s = np.cos(angle), np.sin(angle)
        turn = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
        result = coal.DistanceResult()
        d = coal.distance(a, coal.Transform3s(), b, coal.Transform3s(turn, np.zeros(3)),
                          request, result)
        found.append(f"{np.degrees(angle):.0f} deg: d {d:.3f}, normal {np.round(result.normal, 3)}")
    print("7. crossing capsule axes (common normal +-x): " + "; ".join(found))


def closed_loop(robot) -> None:
    """Closest guarded module pair [m] over closed-loop runs that ask for a fold."""
    from usm_qp.paths import TASKS_DIR
    from usm_qp.scenarios import load_scenario, run_scenario

    coil = [65.0, -41.0, 65.0, -4.0, -65.0, 65.0, -65.0, 19.0]  # examples/self_collision_fold
    curled = "[" + ",".join(f"{0.8 * a:.2f}" for a in coil) + "]"
    cases = {"goal behind": ["avoidance.goal=[-8.0,0.5,0.0]"],
             "goal beside the tail": ["avoidance.goal=[-1.2,0.4,0.0]"],
             "curled start, goal past the tail": ["avoidance.goal=[-0.6,-0.9,-0.85]",
                                                  f"initial.joints_deg={curled}"]}
    pairs = ModulePairs(robot, safety=0.05)
    for case, sets in cases.items():
        found = []
        for resolution in ("srmtp", "hqp"):
            for on in ("false", "true"):
                scenario = load_scenario(TASKS_DIR / "ca_single_tb.toml", resolution=resolution,
                                         sets=[*sets, "duration_s=30.0",
                                               f"avoidance.self_collision={on}"])
                log = run_scenario(scenario, robot).log
                rows = [pairs.distances(robot.state(q)) for q in log.q[::2]]
                closest = min(float(D.distance.min()) for D in rows)
                head_tail = min(float(D.distance[k]) for D in rows  # the one pair that folds
                                for k in range(len(D)) if D.pairs[k] == ("module_0", "module_8"))
                found.append(f"{resolution} {'with' if on == 'true' else 'without'} "
                             f"{closest:.3f} / {head_tail:.3f}")
        print(f"8. closed loop, {case}: closest guarded pair / module_0-module_8 [m]: "
              + ", ".join(found))


def main() -> None:
    robot = Robot.from_mjcf(DEFAULT_ROBOT)
    states = _configurations(robot, World.from_mjcf(COURSE))
    broad_phase(robot, states)
    timing(robot, states)
    tolerance(robot, states)
    deep_penetration(robot)
    coaxial(robot)
    fold_reach(robot)
    crossing_normals()
    print(f"(SLACK = {kernels.SLACK:g} m per m of segment length)")
    if "--closed-loop" in sys.argv[1:]:
        closed_loop(robot)


if __name__ == "__main__":
    main()
