"""``usm-qp scenarios``: the shipped scenarios, by name, with their descriptions."""

from __future__ import annotations

import argparse

from usm_qp.cli.common import add_subcommand

DESCRIPTION = """\
One line per scenario shipped with usm-qp: its name, which usm-qp run accepts from any \
folder, and what it runs. Copy a file (--paths says where) to start your own."""
EXAMPLES = """\
  usm-qp scenarios
  usm-qp scenarios --paths                        # where each file is
"""


def add_parser(sub) -> None:
    """Register the subcommand."""
    scenarios = add_subcommand(sub, "scenarios", "list the shipped scenarios (usm-qp run NAME)",
                               DESCRIPTION, EXAMPLES)
    scenarios.add_argument("--paths", action="store_true", help="also print each file's path")
    scenarios.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """One line per shipped scenario: name and description (and path)."""
    from usm_qp.scenarios.catalog import shipped_scenarios

    shipped = shipped_scenarios()
    width = max(len(s.name) for s in shipped)
    for s in shipped:
        print(f"{s.name:{width}}  {s.description}" + (f"  ({s.path})" if args.paths else ""))
    return 0
