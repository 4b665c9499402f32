"""What the subcommands share: the one-line argument parser and the output-folder check."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import textwrap
from pathlib import Path

from usm_qp.errors import ConfigError

HELP_WIDTH = 79  # columns of the --help paragraphs


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit status 2 (no usage text)."""

    def error(self, message: str):
        sys.stderr.write(f"usm-qp: error: {message}\n")
        raise SystemExit(2)


def add_subcommand(sub, name: str, summary: str, description: str,
                   examples: str) -> argparse.ArgumentParser:
    """A subcommand whose ``--help`` is plain terminal text: ``summary`` (one line, also
    in ``usm-qp --help``), ``description`` (a paragraph) and ``examples`` (command lines
    with a comment each, kept as written); the description's paragraphs are wrapped."""
    text = "\n\n".join(textwrap.fill(p, HELP_WIDTH) for p in description.split("\n\n"))
    return sub.add_parser(name, help=summary, description=f"{summary}.\n\n{text}",
                          epilog=f"examples:\n{examples}",
                          formatter_class=argparse.RawDescriptionHelpFormatter)


def _int_at_least(text: str, least: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"must be >= {least}, got {value}")
    return value


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    return _int_at_least(text, 1)


def nonnegative_int(text: str) -> int:
    """An argparse type: an integer >= 0."""
    return _int_at_least(text, 0)


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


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
