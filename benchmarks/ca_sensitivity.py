"""How much a collision-avoidance run's figures move under round-off (docs/reliability.md).

Runs ``ca_course`` with ``--resolution hqp`` twice unchanged (the same process: the two
must be bit-identical) and then with the start moved along x by 1e-12, 1e-9 and 1e-6 m,
and prints each run's closest CAP distance, closest whole-body distance, time to the
goal and the ticks whose HQP levels were degraded. A change of the start far below any
physical meaning stands for what reordering a floating-point sum does to a tick.

    .venv/bin/python benchmarks/ca_sensitivity.py [scenario] [resolution]
"""

from __future__ import annotations

import sys
import warnings

import numpy as np

from usm_qp.scenarios import load_scenario, run_scenario
from usm_qp.scenarios.catalog import find_scenario


def _run(name: str, resolution: str, dx: float):
    path = find_scenario(name)
    x, y, z = load_scenario(path).initial.position
    sets = (f"initial.position=[{x + dx!r},{y!r},{z!r}]",)
    return run_scenario(load_scenario(path, sets=sets, resolution=resolution))


def main(name: str = "ca_course", resolution: str = "hqp") -> None:
    warnings.simplefilter("ignore")
    print(f"{name}, resolution {resolution}")
    first = _run(name, resolution, 0.0)
    again = _run(name, resolution, 0.0)
    same = all(np.array_equal(getattr(first.log, k), getattr(again.log, k), equal_nan=True)
               for k in ("t", "q", "zeta", "thrust"))
    print(f"same start twice: bit-identical time series: {same}")
    print("start dx [m]  min CAP distance [m]  min whole-body [m]  time to goal [s]  degraded")
    for dx, result in [(0.0, first)] + [(dx, _run(name, resolution, dx))
                                        for dx in (1e-12, 1e-9, 1e-6)]:
        m = result.metrics
        print(f"{dx:12.0e}  {m['min_distance']:20.4f}  {m['min_distance_whole_body']:18.4f}"
              f"  {m.get('time_to_goal') or float('nan'):16.2f}"
              f"  {m['solver_fallbacks']['degraded_ticks']:8d}")


if __name__ == "__main__":
    main(*sys.argv[1:3])
