"""The bench's figures: one comparison per scenario (the base tracks over the scene:
obstacles, their R_o regions, the path, the goal) and one overview of the whole bench
(per scenario, a resolution/allocation x back-end grid of its headline metric, with the
controller's median tick in every cell).

A row carries what its figure draws: ``track`` (the thinned base trajectory) and
``scene`` (:func:`usm_qp.scenarios.drawing.scene_drawing` of the run's world), both
made where the run ran.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from usm_qp.scenarios.drawing import (  # noqa: E402
    draw_scene_2d,
    equal_scale_2d,
    scene_points,
)

# (metric, label, better): the first one a scenario's rows have is its headline
HEADLINES = (("path_deviation_integral", "path deviation integral [m s]", "lower"),
             ("min_distance", "closest CAP distance [m]", "higher"),
             ("position_error_max_m", "largest position error [m]", "lower"),
             ("depth_drift_m", "largest depth drift [m]", "lower"),
             ("final_surge_speed_mps", "final surge speed [m/s]", "higher"))
TIMING_HEADLINE = ("controller_us_median", "controller median tick [us]", "lower")
RESOLUTION_COLOURS = {"srmtp": "tab:blue", "hqp": "tab:orange", "weighted": "tab:green",
                      "-": "tab:purple"}
ALLOCATION_STYLES = {"qp": "-", "pinv": "--", "-": ":"}
EXAGGERATION_LIMIT = 16.0  # a side view flatter than x : z = 16 : 1 is drawn stretched
TINY_M = 0.2  # runs closer to their start than this are drawn in millimetres
GAP_SCALE = 0.25  # the overview's colour scale: best ... 25 % worse


def _ok(rows: list[dict], scenario: str) -> list[dict]:
    return [r for r in rows if r["scenario"] == scenario and r["status"] == "ok"]


def _row_metric(row: dict, key: str) -> float | None:
    value = row.get(key) if key == TIMING_HEADLINE[0] else row.get("metrics", {}).get(key)
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) \
        else None


def headline(rows: list[dict], scenario: str) -> tuple[str, str, str]:
    """(metric, label, "lower"/"higher" is better) of a scenario: the first of
    :data:`HEADLINES` its runs report, else the controller's median tick."""
    ok = _ok(rows, scenario)
    for entry in HEADLINES:
        if any(_row_metric(r, entry[0]) is not None for r in ok):
            return entry
    return TIMING_HEADLINE


def _none(part: str) -> str:
    return "none" if part == "-" else part


def overview_grid(rows: list[dict], scenario: str) -> dict:
    """The overview's cells of one scenario: ``rows`` (resolution / allocation labels),
    ``columns`` (back-ends), ``values`` (headline metric, NaN where no run or a failed
    one), ``timing`` (controller median [us]), ``failed`` (bool) and the headline."""
    mine = [r for r in rows if r["scenario"] == scenario]
    metric, label, better = headline(rows, scenario)
    row_keys = sorted({(r["resolution"], r["allocation"]) for r in mine})
    col_keys = sorted({r["backend"] for r in mine})
    values = np.full((len(row_keys), len(col_keys)), np.nan)
    timing, failed = values.copy(), np.zeros(values.shape, dtype=bool)
    for r in mine:
        i, j = row_keys.index((r["resolution"], r["allocation"])), col_keys.index(r["backend"])
        if r["status"] != "ok":
            failed[i, j] = True
            continue
        value = _row_metric(r, metric)
        values[i, j] = np.nan if value is None else value
        timing[i, j] = r["controller_us_median"]
    return {"rows": [f"{_none(res)} / {_none(alloc)}" for res, alloc in row_keys],
            "columns": col_keys,
            "values": values, "timing": timing, "failed": failed, "metric": metric,
            "label": label, "better": better}


def relative_gap(values: np.ndarray, better: str) -> np.ndarray:
    """How much worse than the panel's best each value is, as a fraction of the best
    (0 for the best; NaN where there is no value)."""
    finite = values[np.isfinite(values)]
    if not finite.size:
        return np.full(values.shape, np.nan)
    best = finite.min() if better == "lower" else finite.max()
    gap = (values - best) if better == "lower" else (best - values)
    return gap / max(abs(best), 1e-12)


def _cell_text(ax, i: int, j: int, value: float, timing: float, failed: bool,
               gap: float) -> None:
    """A cell's text: the value and the median tick, "failed", "n/a" (ran, no such
    metric) or nothing (no run)."""
    if failed:
        text, colour = "failed", "tab:red"
    elif math.isnan(value):
        text, colour = ("n/a" if np.isfinite(timing) else ""), "0.3"
    else:
        text = f"{value:.3g}\n{timing:.0f} us"
        colour = "white" if gap > 0.7 * GAP_SCALE else "black"
    ax.text(j, i, text, ha="center", va="center", fontsize=8, color=colour)


