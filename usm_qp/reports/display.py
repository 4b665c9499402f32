"""Displays and OpenGL back-ends: can a viewer window open here, which back-end renders.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, and uses it only for
the offscreen :class:`mujoco.Renderer` (``egl``: a headless context on the GPU or in
Mesa's software rasteriser; ``glfw`` or unset: a hidden GLFW window, which needs a
display that answers). The passive viewer (``mujoco.viewer``) always opens a GLFW
window on the display, whatever ``MUJOCO_GL`` says. So on Linux the command line picks
``egl`` for every command that opens no viewer, display or not (a ``DISPLAY`` that is
set but does not answer, as in a detached ssh session, cannot stop a video), and leaves
``MUJOCO_GL`` unset when a viewer is asked for (:func:`choose_gl_backend`): a viewer and
its video then share GLFW on the display the viewer checked. A value the user set is
always kept, and ``egl``, which MuJoCo refuses outright on macOS and Windows, is never
forced there.

A GLFW initialisation failure inside the viewer's own thread ends the whole process, so
:func:`check_display` asks GLFW first, from Python, for a display and a window it can
open, and says in one line why not.
"""

from __future__ import annotations

import os
import sys
import warnings

from usm_qp.errors import UsmQpError


class RenderingError(UsmQpError):
    """The live viewer or the video cannot start: no display, no OpenGL context, or no
    video encoder."""


def choose_gl_backend(viewer: bool = False) -> str | None:
    """Set ``MUJOCO_GL`` for this process before MuJoCo loads: ``egl`` on Linux unless a
    ``viewer`` is asked for and there is a display (headless offscreen rendering, which
    needs no display); otherwise MuJoCo's own default (GLFW, on the display the viewer
    uses too). A value the user set is kept. Returns the value in force (None: unset);
    once ``mujoco`` is imported it changes nothing."""
    has_display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if "mujoco" not in sys.modules and sys.platform.startswith("linux") and not (
            viewer and has_display):
        os.environ.setdefault("MUJOCO_GL", "egl")
    return os.environ.get("MUJOCO_GL")


def check_display() -> None:
    """Raise :class:`RenderingError` (one line) unless a viewer window can open here: a
    ``DISPLAY`` (or ``WAYLAND_DISPLAY``), GLFW initialised on it, a hidden window with an
    OpenGL context created and destroyed."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise RenderingError("--viewer needs a display, and this session has none (DISPLAY "
                             "is not set); run it under xvfb-run -a, or use --video instead")
    try:
        import glfw
    except ImportError as e:
        raise RenderingError(f"--viewer needs the glfw package ({e})") from None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # glfw warns GLFWError; the line below says it
        if not glfw.init():
            raise RenderingError(f"--viewer: cannot open the display "
                                 f"{os.environ.get('DISPLAY', '')!r} (GLFW failed to "
                                 "initialise); use --video instead")
        try:
            glfw.window_hint(glfw.VISIBLE, glfw.FALSE)
            window = glfw.create_window(64, 64, "usm-qp probe", None, None)
            if not window:
                raise RenderingError("--viewer: the display has no usable OpenGL (GLFW "
                                     "cannot create a window); use --video instead")
            glfw.destroy_window(window)
        finally:
            glfw.default_window_hints()
            glfw.terminate()
