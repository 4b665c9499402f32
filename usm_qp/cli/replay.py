"""``usm-qp replay DIR``: play a finished run back from its results folder."""

from __future__ import annotations

import argparse
import contextlib
import tempfile
from pathlib import Path

from usm_qp.cli.common import add_subcommand, check_writable
from usm_qp.cli.watch import add_watch_arguments, check_speed, open_watchers
from usm_qp.errors import ConfigError

DESCRIPTION = """\
Plays a finished run from its results folder (the one usm-qp run wrote): the logged \
states, with the path, the obstacles, the CAP spheres and their distance lines drawn as \
in the run's own video. No controller and no physics run: what is shown is what was \
logged. --viewer (the default when neither is given) shows it in MuJoCo's viewer, \
paced to real time or --speed; --video OUT.mp4 renders it offscreen."""
EXAMPLES = """\
  usm-qp replay results/ca_single_tb          # in the viewer, real time
  usm-qp replay results/pf_spiral_3d --viewer --speed 10
  usm-qp replay results/ca_course --video /tmp/ca.mp4   # headless, to a file
"""


def add_parser(sub) -> None:
    """Register the subcommand."""
    replay = add_subcommand(sub, "replay", "play a finished run back (viewer or video)",
                            DESCRIPTION, EXAMPLES)
    replay.add_argument("folder", metavar="DIR", help="a results folder of usm-qp run")
    add_watch_arguments(replay, "render the replay to this MP4 file", video_metavar="OUT.mp4")
    replay.set_defaults(func=run_command)


def _video_path(args: argparse.Namespace) -> Path | None:
    if args.video is None:
        return None
    path = Path(args.video)
    if path.suffix.lower() != ".mp4":
        raise ConfigError(f"--video {args.video}: the file must end in .mp4")
    if path.is_dir():
        raise ConfigError(f"--video {args.video}: is a folder")
    check_writable(path.parent)
    return path


def _play(record, model, decorations, args: argparse.Namespace, speed: float,
          video: Path | None):
    """Replay through the viewer and / or into a temporary video that then replaces
    ``video`` in one step (no half-written file, ever; its folder is created as ``run
    --out`` creates its own). The replay's summary, and whether the video was written
    (False too when its encoder failed, with a warning)."""
    from usm_qp.reports.replay import replay

    with contextlib.ExitStack() as stack:
        partial = None
        if video is not None:
            video.parent.mkdir(parents=True, exist_ok=True)
            tmp = stack.enter_context(tempfile.TemporaryDirectory(prefix=f".{video.name}.",
                                                                  dir=video.parent))
            partial = Path(tmp) / "video.mp4"
        watch = open_watchers(model, decorations, viewer=args.viewer, speed=speed,
                              video=partial, video_shown_as=video)
        try:
            played = replay(record, watch.callbacks, model=model)
        except BaseException:
            watch.close(finished=False)
            raise
        written = watch.close(finished=True) is not None
        if written:
            partial.replace(video)
    return played, written


def run_command(args: argparse.Namespace) -> int:
    """Load the folder, check the video file and the display, play; print what ran."""
    from usm_qp.reports.decorations import Decorations
    from usm_qp.reports.replay import load_model
    from usm_qp.scenarios import load_results
    from usm_qp.scenarios.runner import load_robot

    args.viewer = args.viewer or args.video is None
    video = _video_path(args)
    speed = check_speed(args)
    record = load_results(Path(args.folder))
    if args.viewer:
        from usm_qp.reports.display import check_display

        check_display()  # one line and exit 2 on a headless machine, before any work
    model = load_model(Path(record.model_path))
    decorations = Decorations.for_scenario(record.scenario, load_robot(record.scenario))
    played, written = _play(record, model, decorations, args, speed, video)
    print(f"replayed {played.ticks} ticks (t = 0 to {played.t_end:.2f} s) of {args.folder}"
          + (f"; wrote {video}" if written else "")
          + ("; viewer closed" if played.stopped_by == "viewer" else ""))
    return 0
