"""``usm-qp run NAME|PATH.toml``: one scenario, its metrics, time series and plots."""

from __future__ import annotations

import argparse
import signal
import sys
import tempfile
import threading
from pathlib import Path

from usm_qp.cli.common import add_subcommand, check_writable
from usm_qp.cli.watch import add_watch_arguments, check_speed, open_watchers
from usm_qp.errors import ConfigError

FORMATS = ("npz", "csv")
DESCRIPTION = """\
Runs a shipped scenario (by name, see usm-qp scenarios) or a scenario file, and writes \
into the output folder: metrics.json, the time series (timeseries.npz, and CSV with \
--format csv), PNG plots and the resolved scenario. --viewer shows the run live in \
MuJoCo's viewer (closing the window ends the run, and what was simulated so far is \
written); --video adds video.mp4, rendered offscreen as the run goes. Neither is \
counted in the run's real-time factor.

--rerun DIR runs again what the results folder DIR ran (its resolved scenario), into \
DIR-rerun unless --out says otherwise."""
EXAMPLES = """\
  usm-qp run pf_spiral_3d                      # into results/pf_spiral_3d/
  usm-qp run ca_single_tb --viewer --speed 4   # watch it, 4 x real time
  usm-qp run ca_course --resolution hqp --solver proxqp --video
  usm-qp run my_scenario.toml --out results/mine
  usm-qp run drift --set duration_s=20 --set current.velocity=[0.2,0,0]
  usm-qp run pf_spiral_a --format csv --out /tmp/spiral
  usm-qp run --rerun results/pf_spiral_3d      # into results/pf_spiral_3d-rerun
"""


def add_parser(sub, allocations, resolutions) -> None:
    """Register the subcommand."""
    run = add_subcommand(sub, "run", "run a scenario: metrics, time series, plots (video, "
                         "live viewer)", DESCRIPTION, EXAMPLES)
    run.add_argument("scenario", nargs="?",
                     help="a shipped scenario's name (see usm-qp scenarios) or a scenario file")
    run.add_argument("--rerun", metavar="DIR",
                     help="run again what the results folder DIR ran (instead of a scenario)")
    run.add_argument("--out", help="output folder (default results/<scenario name>)")
    run.add_argument("--allocation", choices=allocations, help="thrust allocation method")
    run.add_argument("--solver", help="QP back-end name (qpsolvers), e.g. daqp, proxqp, osqp")
    run.add_argument("--resolution", choices=resolutions,
                     help="task-stack resolution (for task-stack scenarios)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a scenario value, e.g. --set control.dynamic.kp=[2,2,2,1,1,1]")
    run.add_argument("--format", action="append", default=[], choices=FORMATS,
                     help="also write the time series in this format (timeseries.npz is "
                          "always written; repeatable)")
    add_watch_arguments(run, "also write video.mp4 (MuJoCo's offscreen renderer; ~40 ms "
                             "per frame, 10 frames per simulated second)")
    run.set_defaults(func=run_command)


def _summary(name: str, m: dict) -> str:
    extra = {k: v for k, v in m.items()
             if k.endswith(("_m", "_deg", "_mps")) and isinstance(v, int | float)}
    return (f"{name}: {m['duration_s']:.1f} s simulated, realtime factor "
            f"{m['realtime_factor']:.1f}, controller {m['controller_time_us']['median']:.0f} us "
            f"(p95 {m['controller_time_us']['p95']:.0f}), saturation "
            f"{m['saturation_fraction']:.1%}" + "".join(f", {k}={v:.4g}" for k, v in extra.items()))


def _scenario(args: argparse.Namespace):
    """The scenario to run: the named one with the overrides, or a results folder's."""
    from usm_qp.scenarios import load_scenario
    from usm_qp.scenarios.catalog import find_scenario

    if args.rerun is None:
        if args.scenario is None:
            raise ConfigError("run: give a scenario (a shipped name or a file) or --rerun DIR")
        return load_scenario(find_scenario(args.scenario), sets=args.set,
                             allocation_method=args.allocation, allocation_solver=args.solver,
                             resolution_solver=args.solver, resolution=args.resolution)
    given = [flag for flag, value in (("a scenario", args.scenario), ("--set", args.set),
                                      ("--allocation", args.allocation),
                                      ("--solver", args.solver),
                                      ("--resolution", args.resolution)) if value]
    if given:
        raise ConfigError(f"--rerun runs the folder's scenario as it was: drop {given[0]}")
    from usm_qp.scenarios import rerun_scenario

    return rerun_scenario(Path(args.rerun))


