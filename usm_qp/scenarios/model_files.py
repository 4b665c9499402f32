"""The files a robot or scene MJCF reads, gathered so that they can be written elsewhere.

A run's model is more than one file: a scene includes the robot (``<include file>``), a
robot or scene may name mesh, height-field, skin and texture files, through its
``<compiler>`` folders or not. :func:`collect_files` reads an MJCF and everything it
references, recursively, keeping their layout relative to a common folder, so that
every relative reference resolves in the copy exactly as in the original (MuJoCo reads
an include relative to the main model file or to the including file, an asset relative
to the main model file and its compiler folder: every candidate that exists is carried).

A reference written as an absolute path (a Monte-Carlo world includes the robot by its
absolute path) is rewritten to :data:`PLACEHOLDER`, which :func:`write_files` replaces
with the folder the copy is written to (or with a path relative to each file, for a copy
that must keep working when its folder moves).

The bench carries a scenario to a Dask worker this way (:mod:`usm_qp.bench.bundle`),
and a results folder keeps the model it was simulated with
(:mod:`usm_qp.scenarios.results`).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from pathlib import Path

PLACEHOLDER = "@@usm-qp-bundle@@"  # stands for the folder the files are written in
# MJCF elements that name a file, and the <compiler> directory their relative path uses
_ASSETS = {"mesh": "meshdir", "skin": "meshdir", "hfield": "meshdir", "texture": "texturedir"}
_TEXTURE_FACES = ("fileright", "fileleft", "fileup", "filedown", "filefront", "fileback")

FileEntry = tuple[str, bytes, bool]  # (path relative to the root, content, templated)


def _dirs(tree: ET.ElementTree) -> dict[str, str]:
    """``meshdir`` / ``texturedir`` of a file's ``<compiler>`` (``assetdir`` sets both)."""
    found: dict[str, str] = {}
    for compiler in tree.iter("compiler"):
        asset = compiler.get("assetdir")
        for key in ("meshdir", "texturedir"):
            value = compiler.get(key, asset)
            if value:
                found[key] = value
    return found


def _references(path: Path, main: Path) -> list[tuple[str, list[Path], bool]]:
    """The files ``path`` names: (attribute value, candidate paths, is an MJCF include)."""
    try:
        tree = ET.parse(path)
    except (ET.ParseError, OSError):
        return []  # whoever compiles the copy reports the broken file, as for the original
    dirs = _dirs(tree)
    bases = [path.parent, main.parent]
    found = []
    for element in tree.iter():
        if element.tag in ("include", "model") and element.get("file"):
            value = element.get("file")
            found.append((value, [b / value for b in bases], True))
            continue
        if element.tag not in _ASSETS:
            continue
        directory = dirs.get(_ASSETS[element.tag], "")
        for attribute in ("file", *(_TEXTURE_FACES if element.tag == "texture" else ())):
            value = element.get(attribute)
            if value:
                found.append((value, [b / directory / value for b in bases] +
                              [b / value for b in bases], False))
    for value in {d for d in dirs.values() if Path(d).is_absolute()}:
        found.append((value, [], False))  # an absolute compiler folder: rewritten only
    return found


def _collect(path: Path, main: Path, files: set[Path], absolute: dict[Path, set[str]]) -> None:
    """Add ``path`` and everything it references (recursively through includes)."""
    path = path.resolve()
    if path in files or not path.is_file():
        return
    files.add(path)
    for value, candidates, nested in _references(path, main):
        if Path(value).is_absolute():
            absolute.setdefault(path, set()).add(value)
        for candidate in candidates:
            if candidate.is_file():
                if nested:
                    _collect(candidate, main, files, absolute)
                else:
                    files.add(candidate.resolve())


def _templated(path: Path, values: set[str], root: Path) -> bytes:
    """The file's text with each absolute reference under ``root`` made relative to
    :data:`PLACEHOLDER`."""
    text = path.read_text()
    for value in sorted(values, key=len, reverse=True):
        target = Path(value).resolve()
        if target.is_relative_to(root):
            moved = f"{PLACEHOLDER}/{target.relative_to(root).as_posix()}"
            for quote in ('"', "'"):
                text = text.replace(f"{quote}{value}{quote}", f"{quote}{moved}{quote}")
    return text.encode()


def collect_files(models: Iterable[str | Path], extra: Iterable[str | Path] = ()
                  ) -> tuple[Path, tuple[FileEntry, ...]]:
    """The common folder and every file of the MJCF ``models`` (each read as a main model
    file) plus the plain files ``extra``, as ``(relative path, content, templated)``."""
    files: set[Path] = {Path(p).resolve() for p in extra}
    absolute: dict[Path, set[str]] = {}
    for model in models:
        _collect(Path(model), Path(model).resolve(), files, absolute)
    root = Path(os.path.commonpath([p.parent for p in files]))
    entries = tuple(
        (p.relative_to(root).as_posix(),
         _templated(p, absolute[p], root) if p in absolute else p.read_bytes(),
         p in absolute) for p in sorted(files))
    return root, entries


def write_files(files: Iterable[FileEntry], folder: str | Path, relative: bool = False) -> Path:
    """Write ``files`` under ``folder`` (returned, resolved); a templated file's
    :data:`PLACEHOLDER` becomes the folder's absolute path, or with ``relative`` the path
    from that file's own folder to ``folder`` (a copy that may move)."""
    root = Path(folder).resolve()
    marker = PLACEHOLDER.encode()
    for name, content, templated in files:
        target = root / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if templated:
            here = os.path.relpath(root, target.parent) if relative else root.as_posix()
            content = content.replace(marker, os.fsencode(Path(here).as_posix()))
        target.write_bytes(content)
    return root