def _grid_panel(ax, grid: dict, scenario: str):
    """One scenario's grid: colour = how much worse than its best cell (0 to
    :data:`GAP_SCALE`, then saturated), text = the value and the median tick."""
    gap = relative_gap(grid["values"], grid["better"])
    cmap = plt.get_cmap("YlOrRd").with_extremes(bad="0.92")
    image = ax.imshow(np.ma.masked_invalid(gap), cmap=cmap, vmin=0.0, vmax=GAP_SCALE,
                      aspect="auto")
    for (i, j), value in np.ndenumerate(grid["values"]):
        _cell_text(ax, i, j, value, grid["timing"][i, j], grid["failed"][i, j], gap[i, j])
    ax.set_xticks(range(len(grid["columns"])), [_none(c) for c in grid["columns"]],
                  fontsize=8)
    ax.set_yticks(range(len(grid["rows"])), grid["rows"], fontsize=8)
    ax.set_title(f"{scenario}\n{grid['label']} ({grid['better']} is better)", fontsize=9)
    return image


def compact_grid(rows: list[dict]) -> dict:
    """The overview of a bench with one back-end per scenario: one row per scenario
    (its own headline), one column per resolution / allocation; the same fields as
    :func:`overview_grid` plus per-row ``labels`` and ``betters``."""
    grids = {s: overview_grid(rows, s) for s in dict.fromkeys(r["scenario"] for r in rows)}
    columns = list(dict.fromkeys(c for g in grids.values() for c in g["rows"]))
    shape = (len(grids), len(columns))
    values, timing = np.full(shape, np.nan), np.full(shape, np.nan)
    failed = np.zeros(shape, dtype=bool)
    for i, grid in enumerate(grids.values()):
        for k, label in enumerate(grid["rows"]):
            j = columns.index(label)
            values[i, j], timing[i, j] = grid["values"][k, 0], grid["timing"][k, 0]
            failed[i, j] = grid["failed"][k, 0]
    return {"rows": list(grids), "columns": columns, "values": values, "timing": timing,
            "failed": failed, "labels": [g["label"] for g in grids.values()],
            "betters": [g["better"] for g in grids.values()]}


def _compact_figure(rows: list[dict]):
    grid = compact_grid(rows)
    gap = np.vstack([relative_gap(grid["values"][i], better)
                     for i, better in enumerate(grid["betters"])])
    height = 1.2 + 0.42 * len(grid["rows"])
    fig, ax = plt.subplots(figsize=(3.2 + 1.5 * len(grid["columns"]), height),
                           layout="constrained")
    cmap = plt.get_cmap("YlOrRd").with_extremes(bad="0.92")
    image = ax.imshow(np.ma.masked_invalid(gap), cmap=cmap, vmin=0.0, vmax=GAP_SCALE,
                      aspect="auto")
    for (i, j), value in np.ndenumerate(grid["values"]):
        _cell_text(ax, i, j, value, grid["timing"][i, j], grid["failed"][i, j], gap[i, j])
    ax.set_xticks(range(len(grid["columns"])), grid["columns"], fontsize=8)
    ax.set_yticks(range(len(grid["rows"])),
                  [f"{s}: {label}, {better} is better" for s, label, better in
                   zip(grid["rows"], grid["labels"], grid["betters"], strict=True)], fontsize=8)
    bar = fig.colorbar(image, ax=ax, extend="max", format=lambda v, _: f"{100 * v:.0f} %")
    bar.set_label("worse than the scenario's best")
    fig.suptitle("bench overview: each scenario's headline metric per resolution / "
                 "allocation, the controller's median tick under it", fontsize=10)
    return fig


def overview_figure(rows: list[dict]):
    """The bench at a glance: one grid per scenario (:func:`overview_grid`), or, when
    each scenario ran on one back-end, one grid of every scenario (:func:`compact_grid`)."""
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    if all(len(overview_grid(rows, s)["columns"]) == 1 for s in scenarios):
        return _compact_figure(rows)
    ncols = min(3, len(scenarios))
    nrows = math.ceil(len(scenarios) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.6 * ncols, 0.5 + 2.9 * nrows),
                             layout="constrained", squeeze=False)
    image = None
    for ax, scenario in zip(axes.flat, scenarios, strict=False):
        image = _grid_panel(ax, overview_grid(rows, scenario), scenario)
    for ax in axes.flat[len(scenarios):]:
        ax.set_visible(False)
    bar = fig.colorbar(image, ax=axes, shrink=0.8, extend="max",
                       format=lambda v, _: f"{100 * v:.0f} %")
    bar.set_label("worse than the scenario's best")
    fig.suptitle("bench overview: headline metric per resolution / allocation (rows) and "
                 "QP back-end (columns; none: no QP); the controller's median tick under "
                 "each value", fontsize=10)
    return fig


def _chosen(rows: list[dict], scenario: str) -> dict[tuple[str, str], dict]:
    """One row per (resolution, allocation): its first back-end's (tracks of other
    back-ends coincide to the back-ends' tolerance, docs/solvers.md)."""
    chosen: dict[tuple[str, str], dict] = {}
    for r in _ok(rows, scenario):
        if "track" in r:
            chosen.setdefault((r["resolution"], r["allocation"]), r)
    return dict(sorted(chosen.items()))


