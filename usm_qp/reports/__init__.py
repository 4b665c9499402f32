"""Watching runs: the live viewer, the video and the progress bar (on-tick callbacks of the
closed loop, :func:`usm_qp.simulation.runner.run`), replay of a results folder, and the
decorations the viewer and the video share (docs/viewer.md).

This layer sits above the scenarios (it reads a scenario's path, goal and obstacles) and
below the command line. MuJoCo is imported by its modules, not by this package, so the
command line can choose the OpenGL back-end first (:mod:`usm_qp.reports.display`).
"""
