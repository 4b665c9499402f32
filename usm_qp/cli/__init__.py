"""The ``usm-qp`` command line. Bad input exits with status 2 and one line, no traceback.

One module per subcommand: ``report``, ``run``, ``replay``, ``scenarios``, ``bench``.
"""

from __future__ import annotations

import argparse
import io
import os
import shlex
import sys
import warnings
from importlib import metadata

from usm_qp.cli import bench, replay, report, run, scenarios
from usm_qp.cli.common import Parser, check_writable
from usm_qp.errors import UsmQpError
from usm_qp.reports.display import choose_gl_backend

__all__ = ["build_parser", "check_writable", "main"]

EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE: stdout's reader went away

DESCRIPTION = """\
Inverse kinematics and motion control of underwater swimming manipulators (snake robots
with joints and thrusters): run the shipped scenarios or your own, watch them live or
replay them, compare resolutions and QP back-ends on benches, report on a robot model."""
EXAMPLES = """\
examples:
  usm-qp scenarios                          # the shipped scenarios
  usm-qp run pf_spiral_3d --video           # results/pf_spiral_3d/ with video.mp4
  usm-qp run ca_single_tb --viewer          # watch it live (needs a display)
  usm-qp replay results/ca_single_tb        # play it back
  usm-qp bench --quick                      # the comparison bench, a few minutes
  usm-qp report --robot robots/usm7.xml     # frames, masses, thruster matrix rank

usm-qp COMMAND --help says more about each command; docs/ has the rest."""


def _version() -> str:
    try:
        return metadata.version("usm-qp")
    except metadata.PackageNotFoundError:
        return "unknown"


def build_parser() -> Parser:
    """The ``usm-qp`` argument parser with its subcommands."""
    from usm_qp.bench import MONTE_CARLO_METHODS
    from usm_qp.scenarios.config import ALLOCATIONS, RESOLUTIONS

    parser = Parser(prog="usm-qp", description=DESCRIPTION, epilog=EXAMPLES,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"usm-qp {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser,
                                metavar="COMMAND")
    run.add_parser(sub, ALLOCATIONS, RESOLUTIONS)
    replay.add_parser(sub)
    scenarios.add_parser(sub)
    bench.add_parser(sub, ALLOCATIONS, RESOLUTIONS, tuple(MONTE_CARLO_METHODS))
    report.add_parser(sub)
    return parser


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """``warnings.showwarning`` of the CLI: ``usm-qp: warning: ...`` on one line of
    stderr (the category named when it is not the project's own)."""
    text = " ".join(str(message).split())
    if not category.__module__.startswith("usm_qp"):
        text += f" ({category.__name__})"
    (file or sys.stderr).write(f"usm-qp: warning: {text}\n")


def _stdout_gone() -> int:
    """The reader of stdout went away (``usm-qp scenarios | head -1``): point stdout at
    /dev/null, so that the flush at exit raises nothing, and return 141 (128 + SIGPIPE,
    the status a shell reports for a command killed by a closed pipe)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, io.UnsupportedOperation):  # stdout without a descriptor
        pass
    return EXIT_BROKEN_PIPE


def main(argv: list[str] | None = None) -> int:
    """Entry point: run a subcommand; user errors print one line and return 2; warnings
    print one line each; a closed stdout pipe returns 141 quietly."""
    shown = warnings.showwarning
    warnings.showwarning = _one_line_warning
    try:
        status = _main(sys.argv[1:] if argv is None else list(argv))
        sys.stdout.flush()  # a closed pipe shows here, not at exit
        return status
    except BrokenPipeError:
        return _stdout_gone()
    finally:
        warnings.showwarning = shown


def _asks_for_viewer(argv: list[str]) -> bool:
    """Whether the command line opens the live viewer: ``--viewer`` (or an abbreviation
    of it that the parser accepts), or ``replay`` without ``--video``. Read from the words
    themselves, before the parser, whose choices load MuJoCo (and with it the OpenGL
    back-end, :func:`usm_qp.reports.display.choose_gl_backend`)."""
    end = argv.index("--") if "--" in argv else len(argv)
    words = [w.split("=", 1)[0] for w in argv[:end]]
    command = next((w for w in words if not w.startswith("-")), None)
    if any(len(w) >= len("--vie") and "--viewer".startswith(w) for w in words):
        return True
    return command == "replay" and not any(
        len(w) >= len("--vid") and "--video".startswith(w) for w in words)


def _os_error_line(e: OSError) -> str:
    """An OSError in one line: the file and the system's reason, or the first line of
    the message when there is no reason (an encoder's broken pipe, as imageio says it)."""
    if e.strerror:
        return f"{e.filename}: {e.strerror}" if e.filename else e.strerror
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__


def _main(argv: list[str]) -> int:
    choose_gl_backend(viewer=_asks_for_viewer(argv))  # before the parser loads MuJoCo
    args = build_parser().parse_args(argv)
    args.command_line = shlex.join(["usm-qp", *argv])
    try:
        return args.func(args)
    except BrokenPipeError:
        raise
    except UsmQpError as e:
        sys.stderr.write(f"usm-qp: error: {e}\n")
        return 2
    except OSError as e:
        sys.stderr.write(f"usm-qp: error: {_os_error_line(e)}\n")
        return 2
    except KeyboardInterrupt:  # Ctrl-C: the viewer and the video are closed on the way
        sys.stderr.write("usm-qp: interrupted\n")
        return 130