def _label(resolution: str, allocation: str, backend: str) -> str:
    """``hqp (daqp), alloc qp``; a part the run did not use ("-") is left out."""
    head = ", ".join(p for p in (resolution if resolution != "-" else "",
                                 f"alloc {allocation}") if p)
    return head + (f" ({backend})" if backend != "-" else "")


def comparison_figure(rows: list[dict], scenario: str):
    """Top and side views of one scenario's base tracks, one per (resolution,
    allocation) (colour: resolution, line style: allocation), over the scene (obstacles,
    R_o regions, path, goal). Equal scales; a side view so flat that equal scales would
    draw a line is limited to the tracks' depths and stretched, and says by how much."""
    chosen = _chosen(rows, scenario)
    if not chosen:
        return None
    drawing = next(iter(chosen.values())).get("scene") or {}
    tracks, unit = _in_units({key: np.asarray(r["track"]) for key, r in chosen.items()},
                             drawing)
    everything = np.vstack([*tracks.values(), scene_points(drawing)])
    moving = np.vstack([*tracks.values(), *(np.reshape(drawing[k], (-1, 3)) for k in
                                            ("waypoints", "goal") if drawing.get(k))])
    x_span, y_span = np.ptp(everything[:, 0]), np.ptp(everything[:, 1])
    wide = x_span >= 2 * max(y_span, 1e-6)
    fig, (ax_xy, ax_xz) = plt.subplots(2 if wide else 1, 1 if wide else 2,
                                       figsize=(10, 8) if wide else (13, 6),
                                       layout="constrained")
    for ax, b in ((ax_xy, 1), (ax_xz, 2)):
        draw_scene_2d(ax, drawing, 0, b)
        for (resolution, allocation), track in tracks.items():
            ax.plot(track[:, 0], track[:, b], lw=1.4,
                    color=RESOLUTION_COLOURS.get(resolution, "tab:gray"),
                    linestyle=ALLOCATION_STYLES.get(allocation, "-."))
        ax.plot(*tracks[next(iter(tracks))][0, [0, b]], "o", color="k", ms=4)
    equal_scale_2d(ax_xy, everything, 0, 1)
    ax_xy.ticklabel_format(useOffset=False)
    where = ", relative to the start" if unit == "mm" else ""
    ax_xy.set(xlabel=f"x [{unit}]", ylabel=f"y [{unit}]",
              title=f"{scenario}: base track{where}, top view")
    _side_view_scale(ax_xz, everything, moving)
    ax_xz.set(xlabel=f"x [{unit}]", ylabel=f"z [{unit}]")
    handles = [Line2D([], [], color=RESOLUTION_COLOURS.get(res, "tab:gray"),
                      linestyle=ALLOCATION_STYLES.get(alloc, "-."),
                      label=_label(res, alloc, r["backend"])) for (res, alloc), r in chosen.items()]
    scene_handles, scene_labels = ax_xy.get_legend_handles_labels()
    fig.legend(handles + scene_handles, [h.get_label() for h in handles] + scene_labels,
               loc="outside lower center", ncol=4, fontsize="small", frameon=False)
    return fig


def _in_units(tracks: dict, drawing: dict) -> tuple[dict, str]:
    """The tracks in metres, or, for runs that stay within :data:`TINY_M` of their start
    in a scene with nothing else drawn (station keeping), in millimetres from the start."""
    points = np.vstack(list(tracks.values()))
    if len(scene_points(drawing)) or np.ptp(points, axis=0).max() >= TINY_M:
        return tracks, "m"
    origin = next(iter(tracks.values()))[0]
    return {key: (track - origin) * 1e3 for key, track in tracks.items()}, "mm"


def side_view_stretch(everything: np.ndarray, moving: np.ndarray) -> float:
    """1 (equal scales), or the z stretch for a side view whose ``moving`` points (the
    tracks, the path, the goal) are more than :data:`EXAGGERATION_LIMIT` times wider
    than deep: it draws their depths 4 times less tall than wide. Runs within 1 mm of
    one depth are drawn at equal scales (there is nothing to stretch)."""
    x_span = max(float(np.ptp(everything[:, 0])), 1e-3)
    depth = float(np.ptp(moving[:, 2]))
    if depth < 1e-3 or x_span / depth <= EXAGGERATION_LIMIT:
        return 1.0
    return x_span / depth / 4


def _side_view_scale(ax, everything: np.ndarray, moving: np.ndarray) -> None:
    stretch = side_view_stretch(everything, moving)
    ax.ticklabel_format(useOffset=False)
    if stretch == 1.0:
        equal_scale_2d(ax, everything, 0, 2)
        ax.set(title="side view")
        return
    lo, hi = moving[:, 2].min(), moving[:, 2].max()
    margin = 0.15 * (hi - lo)
    x_lo, x_hi = everything[:, 0].min(), everything[:, 0].max()
    x_margin = 0.06 * (x_hi - x_lo)
    ax.set(xlim=(x_lo - x_margin, x_hi + x_margin), ylim=(lo - margin, hi + margin))
    ax.set_aspect(stretch, adjustable="box")
    ax.set(title=f"side view, z stretched {stretch:.0f}x (scene cut to the runs' depths)")
