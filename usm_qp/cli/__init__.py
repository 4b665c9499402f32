"""The ``usm-qp`` command line. Bad input exits with status 2 and one line, no traceback.

One module per subcommand: ``report``, ``run``, ``scenarios``, ``bench``.
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")  # headless offscreen rendering, before mujoco loads

from importlib import metadata  # noqa: E402

from usm_qp.cli import bench, report, run, scenarios  # noqa: E402
from usm_qp.cli.common import Parser, check_writable  # noqa: E402
from usm_qp.errors import UsmQpError  # noqa: E402

__all__ = ["build_parser", "check_writable", "main"]


def _version() -> str:
    try:
        return metadata.version("usm-qp")
    except metadata.PackageNotFoundError:
        return "unknown"


def build_parser() -> Parser:
    """The ``usm-qp`` argument parser with its subcommands."""
    from usm_qp.bench import MONTE_CARLO_METHODS
    from usm_qp.scenarios.config import ALLOCATIONS, RESOLUTIONS

    parser = Parser(prog="usm-qp", description="Inverse kinematics and motion control of "
                    "underwater swimming manipulators: scenarios, benches, model reports.")
    parser.add_argument("--version", action="version", version=f"usm-qp {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    report.add_parser(sub)
    run.add_parser(sub, ALLOCATIONS, RESOLUTIONS)
    scenarios.add_parser(sub)
    bench.add_parser(sub, ALLOCATIONS, RESOLUTIONS, tuple(MONTE_CARLO_METHODS))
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
