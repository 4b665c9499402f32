"""Benchmark: one collision step (docs/collision.md) against the thesis obstacle course.

3 CAPs + 9 module capsules of the Eely against ``robots/scenes/course.xml`` (8 cylinders):
broad phase + narrow phase (Coal, signed) + distance Jacobians (compiled around Coal), i.e.
``World.distances(state, influence=d_i)`` from an already computed KinematicState.
Configurations: seeded, bent, collision-free (every geometry >= 5 cm from every obstacle),
the base along the course's centre line (most have many pairs inside d_i). The
configurations take turns call by call (as in a control loop, every tick differs).
Prints the median and quartiles per call, and the broad phase's pairs. Then the
self-collision step on the same configurations: ``ModulePairs.distances(state,
influence)`` for the Eely's 24 guarded module pairs (one Coal call for all of them, no
broad phase), at the SelfCollision task's default d_i = 0.3 m and with every pair's row.

    .venv/bin/python benchmarks/collision.py [--influence 1.0] [--repeat 2000] [--tolerance 1e-9]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from usm_qp import DEFAULT_ROBOT, Robot
from usm_qp.collision import World
from usm_qp.collision.self_pairs import ModulePairs
from usm_qp.paths import SCENES_DIR


def configurations(robot: Robot, world: World, n: int, seed: int = 2018) -> list[np.ndarray]:
    """Seeded, collision-free bent configurations with the base along the course."""
    rng = np.random.default_rng(seed)
    qs = []
    for x in np.linspace(3.0, 13.0, 10 * n):
        q = robot.random_configuration(rng, margin=0.6)
        q[:3] = [x, rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)]
        q[3:7] = [1.0, 0.0, 0.0, 0.0]  # upright, heading +x
        if world.distances(robot.state(q), influence=0.05).distance.size == 0:
            qs.append(q)  # every geometry at least 5 cm from every obstacle
    step = max(1, len(qs) // n)
    return qs[::step][:n]


def timed(call, states: list, repeat: int) -> np.ndarray:
    """[us] per call of ``call(state)``, the states taking turns (after one warm round)."""
    for state in states:
        call(state)
    times = []
    perf = time.perf_counter
    for _ in range(repeat):
        for state in states:
            t0 = perf()
            call(state)
            times.append(perf() - t0)
    return np.array(times) * 1e6


def self_collision(robot: Robot, states: list, repeat: int) -> None:
    """Print the self-collision step's median and quartiles at d_i = 0.3 m and inf."""
    pairs = ModulePairs(robot, safety=0.05)
    for influence in (0.3, np.inf):
        rows = [len(pairs.distances(s, influence)) for s in states]
        us = timed(lambda s, d=influence: pairs.distances(s, d), states, repeat)
        q1, med, q3 = np.percentile(us, [25, 50, 75])
        print(f"self-collision step: {len(pairs.pairs)} module pairs, d_i = {influence} m "
              f"({sum(rows)} rows over {len(states)} configurations): median {med:.1f} us "
              f"(quartiles {q1:.1f} / {q3:.1f} us)")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--influence", type=float, default=1.0, help="d_i [m]")
    parser.add_argument("--repeat", type=int, default=2000, help="calls per configuration")
    parser.add_argument("--configurations", type=int, default=20)
    parser.add_argument("--tolerance", type=float, default=1e-9, help="GJK/EPA tolerance [m]")
    args = parser.parse_args(argv)
    robot = Robot.from_mjcf(DEFAULT_ROBOT)
    world = World.from_mjcf(SCENES_DIR / "course.xml", tolerance=args.tolerance)
    states = [robot.state(q) for q in configurations(robot, world, args.configurations)]
    pairs = [len(world.distances(s, influence=args.influence)) for s in states]
    candidates = [len(world.candidates(s, influence=args.influence)) for s in states]
    us = timed(lambda s: world.distances(s, influence=args.influence), states, args.repeat)
    q1, med, q3 = np.percentile(us, [25, 50, 75])
    names = world.colliders(robot).names
    print(f"collision step: {len(names)} robot geometries x {len(world.obstacles)} obstacles, "
          f"d_i = {args.influence} m, GJK/EPA tolerance {args.tolerance:g} m, "
          f"{len(states)} configurations taking turns x {args.repeat} calls")
    print(f"pairs within d_i per configuration: min {min(pairs)}, median "
          f"{int(np.median(pairs))}, max {max(pairs)}")
    print(f"pairs handed to Coal by the broad phase: {sum(candidates)} for {sum(pairs)} "
          f"within d_i ({len(states)} configurations)")
    print(f"median {med:.1f} us  (quartiles {q1:.1f} / {q3:.1f} us; target <= 30 us)")
    self_collision(robot, states, args.repeat)


if __name__ == "__main__":
    main()
