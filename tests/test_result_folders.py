"""Result folders: modes follow the umask, a replacement is atomic (a reader in another
process never finds the folder missing, nor a half-written one), a failure leaves the
old folder as it was."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario, run_scenario, write_outputs
from usm_qp.scenarios.folders import exchange, file_mode, process_umask, replacing_folder

LINUX = sys.platform.startswith("linux")


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.fixture
def umask():
    """Set the process umask for a test, and restore it."""
    saved = os.umask(0o022)
    os.umask(saved)
    yield lambda mask: os.umask(mask)
    os.umask(saved)


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002, 0o027])
def test_modes_follow_the_umask(tmp_path, umask, mask):
    umask(mask)
    assert process_umask() == mask and file_mode() == 0o666 & ~mask
    with replacing_folder(tmp_path / "out") as new:
        (new / "a.txt").write_text("a")
        (new / "sub").mkdir()
    assert _mode(tmp_path / "out") == 0o777 & ~mask
    assert _mode(tmp_path / "out" / "a.txt") == 0o666 & ~mask
    assert _mode(tmp_path / "out" / "sub") == 0o777 & ~mask


def test_a_written_run_has_the_users_modes_everywhere(tmp_path, umask):
    umask(0o022)
    result = run_scenario(load_scenario(TASKS_DIR / "drift.toml", sets=["duration_s=0.2"]))
    fd, video = tempfile.mkstemp(suffix=".mp4", dir=tmp_path)  # mkstemp: mode 0600
    os.write(fd, b"not really a video")
    os.close(fd)
    assert _mode(Path(video)) == 0o600
    out = write_outputs(result, tmp_path / "run", formats=("npz", "csv"),
                        extra_files={"video.mp4": video})
    assert not Path(video).exists()  # moved, not copied
    assert (out / "video.mp4").read_bytes() == b"not really a video"
    entries = [out, *out.rglob("*")]
    assert len(entries) > 8
    for entry in entries:
        assert _mode(entry) == (0o755 if entry.is_dir() else 0o644), entry


READER = """
import os, sys
out, stop = sys.argv[1], sys.argv[2]
looks = missing = torn = 0
seen = set()
while not os.path.exists(stop):
    looks += 1
    try:
        with open(os.path.join(out, "content")) as f:
            text = f.read()
    except FileNotFoundError:
        missing += 1
        continue
    generation, _, body = text.partition(":")
    torn += body != generation * 50
    seen.add(generation)
print(looks, missing, torn, len(seen))
"""


def _replace_while_reading(out: Path, atomic: bool, replacements: int = 300) -> list[int]:
    """Replace ``out`` again and again while another process reads it as fast as it
    can; the reader's counts: looks, times missing, torn reads, generations seen."""
    with replacing_folder(out) as new:
        (new / "content").write_text("0:" + "0" * 50)
    stop = out.parent / "stop"
    reader = subprocess.Popen([sys.executable, "-c", READER, str(out), str(stop)],
                              stdout=subprocess.PIPE, text=True)
    time.sleep(0.5)  # the reader is running
    for k in range(1, replacements + 1):
        with replacing_folder(out, atomic=atomic) as new:
            (new / "content").write_text(f"{k % 10}:" + str(k % 10) * 50)
            (new / "padding").write_bytes(os.urandom(4096))
    stop.touch()
    output, _ = reader.communicate(timeout=30)
    stop.unlink()
    return [int(x) for x in output.split()]


@pytest.mark.skipif(not LINUX, reason="renameat2(RENAME_EXCHANGE) is Linux's")
def test_a_concurrent_reader_never_finds_the_folder_missing(tmp_path):
    assert exchange(tmp_path, tmp_path) in (True, False)  # the call itself works here
    looks, missing, torn, generations = _replace_while_reading(tmp_path / "out", atomic=True)
    assert generations >= 5, "the reader did not run during the replacements"
    assert looks > 1000
    assert missing == 0 and torn == 0
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no temporary folder left


def test_rename_aside_fallback_replaces_completely(tmp_path):
    """Where the exchange is missing: complete folders only (a short window without)."""
    looks, missing, torn, generations = _replace_while_reading(tmp_path / "out", atomic=False,
                                                               replacements=100)
    assert torn == 0 and looks > 0
    assert (tmp_path / "out" / "content").read_text().startswith("0:")  # the 100th
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_a_failure_keeps_the_old_folder(tmp_path):
    with replacing_folder(tmp_path / "out") as new:
        (new / "content").write_text("old")
    with pytest.raises(RuntimeError), replacing_folder(tmp_path / "out") as new:
        (new / "content").write_text("new, half")
        raise RuntimeError("the run failed while writing")
    assert (tmp_path / "out" / "content").read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
