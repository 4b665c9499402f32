"""The documentation builds without warnings (mkdocs --strict), every page in the nav, and
the API reference has an entry for every public name: everything in ``usm_qp.__all__``
and every public module's public names."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import pytest

import usm_qp

PROJECT_ROOT = Path(__file__).resolve().parents[1]
NOT_API = ("usm_qp.cli.__main__",)  # runs the command when imported


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings_handlers.python")
    out = tmp_path_factory.mktemp("site")
    result = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q",
                             "-d", str(out)], cwd=PROJECT_ROOT, capture_output=True,
                            text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return out


def test_docs_build_strict(site):
    assert (site / "scenario_reference" / "index.html").is_file()
    assert (site / "results" / "index.html").is_file()


def _anchors(site: Path) -> set[str]:
    ids = set()
    for page in (site / "api").rglob("index.html"):
        ids |= set(re.findall(r'id="(usm_qp[\w.]*)"', page.read_text()))
    return ids


def _public_modules() -> list[str]:
    names = ["usm_qp"]
    for info in pkgutil.walk_packages(usm_qp.__path__, "usm_qp."):
        if any(part.startswith("_") for part in info.name.split(".")) or \
                info.name.startswith("usm_qp.data") or info.name in NOT_API:
            continue
        names.append(info.name)
    return names


def _public_names(module) -> list[str]:
    """``__all__``, else what the module itself defines without a leading underscore."""
    if hasattr(module, "__all__"):
        return list(module.__all__)
    return [name for name, value in vars(module).items() if not name.startswith("_")
            and (inspect.isclass(value) or inspect.isfunction(value))
            and value.__module__ == module.__name__]


def test_every_public_name_has_an_api_entry(site):
    anchors = _anchors(site)
    index = set(re.findall(r'id="(usm_qp[\w.]*)"', (site / "api" / "index.html").read_text()))
    missing = [f"usm_qp.{name}" for name in usm_qp.__all__ if f"usm_qp.{name}" not in index]
    checked = 0
    for name in _public_modules():
        module = importlib.import_module(name)
        if name != "usm_qp" and name not in anchors:
            missing.append(name)
        for member in _public_names(module):
            checked += 1
            if f"{name}.{member}" not in anchors:
                missing.append(f"{name}.{member}")
    assert checked > 300  # the reference covers the package, not a corner of it
    assert not missing, f"no API entry for {missing}"


def test_docstring_roles_are_rendered_as_code(site):
    page = (site / "api" / "scenarios" / "index.html").read_text()
    assert ":class:`" not in page and ":func:`" not in page
    assert "<code>Scenario</code>" in page
