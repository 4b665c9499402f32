"""Run a thesis scenario from Python, with overrides, and read its metrics.

The single-obstacle case of thesis 5.4.1 (task set T_b) with the HQP and velocity
dampers, shortened to 25 s; no output folder is written (see write_outputs for that).
A table of the scenario is the parameter object of its component, so an override from
Python is ``replace`` on that object (validated like the file).

    python examples/scenario_from_python.py
"""

from __future__ import annotations

from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario, run_scenario


def main() -> None:
    scenario = load_scenario(TASKS_DIR / "ca_single_tb.toml", resolution="hqp",
                             sets=['allocation.method="qp"'])
    scenario = scenario.replace(duration_s=25.0,
                                avoidance=scenario.avoidance.replace(cruise_speed=0.5))
    result = run_scenario(scenario)
    m = result.metrics
    print(f"{scenario.name} ({m['resolution']}, {m['avoidance_form']} form): goal reached "
          f"{m['goal_reached']} at {m['time_to_goal']} s, closest CAP {m['min_distance']:.3f} m "
          f"(R_o = {scenario.avoidance.radius}, d_s = "
          f"{scenario.avoidance.safety_distance}), collisions {m['collisions']}, "
          f"realtime factor {m['realtime_factor']:.1f}")
    assert m["collisions"] == 0 and m["goal_reached"]


if __name__ == "__main__":
    main()
