"""The closed-loop self-collision table of docs/collision.md ("Self-collision").

Runs the shipped scenario ``ca_fold`` (robots/usm13.xml holds its base and reaches for
its own tail, so its front chain folds back along the body) in MuJoCo with the
self-collision task off and on (``--set avoidance.self_collision=false/true``), for
the HQP and SRMTP with the scenario's velocity-damper form, and for SRMTP with the
thesis' tasks form (``avoidance.form="tasks"``: switched CA tasks and the switched
self-collision task). For each run it prints:

* the closest guarded (non-adjacent) module pair over the run, simulated: the run's
  ``min_self_distance`` metric (metrics.json), the pair and when;
* the same for the configuration the controller planned: the simulated base with the
  joints at their references (``ControlOutput.joint_ref``, read by an on-tick callback),
  and the servo lag max |q_ref - q| [deg] at the simulated closest approach: the task
  constrains the reference, the servos follow it with that lag;
* whether and when the end effector came within the goal tolerance, the obstacle
  contact events (MuJoCo), and the end effector's final distance to the goal.

    .venv/bin/python benchmarks/self_collision_scenario.py [--duration S]   (~2 min)
"""

from __future__ import annotations

import argparse

import numpy as np

from usm_qp import Robot
from usm_qp.collision import ModulePairs
from usm_qp.scenarios import load_scenario, run_scenario
from usm_qp.scenarios.catalog import find_scenario

CASES = (("hqp", "damper"), ("srmtp", "damper"), ("srmtp", "tasks"))


def closest(pairs: ModulePairs, robot: Robot, configurations) -> tuple[float, str, int]:
    """Smallest guarded-pair distance [m] over ``configurations``, its pair and index."""
    best, state = (np.inf, "", -1), None
    for k, q in enumerate(configurations):
        state = robot.state(q, out=state)
        D = pairs.distances(state)
        i = int(np.argmin(D.distance))
        if D.distance[i] < best[0]:
            best = (float(D.distance[i]), "-".join(D.pairs[i]), k)
    return best


def run_case(resolution: str, form: str, task: bool, duration: float | None) -> dict:
    """One closed-loop run of ca_fold and its figures (module docstring)."""
    sets = [f'avoidance.form="{form}"', f"avoidance.self_collision={str(task).lower()}"]
    if duration is not None:
        sets.append(f"duration_s={duration}")
    scenario = load_scenario(find_scenario("ca_fold"), sets=sets, resolution=resolution)
    robot = Robot.from_mjcf(scenario.robot_path)
    references = []
    result = run_scenario(scenario, robot,
                          on_tick=lambda tick: references.append(tick.output.joint_ref.copy()))
    q, m = result.log.q, result.metrics
    planned = q.copy()
    planned[:, 7:] = np.array(references)  # tick k's reference, from tick k's state
    pairs = ModulePairs(robot, safety=scenario.avoidance.self_safety)
    simulated = closest(pairs, robot, q)
    ref = closest(pairs, robot, planned)
    k = max(simulated[2], 1)
    lag = np.degrees(np.abs(planned[k - 1, 7:] - q[k, 7:]).max())  # tick k-1's ref, state k
    goal = np.asarray(scenario.avoidance.goal)
    final = np.linalg.norm(robot.state(q[-1]).position("end_effector") - goal)
    assert abs(simulated[0] - m["min_self_distance"]) < 1e-12  # the metric is this minimum
    return {"resolution": resolution, "form": form, "task": task,
            "safety": scenario.avoidance.self_safety, "simulated": simulated,
            "time": float(result.log.t[simulated[2]]), "planned": ref, "lag": lag,
            "reached": m["time_to_goal"], "collisions": m["collisions"], "final": final}


def row(r: dict) -> str:
    d, pair, _ = r["simulated"]
    below = max(0.0, r["safety"] - d) * 1e3
    reached = "no" if r["reached"] is None else f"{r['reached']:.1f} s"
    self_form = ("damper" if r["form"] == "damper" else "switched") if r["task"] else "-"
    return (f"| {r['resolution']} | {r['form']} | {self_form} | {d:.4f} | {pair} | "
            f"{r['time']:.1f} | {below:.1f} | {r['planned'][0]:.4f} | {r['lag']:.1f} | "
            f"{reached} | {r['final']:.3f} | {r['collisions']} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=None,
                        help="simulated time per run [s] (default: the scenario's)")
    args = parser.parse_args()
    print("| resolution | form | self-collision task | closest pair, simulated [m] | pair | "
          "at [s] | below d_s [mm] | closest pair, planned [m] | servo lag there [deg] | "
          "goal reached | final goal distance [m] | obstacle contacts |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for resolution, form in CASES:
        for task in (False, True):
            print(row(run_case(resolution, form, task, args.duration)), flush=True)


if __name__ == "__main__":
    main()
