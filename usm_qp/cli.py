"""The ``usm-qp`` command line. Bad input exits with status 2 and one line, no traceback."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

os.environ.setdefault("MUJOCO_GL", "egl")  # headless offscreen rendering, before mujoco loads
from pathlib import Path

from usm_qp.errors import ConfigError, UsmQpError
from usm_qp.monte_carlo import MONTE_CARLO_METHODS
from usm_qp.paths import DEFAULT_ROBOT
from usm_qp.scenarios.config import ALLOCATIONS, RESOLUTIONS


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse prints usage too)
        sys.stderr.write(f"usm-qp: error: {message}\n")
        raise SystemExit(2)


def _cmd_report(args: argparse.Namespace) -> int:
    from usm_qp.kinematics import Robot
    from usm_qp.model_report import write_model_report

    robot = Robot.from_mjcf(args.robot)
    report = write_model_report(robot, Path(args.out))
    agree = report["mujoco_agreement"]
    print(f"{robot.path.name}: nq={report['nq']} nv={report['nv']} "
          f"mass={report['total_mass_kg']:.2f} kg length={report['total_length_m']:.2f} m "
          f"rank T straight/bent={report['thruster_matrix_rank']['straight']}/"
          f"{report['thruster_matrix_rank']['bent']} "
          f"MuJoCo-Pinocchio max |dJ|={agree['max_jacobian_error']:.1e}")
    print(f"wrote {args.out}/model_report.json and {args.out}/model.png")
    return 0


def check_writable(out: Path) -> None:
    """Refuse an output folder that cannot be created or written, before any work.

    Probes with a real temporary file in the nearest existing ancestor (root ignores
    permission bits, so os.access alone would say yes to a read-only mount).
    """
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out}: exists and is not a folder")
    parent = out.resolve()
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(f"{out}: {parent} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".usm-qp-probe.", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise ConfigError(f"{out}: output folder is not writable ({e.strerror})") from None


def _cmd_run(args: argparse.Namespace) -> int:
    from usm_qp.scenarios import load_scenario, run_scenario, write_outputs

    scenario = load_scenario(args.scenario, sets=args.set, allocation_method=args.allocation,
                             allocation_solver=args.solver, resolution_solver=args.solver,
                             resolution=args.resolution)
    out = Path(args.out or f"results/{scenario.name}")
    check_writable(out)
    result = run_scenario(scenario)
    write_outputs(result, out, video=args.video)
    m = result.metrics
    extra = {k: v for k, v in m.items()
             if k.endswith(("_m", "_deg", "_mps")) and isinstance(v, int | float)}
    print(f"{scenario.name}: {m['duration_s']:.1f} s simulated, realtime factor "
          f"{m['realtime_factor']:.1f}, controller {m['controller_time_us']['median']:.0f} us "
          f"(p95 {m['controller_time_us']['p95']:.0f}), saturation "
          f"{m['saturation_fraction']:.1%}" + "".join(f", {k}={v:.4g}" for k, v in extra.items()))
    print(f"wrote {out}/: {', '.join(sorted(p.name for p in out.iterdir()))}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from usm_qp.bench import plan, run_bench, write_bench

    out = Path(args.out)
    check_writable(out)
    if args.monte_carlo is not None:
        return _monte_carlo(args, out)
    jobs = plan(args.quick, args.scenario, args.backend, args.resolution, args.allocation)
    command = "usm-qp bench" + (" --quick" if args.quick else "") + "".join(
        f" --{flag} {value}" for flag in ("scenario", "backend", "resolution", "allocation")
        for value in getattr(args, flag)) + f" --out {args.out}"
    rows = run_bench(jobs, workers=args.workers, dask=args.dask)
    write_bench(rows, out, command)
    failed = sum(r["status"] != "ok" for r in rows)
    print(f"{len(rows)} runs ({failed} failed); wrote {out}/bench.json, bench.md and "
          f"comparison figures")
    return 0


def _monte_carlo(args: argparse.Namespace, out: Path) -> int:
    from usm_qp.bench import run_bench, write_bench
    from usm_qp.monte_carlo import monte_carlo_summary, plan_monte_carlo

    command = f"usm-qp bench --monte-carlo {args.monte_carlo} --seed {args.seed}" + "".join(
        f" --method {m}" for m in args.method) + f" --out {args.out}"
    with tempfile.TemporaryDirectory(prefix="usm-qp-worlds-") as world_dir:
        jobs = plan_monte_carlo(args.monte_carlo, args.seed, Path(world_dir), args.method)
        rows = run_bench(jobs, workers=args.workers, dask=args.dask)
        write_bench(rows, out, command, world_dir=Path(world_dir))
    for method, s in monte_carlo_summary(rows).items():
        print(f"{method}: goals {100 * s['goal_rate']:.0f} %, runs with collisions "
              f"{s['runs_with_collisions']}/{s['runs']}, min CAP distance "
              f"{s['min_distance_cap']}, deadlocks {s['deadlocks']}")
    print(f"wrote {out}/monte_carlo.md, monte_carlo.json, bench.json, worlds/")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``usm-qp`` argument parser with its subcommands."""
    parser = _Parser(prog="usm-qp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    report = sub.add_parser("report", help="model report: frames, masses, T(q) rank, agreement")
    report.add_argument("--robot", default=str(DEFAULT_ROBOT), help="robot MJCF file")
    report.add_argument("--out", default="results/report", help="output folder")
    report.set_defaults(func=_cmd_report)
    run = sub.add_parser("run", help="run a scenario TOML: metrics.json, time series, plots")
    run.add_argument("scenario", help="scenario file (tasks/*.toml)")
    run.add_argument("--out", help="output folder (default results/<scenario name>)")
    run.add_argument("--allocation", choices=ALLOCATIONS, help="thrust allocation method")
    run.add_argument("--solver", help="QP back-end name (qpsolvers)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a scenario value, e.g. --set control.dynamic.kp=[2,2,2,1,1,1]")
    run.add_argument("--video", action="store_true",
                     help="also render video.mp4 with MuJoCo's offscreen renderer (MUJOCO_GL=egl)")
    run.add_argument("--resolution", choices=RESOLUTIONS,
                     help="task-stack resolution (for task-stack scenarios)")
    run.set_defaults(func=_cmd_run)
    bench = sub.add_parser("bench", help="scenarios x resolutions x allocations x back-ends")
    bench.add_argument("--quick", action="store_true", help="short runs (a few minutes)")
    bench.add_argument("--out", default="results/bench", help="output folder")
    bench.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                       help="local worker processes")
    bench.add_argument("--dask", metavar="ADDRESS", help="run on a Dask cluster instead")
    bench.add_argument("--scenario", action="append", default=[],
                       help="only this scenario (repeatable)")
    bench.add_argument("--backend", action="append", default=[],
                       help="only this QP back-end (repeatable)")
    bench.add_argument("--resolution", action="append", default=[],
                       choices=RESOLUTIONS, help="only this resolution")
    bench.add_argument("--allocation", action="append", default=[], choices=ALLOCATIONS,
                       help="only this allocation")
    bench.add_argument("--monte-carlo", type=int, metavar="N",
                       help="N seeded random obstacle worlds instead of the scenarios")
    bench.add_argument("--seed", type=int, default=0, help="first world's seed")
    bench.add_argument("--method", action="append", default=[],
                       choices=tuple(MONTE_CARLO_METHODS),
                       help="Monte Carlo: only this method (repeatable)")
    bench.set_defaults(func=_cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point: run a subcommand; user errors print one line and return 2."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except UsmQpError as e:
        sys.stderr.write(f"usm-qp: error: {e}\n")
        return 2
    except OSError as e:
        sys.stderr.write(f"usm-qp: error: {e.filename or ''}: {e.strerror}\n")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
