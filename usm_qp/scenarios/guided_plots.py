"""Figures of guided runs: 3D trajectory and two projections with the path or the
obstacles, path deviation, distances with the R_o line (thesis figs. 5.2-5.13)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from usm_qp.scenarios.drawing import (  # noqa: E402
    draw_scene_2d,
    draw_scene_3d,
    equal_scale_2d,
    equal_scale_3d,
    scene_drawing,
    scene_points,
)

CAP_COLOURS = {"cap_e": "tab:blue", "cap_b": "tab:green", "cap_r": "tab:orange"}


def _save(fig, path: Path) -> Path:
    if not fig.get_layout_engine():
        fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _tracks(log, series, context) -> dict[str, np.ndarray]:
    if "obstacles" in context:
        return {k.removeprefix("position_"): v for k, v in series.items()
                if k.startswith("position_")}
    return {"base": log.q[:, :3]}


def trajectory_figure(log, series: dict, context: dict):
    """The 3D view (equal scales) and the xy and xz projections (equal aspect) of the
    tracks with the obstacles, their R_o regions, the path and the goal."""
    tracks, drawing = _tracks(log, series, context), scene_drawing(context)
    fig = plt.figure(figsize=(13, 7), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=(1, 1.25))
    ax3 = fig.add_subplot(grid[:, 0], projection="3d")
    ax_xy, ax_xz = fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    draw_scene_3d(ax3, drawing)
    draw_scene_2d(ax_xy, drawing, 0, 1)
    draw_scene_2d(ax_xz, drawing, 0, 2)
    for name, xyz in tracks.items():
        colour = CAP_COLOURS.get(name, "tab:blue")
        ax3.plot(*xyz.T, color=colour, label=name)
        for ax, b in ((ax_xy, 1), (ax_xz, 2)):
            ax.plot(xyz[:, 0], xyz[:, b], color=colour, label=name if b == 1 else None)
            ax.plot(xyz[0, 0], xyz[0, b], "o", color=colour, ms=4)
    everything = np.vstack([*tracks.values(), scene_points(drawing)])
    equal_scale_3d(ax3, everything)
    ax3.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", title="3D (equal scales)")
    ax_xy.set(xlabel="x [m]", ylabel="y [m]", title="xy-plane (top view)")
    ax_xz.set(xlabel="x [m]", ylabel="z [m]", title="xz-plane (side view)")
    for ax, b in ((ax_xy, 1), (ax_xz, 2)):
        equal_scale_2d(ax, everything, 0, b)
    fig.legend(*ax_xy.get_legend_handles_labels(), loc="outside lower center", ncol=8,
               fontsize="small", frameon=False)
    return fig


def _trajectory(log, out: Path, series: dict, context: dict) -> Path:
    """trajectory_3d.png: :func:`trajectory_figure`."""
    return _save(trajectory_figure(log, series, context), out / "trajectory_3d.png")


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
