"""What ``usm-qp run`` and ``usm-qp replay`` share: the viewer, the video and the progress
bar, opened together as on-tick callbacks and closed together whatever happens.

MuJoCo is imported only when they open (after the command line has chosen its OpenGL
back-end, :func:`usm_qp.reports.display.choose_gl_backend`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from usm_qp.cli.common import positive_float
from usm_qp.errors import ConfigError

if TYPE_CHECKING:
    from usm_qp.reports.decorations import Decorations
    from usm_qp.reports.progress import RunProgress
    from usm_qp.reports.video import VideoRecorder
    from usm_qp.reports.viewer import LiveViewer


def add_watch_arguments(parser, video_help: str, video_metavar: str | None = None) -> None:
    """``--viewer``, ``--speed`` and ``--video`` (a flag, or a file with ``video_metavar``)."""
    parser.add_argument("--viewer", action="store_true",
                        help="show it live in MuJoCo's viewer (needs a display); closing the "
                             "window ends it")
    parser.add_argument("--speed", type=positive_float, metavar="X",
                        help="viewer pace: X simulated seconds per wall second (default 1, "
                             "real time)")
    if video_metavar is None:
        parser.add_argument("--video", action="store_true", help=video_help)
    else:
        parser.add_argument("--video", metavar=video_metavar, help=video_help)


def check_speed(args) -> float:
    """The viewer's speed; --speed without --viewer is refused (it would do nothing)."""
    if args.speed is not None and not args.viewer:
        raise ConfigError("--speed sets the viewer's pace: give --viewer too")
    return 1.0 if args.speed is None else args.speed


@dataclass
class Watchers:
    """The callbacks watching a run (each None when not asked for)."""

    viewer: LiveViewer | None = None
    video: VideoRecorder | None = None
    progress: RunProgress | None = None

    @property
    def callbacks(self) -> list:
        """The on-tick callbacks, video before viewer (the viewer may sleep to pace)."""
        return [c for c in (self.progress, self.video, self.viewer) if c is not None]

    def close(self, finished: bool) -> Path | None:
        """Close everything; the finished video's path (None: no video, or not
        ``finished``, when the partial file is removed)."""
        try:
            if self.progress is not None:
                self.progress.close()
            if self.viewer is not None:
                self.viewer.close()
        except BaseException:
            if self.video is not None:
                self.video.abort()
            raise
        if self.video is None:
            return None
        if finished:
            return self.video.close()
        self.video.abort()
        return None


def open_watchers(model, decorations: Decorations | None, *, viewer: bool, speed: float,
                  video: Path | None, progress_s: float | None = None,
                  label: str = "run", video_shown_as: Path | None = None) -> Watchers:
    """Open the viewer (first: it refuses a headless machine), the video (named
    ``video_shown_as`` in its messages) and the progress bar that were asked for; on a
    failure, close what was opened."""
    from usm_qp.reports.progress import RunProgress
    from usm_qp.reports.video import VideoRecorder
    from usm_qp.reports.viewer import LiveViewer

    watch = Watchers()
    try:
        if viewer:
            watch.viewer = LiveViewer(model, decorations, speed=speed)
        if video is not None:
            watch.video = VideoRecorder(model, video, decorations, shown_as=video_shown_as)
        if progress_s is not None:
            watch.progress = RunProgress(progress_s, label)
    except BaseException:
        watch.close(finished=False)
        raise
    return watch
