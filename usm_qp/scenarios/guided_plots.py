"""Figures of guided runs: 3D trajectory and two projections with the path or the
obstacles, path deviation, distances with the R_o line (thesis figs. 5.2-5.13)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

CAP_COLOURS = {"cap_e": "tab:blue", "cap_b": "tab:green", "cap_r": "tab:orange"}


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _obstacle_boxes(ax, obstacles, a: int, b: int) -> None:
    """Each obstacle geom's world bounding box, projected on axes (a, b)."""
    for g in obstacles:
        lo, hi = g.aabb_lower, g.aabb_upper
        ax.add_patch(Rectangle((lo[a], lo[b]), hi[a] - lo[a], hi[b] - lo[b],
                               color="0.55", alpha=0.6, lw=0))


def _tracks(log, series, context) -> dict[str, np.ndarray]:
    if "obstacles" in context:
        return {k.removeprefix("position_"): v for k, v in series.items()
                if k.startswith("position_")}
    return {"base": log.q[:, :3]}


def _trajectory(log, out: Path, series: dict, context: dict) -> Path:
    """trajectory_3d.png: 3D view, xy and xz projections with the path or obstacles."""
    tracks = _tracks(log, series, context)
    fig = plt.figure(figsize=(13, 4.2))
    ax3 = fig.add_subplot(1, 3, 1, projection="3d")
    ax_xy, ax_xz = fig.add_subplot(1, 3, 2), fig.add_subplot(1, 3, 3)
    wp = context.get("waypoints")
    if wp is not None:
        ax3.plot(*wp.T, "-", color="tab:orange", label="path")
        ax3.scatter(*wp.T, color="tab:blue", s=8)
        ax_xy.plot(wp[:, 0], wp[:, 1], "-o", color="tab:orange", ms=3, label="path")
        ax_xz.plot(wp[:, 0], wp[:, 2], "-o", color="tab:orange", ms=3)
    for ax, (a, b) in ((ax_xy, (0, 1)), (ax_xz, (0, 2))):
        _obstacle_boxes(ax, context.get("obstacles", ()), a, b)
    for name, xyz in tracks.items():
        colour = CAP_COLOURS.get(name, "tab:blue")
        ax3.plot(*xyz.T, color=colour, label=name)
        ax_xy.plot(xyz[:, 0], xyz[:, 1], color=colour, label=name)
        ax_xz.plot(xyz[:, 0], xyz[:, 2], color=colour)
        ax_xy.plot(*xyz[0, :2], "o", color="tab:red", ms=4)
    goal = context.get("goal")
    if goal is not None:
        ax_xy.plot(goal[0], goal[1], "*", color="tab:red", ms=10, label="goal")
        ax_xz.plot(goal[0], goal[2], "*", color="tab:red", ms=10)
    ax3.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
    ax_xy.set(xlabel="x [m]", ylabel="y [m]", title="xy-plane")
    ax_xz.set(xlabel="x [m]", ylabel="z [m]", title="xz-plane")
    for ax in (ax_xy, ax_xz):
        ax.set_aspect("equal", adjustable="datalim")
    ax_xy.legend(fontsize="small")
    return _save(fig, out / "trajectory_3d.png")


def _distances(log, out: Path, series: dict, context: dict) -> Path:
    """distances.png: each CAP's and the closest module's distance, with R_o."""
    fig, ax = plt.subplots(figsize=(10, 3.5))
    for name in CAP_COLOURS:
        if f"distance_{name}" in series:
            ax.plot(log.t, series[f"distance_{name}"], color=CAP_COLOURS[name], label=name)
    ax.plot(log.t, series["distance_whole_body"], color="0.4", lw=0.8, label="closest module")
    ax.axhline(context["radius"], color="k", linestyle=":", label="R_o")
    ax.axhline(0.0, color="tab:red", lw=0.8)
    ax.set(xlabel="t [s]", ylabel="distance [m]",
           title="distance to the closest obstacle surface")
    ax.legend(fontsize="small", ncol=5)
    return _save(fig, out / "distances.png")


def write_guided_plots(log, out: Path, series: dict, context: dict) -> list[Path]:
    """trajectory_3d.png plus path_deviation.png or distances.png; returns the paths."""
    paths = [_trajectory(log, out, series, context)]
    if "path_deviation" in series:
        fig, ax = plt.subplots(figsize=(10, 3.5))
        ax.plot(log.t, series["path_deviation"])
        ax.set(xlabel="t [s]", ylabel="deviation [m]",
               title="path deviation: shortest distance from the base to the path")
        paths.append(_save(fig, out / "path_deviation.png"))
    if "distance_whole_body" in series:
        paths.append(_distances(log, out, series, context))
    return paths