def _output(args: argparse.Namespace, name: str) -> Path:
    if args.out is not None:
        return Path(args.out)
    if args.rerun is not None:
        return Path(f"{Path(args.rerun).resolve()}-rerun")
    return Path(f"results/{name}")


class InterruptStop:
    """An on-tick callback that ends the run cleanly at the first tick after a Ctrl-C
    (SIGINT), so that what was simulated so far is written, as when the viewer's window
    is closed (``stopped_by`` "interrupt" in metrics.json); a second Ctrl-C interrupts
    at once. Use it as a context manager: it holds the SIGINT handler while the run goes
    (in the main thread only; elsewhere it never stops a run)."""

    name = "interrupt"

    def __init__(self):
        self.at: float | None = None  # simulated time of the tick that stopped [s]
        self.asked = False
        self._previous = None

    def __enter__(self) -> InterruptStop:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None

    def _handler(self, signum, frame) -> None:
        self.asked = True  # the next Ctrl-C goes to the handler before this one
        signal.signal(signal.SIGINT, self._previous or signal.default_int_handler)

    def __call__(self, tick) -> bool:
        if self.asked and self.at is None:
            self.at = tick.t
        return self.asked


def _watched_run(scenario, args: argparse.Namespace, video: Path | None,
                 interrupt: InterruptStop, out: Path):
    """Run the scenario with the viewer / video / progress bar asked for (and ``interrupt``
    watching for Ctrl-C); the result, the simulated time at which the viewer's window
    was closed (None: it was not) and the finished video (None: none, or it was dropped
    when its encoder failed, with a warning)."""
    from usm_qp.scenarios.runner import load_robot, run_scenario

    robot = load_robot(scenario)
    model = decorations = None
    if args.viewer or video is not None:
        from usm_qp.reports.decorations import Decorations
        from usm_qp.simulation.scene_model import simulation_model

        model = simulation_model(scenario.robot_path, scenario.scene_path)
        decorations = Decorations.for_scenario(scenario, robot)
    watch = open_watchers(model, decorations, viewer=args.viewer, speed=check_speed(args),
                          video=video, progress_s=scenario.duration_s, label=scenario.name,
                          video_shown_as=out / "video.mp4")
    try:
        result = run_scenario(scenario, robot, on_tick=[*watch.callbacks, interrupt])
    except BaseException:
        watch.close(finished=False)
        raise
    finished = watch.close(finished=True)
    return result, None if watch.viewer is None else watch.viewer.closed_at, finished


def run_command(args: argparse.Namespace) -> int:
    """Load, check the output folder and the display, run, write; print the headline."""
    from usm_qp.scenarios import write_outputs

    scenario = _scenario(args)
    out = _output(args, scenario.name)
    check_writable(out)
    check_speed(args)
    if args.viewer:
        from usm_qp.reports.display import check_display

        check_display()  # one line and exit 2 on a headless machine, before any work
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f".{out.name}.", dir=out.parent) as tmp:
        video = Path(tmp) / "video.mp4" if args.video else None
        with InterruptStop() as interrupt:
            result, closed_at, video = _watched_run(scenario, args, video, interrupt, out)
        write_outputs(result, out, formats=tuple(dict.fromkeys(("npz", *args.format))),
                      extra_files={"video.mp4": video} if video else None,
                      command=getattr(args, "command_line", None))
    print(_summary(scenario.name, result.metrics))
    if closed_at is not None:
        sys.stderr.write(f"usm-qp: viewer closed at t = {closed_at:.2f} s; the results hold "
                         "the run up to then\n")
    if interrupt.at is not None:
        sys.stderr.write(f"usm-qp: interrupted at t = {interrupt.at:.2f} s; the results hold "
                         "the run up to then\n")
    print(f"wrote {out}/: {', '.join(sorted(p.name for p in out.iterdir()))}")
    return 130 if interrupt.at is not None else 0
