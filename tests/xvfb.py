"""A virtual X display for the viewer tests: Xvfb from Debian's ``xvfb`` package (.ci/run
installs it where it can); the tests that need it skip, saying why, where it is missing."""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess

import pytest

SCREEN = (960, 720)  # the viewer's window is 2/3 of it: 640 x 480, at the top left
NO_XVFB = "Xvfb is not installed (Debian: apt-get install xvfb); the real viewer needs a display"


@contextlib.contextmanager
def virtual_display():
    """Start Xvfb on a free display number; yields the ``DISPLAY`` value (":N")."""
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip(NO_XVFB)
    read, write = os.pipe()
    server = subprocess.Popen([xvfb, "-displayfd", str(write), "-screen", "0",
                               f"{SCREEN[0]}x{SCREEN[1]}x24", "-nolisten", "tcp"],
                              pass_fds=(write,), stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    os.close(write)
    try:
        with os.fdopen(read) as pipe:
            number = pipe.readline().strip()  # Xvfb writes it once it accepts clients
        if not number:
            pytest.skip("Xvfb did not start (no display number reported)")
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(10)


def display_env(display: str) -> dict[str, str]:
    """The environment of a child process on ``display``, MuJoCo choosing its own GL."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    return env | {"DISPLAY": display}
