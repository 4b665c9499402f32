"""Thrust allocation benchmark: pinv + clip (thesis eq. 3.13) vs the saturated QP.

    .venv/bin/python benchmarks/allocation.py [--demands 1000] [--solvers daqp quadprog]
                                               [--write-docs]

For T(q) straight, bent and random, draws feasible demands (T u, |u| <= 40 N) and
unreachable ones (T u with |u| <= 120 N plus noise) and prints the mean / max wrench
error of both methods and the mean time per allocation.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np

from usm_qp import DEFAULT_ROBOT, Robot
from usm_qp.control.allocation import ThrustAllocator

PROJECT_ROOT = Path(__file__).resolve().parents[1]


DOC = PROJECT_ROOT / "docs" / "simulation.md"


def configurations(robot: Robot, rng: np.random.Generator) -> dict[str, np.ndarray]:
    bent = robot.neutral()
    bent[7:] = np.radians([30.0, 20.0, -30.0, 20.0, 30.0, -20.0, 30.0, 20.0])
    return {"straight": robot.neutral(), "bent": bent,
            "random": robot.random_configuration(rng)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demands", type=int, default=1000)
    parser.add_argument("--solvers", nargs="+", default=["daqp", "quadprog"])
    parser.add_argument("--write-docs", action="store_true")
    args = parser.parse_args()
    rows = benchmark(args.demands, args.solvers)
    table = ["| config | demand | method | mean error | max error | mean time [us] | QP used |",
             "|---|---|---|---|---|---|---|"]
    table += [f"| {c} | {k} | {m} | {e:.2e} | {x:.2e} | {t:.1f} | {u:.0%} |"
              for c, k, m, e, x, t, u in rows]
    print("\n".join(table))
    if args.write_docs:
        block = "<!-- alloc:start -->\n" + "\n".join(table) + "\n<!-- alloc:end -->"
        DOC.write_text(re.sub(r"<!-- alloc:start -->.*<!-- alloc:end -->", block,
                              DOC.read_text(), flags=re.S))
        print(f"updated {DOC}")


def benchmark(n_demands: int, solver_names: list[str]) -> list[tuple]:
    """Rows (config, demand kind, method, mean error, max error, mean time [us], QP share)."""
    robot = Robot.from_mjcf(DEFAULT_ROBOT)
    rng = np.random.default_rng(20181)
    rows = []
    for name, q in configurations(robot, rng).items():
        T = robot.thruster_matrix(q)
        demands = {
            "feasible": [T @ rng.uniform(-40, 40, 7) for _ in range(n_demands)],
            "too large": [T @ rng.uniform(-120, 120, 7) + rng.normal(size=6)
                          for _ in range(n_demands)],
        }
        allocators = {"pinv+clip": ThrustAllocator("pinv")}
        allocators |= {f"qp/{s}": ThrustAllocator("qp", solver=s) for s in solver_names}
        for kind, taus in demands.items():
            for label, alloc in allocators.items():
                results = [alloc.allocate(T, tau) for tau in taus]
                errors = np.array([r.error for r in results])
                times = np.array([r.time for r in results]) * 1e6
                used = np.mean([r.used_qp for r in results])
                rows.append((name, kind, label, errors.mean(), errors.max(), times.mean(),
                             used))
    return rows


if __name__ == "__main__":
    main()
