"""``usm-qp --help`` and every subcommand's: terminal text with an example each, no
reStructuredText or Markdown markup, no module docstrings; ``--version``."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

import usm_qp

COMMANDS = ("run", "replay", "scenarios", "bench", "report")
MARKUP = re.compile(r"``|:(func|class|mod|meth|attr):|\*\*|\.\. ")


@pytest.fixture
def help_text(capsys, monkeypatch):
    """``usm-qp ARGS --help`` as printed on an 80-column terminal."""
    from usm_qp.cli import main

    monkeypatch.setenv("COLUMNS", "80")

    def text(*argv: str) -> str:
        with pytest.raises(SystemExit) as done:
            main([*argv, "--help"])
        assert done.value.code == 0
        return capsys.readouterr().out

    return text


@pytest.mark.parametrize("command", COMMANDS)
def test_subcommand_help_is_terminal_text_with_examples(help_text, command):
    text = help_text(command)
    assert text.startswith(f"usage: usm-qp {command}")
    examples = text.split("\nexamples:\n", 1)[1].splitlines()
    assert any(line.strip().startswith(f"usm-qp {command}") for line in examples)
    assert not MARKUP.search(text), MARKUP.search(text)
    assert max(len(line) for line in text.splitlines()) <= 80


def test_top_level_help_lists_every_command_and_examples(help_text):
    text = help_text()
    for command in COMMANDS:
        assert re.search(rf"^\s+{command}\s", text, re.M), command
    assert "examples:" in text and "usm-qp replay" in text
    assert not MARKUP.search(text)
    assert "The ``usm-qp`` command line" not in text  # not the module docstring


def test_version_is_the_package_version():
    done = subprocess.run([sys.executable, "-m", "usm_qp.cli", "--version"],
                          capture_output=True, text=True, timeout=120)
    assert done.stdout.strip() == f"usm-qp {usm_qp.__version__}"


def test_readme_layout_names_every_shipped_robot():
    """The README's ``robots/`` row names each robot file the package ships (and no
    other), read from the data folder itself."""
    from pathlib import Path

    from usm_qp.paths import ROBOTS_DIR

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    row = next(line for line in readme.splitlines() if line.startswith("| `robots/` |"))
    shipped = {p.stem for p in ROBOTS_DIR.glob("*.xml")}
    named = set(re.findall(r"`(eely|usm\d+)(?:\.xml)?`", row))
    assert "usm13" in shipped and named == shipped
