"""Figures: 3D views at equal scales, obstacle silhouettes and R_o regions where the scene
puts them (checked against MuJoCo's compiled scene), the bench's comparison over the
scene and its overview grid holding the rows' values."""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from usm_qp.bench.figures import (  # noqa: E402
    compact_grid,
    comparison_figure,
    overview_figure,
    overview_grid,
    relative_gap,
    side_view_stretch,
)
from usm_qp.bench.report import write_bench  # noqa: E402
from usm_qp.paths import SCENES_DIR, TASKS_DIR  # noqa: E402
from usm_qp.scenarios import load_scenario, run_scenario  # noqa: E402
from usm_qp.scenarios.drawing import draw_scene_2d, scene_drawing, silhouette  # noqa: E402
from usm_qp.scenarios.guided_metrics import plot_context  # noqa: E402
from usm_qp.scenarios.guided_plots import trajectory_figure  # noqa: E402


def _scale(ax) -> np.ndarray:
    """Data units per unit of box length along x, y, z of a 3D axes."""
    spans = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    return spans / np.asarray(ax.get_box_aspect())


@pytest.fixture(scope="module")
def ca_result():
    return run_scenario(load_scenario(TASKS_DIR / "ca_course.toml", sets=["duration_s=1.0"]))


@pytest.mark.filterwarnings("ignore::usm_qp.guidance.GuidanceWarning")  # spiral clamp
@pytest.mark.parametrize("name", ["ca_course", "pf_waypoints_cc_on", "pf_spiral_3d"])
def test_3d_views_have_equal_scales(name, ca_result):
    result = ca_result if name == "ca_course" else run_scenario(
        load_scenario(TASKS_DIR / f"{name}.toml", sets=["duration_s=0.5"]))
    fig = trajectory_figure(result.log, result.series, result.context)
    ax3 = next(ax for ax in fig.axes if ax.name == "3d")
    scale = _scale(ax3)
    np.testing.assert_allclose(scale, scale[0], rtol=1e-9)
    for ax in fig.axes:
        if ax.name != "3d" and ax.get_title():
            assert ax.get_aspect() == 1.0  # the 2D projections too
    plt.close(fig)


def _cylinder(scene_name: str, geom: str):
    model = mujoco.MjModel.from_xml_path(str(SCENES_DIR / scene_name))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    g = model.geom(geom).id
    return data.geom_xpos[g].copy(), model.geom_size[g].copy()


def _patches(ax) -> tuple[list[np.ndarray], list[np.ndarray]]:
    filled = [p.get_xy()[:-1] for p in ax.patches if isinstance(p, Polygon) and p.get_fill()]
    regions = [p.get_xy()[:-1] for p in ax.patches if isinstance(p, Polygon)
               and not p.get_fill()]
    return filled, regions


def test_obstacle_silhouettes_and_regions_are_where_the_scene_puts_them():
    scenario = load_scenario(TASKS_DIR / "ca_single_tb.toml")
    drawing = scene_drawing(plot_context(scenario, np.zeros(7 + 8)))
    centre, (radius, half_length) = _cylinder("single_cylinder.xml", "obstacle_cylinder_0")[0], \
        _cylinder("single_cylinder.xml", "obstacle_cylinder_0")[1][:2]
    r_o = scenario.avoidance.radius
    fig, (top, side) = plt.subplots(1, 2)
    draw_scene_2d(top, drawing, 0, 1)
    draw_scene_2d(side, drawing, 0, 2)
    (body,), (region,) = _patches(top)
    distance = np.linalg.norm(body - centre[:2], axis=1)
    np.testing.assert_allclose(distance, radius, atol=2e-6)  # a circle (points to 1 um)
    np.testing.assert_allclose(body.mean(axis=0), centre[:2], atol=1e-6)
    reach = np.linalg.norm(region - centre[:2], axis=1)
    assert reach.max() == pytest.approx(radius + r_o, abs=2e-6)
    assert reach.min() >= (radius + r_o) * np.cos(np.pi / 48) - 1e-9
    (body,), (region,) = _patches(side)  # an upright cylinder from the side: a rectangle
    np.testing.assert_allclose(body.min(axis=0), centre[[0, 2]] - [radius, half_length],
                               atol=1e-6)
    np.testing.assert_allclose(body.max(axis=0), centre[[0, 2]] + [radius, half_length],
                               atol=1e-6)
    np.testing.assert_allclose(region.max(axis=0) - body.max(axis=0), r_o, atol=2e-6)
    plt.close(fig)


def test_silhouette_of_a_rotated_box_is_its_projection():
    """A box rotated 30 deg about z, seen from above: its four rotated corners."""
    half = np.array([1.0, 0.5, 0.2])
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * half @ R.T
    outline = silhouette(corners + [3, 4, 5], 0, 1)
    expected = (np.array([[-1, -0.5], [1, -0.5], [1, 0.5], [-1, 0.5]]) @ R[:2, :2].T) + [3, 4]
    assert len(outline) == 4
    for point in expected:
        assert np.min(np.linalg.norm(outline - point, axis=1)) < 1e-12


def _row(scenario, resolution, allocation, backend, value, status="ok", track=None,
         scene=None, metric="min_distance", ctrl=500.0):
    row = {"scenario": scenario, "resolution": resolution, "allocation": allocation,
           "backend": backend, "status": status, "controller_us_median": ctrl}
    if status == "ok":
        row["metrics"] = {} if value is None else {metric: value}
        row["track"] = track if track is not None else [[0, 0, 0], [1, 0.1, -0.01]]
        row["scene"] = scene or {}
    return row


def test_overview_grid_holds_the_rows_values():
    rows = [_row("a", "hqp", "qp", "daqp", 0.9, ctrl=610.0), _row("a", "hqp", "qp", "osqp", 0.8),
            _row("a", "srmtp", "pinv", "-", 0.6), _row("a", "hqp", "pinv", "daqp", None),
            _row("a", "srmtp", "qp", "daqp", None, status="failed: boom"),
            _row("b", "-", "qp", "daqp", 2.0, metric="path_deviation_integral"),
            _row("b", "-", "pinv", "-", 3.0, metric="path_deviation_integral")]
    grid = overview_grid(rows, "a")
    assert grid["metric"] == "min_distance" and grid["better"] == "higher"
    assert grid["rows"] == ["hqp / pinv", "hqp / qp", "srmtp / pinv", "srmtp / qp"]
    assert grid["columns"] == ["-", "daqp", "osqp"]
    nan = np.nan
    np.testing.assert_array_equal(grid["values"], [[nan, nan, nan], [nan, 0.9, 0.8],
                                                   [0.6, nan, nan], [nan, nan, nan]])
    assert grid["failed"][3, 1] and grid["failed"].sum() == 1
    assert grid["timing"][1, 1] == 610.0
    np.testing.assert_allclose(relative_gap(grid["values"], "higher")[[1, 1, 2], [1, 2, 0]],
                               [0.0, (0.9 - 0.8) / 0.9, (0.9 - 0.6) / 0.9])
    assert overview_grid(rows, "b")["better"] == "lower"
    fig = overview_figure(rows)
    panel = fig.axes[0]
    shown = panel.images[0].get_array()
    np.testing.assert_allclose(shown.filled(np.nan), relative_gap(grid["values"], "higher"))
    texts = {(round(t.get_position()[1]), round(t.get_position()[0])): t.get_text()
             for t in panel.texts}
    assert texts[(1, 1)] == "0.9\n610 us" and texts[(2, 0)].startswith("0.6\n")
    assert texts[(3, 1)] == "failed" and texts[(1, 0)] == ""
    assert texts[(0, 1)] == "n/a"  # ran, but reported no headline metric
    plt.close(fig)


def test_comparison_draws_the_scene_and_stretches_only_flat_side_views():
    scenario = load_scenario(TASKS_DIR / "ca_single_tb.toml")
    scene = scene_drawing(plot_context(scenario, np.zeros(15)))
    flat = [[x, 0.5 * np.sin(x), -0.02 * np.sin(x)] for x in np.linspace(0, 10, 50)]
    rows = [_row("ca", "hqp", "qp", "daqp", 0.9, track=flat, scene=scene),
            _row("ca", "srmtp", "qp", "daqp", 0.7, track=flat, scene=scene)]
    fig = comparison_figure(rows, "ca")
    top, side = fig.axes[:2]
    assert len(_patches(top)[0]) == 1 and len(_patches(top)[1]) == 1  # obstacle, R_o
    assert top.get_aspect() == 1.0
    assert "stretched" in side.get_title()
    assert any(line.get_marker() == "*" for line in top.lines)  # the goal
    assert len([line for line in top.lines if len(line.get_xdata()) == 50]) == 2
    plt.close(fig)
    deep = np.array(flat) * [1, 1, 100]  # 4 m of depth over 10 m: equal scales
    assert side_view_stretch(deep, deep) == 1.0
    assert side_view_stretch(np.array(flat), np.array(flat)) == pytest.approx(10 / 0.04 / 4,
                                                                              rel=0.01)


def test_write_bench_writes_the_overview_and_keeps_figure_data_out_of_bench_json(tmp_path):
    scene = {"waypoints": [[0, 0, 0], [5, 0, 0]], "goal": None, "radius": None,
             "obstacles": []}
    rows = [_row("pf", "hqp", "qp", "daqp", 1.0, scene=scene, metric="path_deviation_integral"),
            _row("pf", "srmtp", "qp", "daqp", 1.2, scene=scene,
                 metric="path_deviation_integral")]
    for r in rows:  # what bench_markdown reads of a row
        r.update(thrust_integral=1.0, controller_us_p95=1.0, realtime_factor=1.0,
                 peak_rss_mb=1.0, controller_us_split=dict.fromkeys(
                     ("kinematics", "collision", "solve", "allocation"), 1.0))
    paths = write_bench(rows, tmp_path / "bench", "test")
    assert {p.name for p in paths} == {"bench.json", "bench.md", "overview.png",
                                      "comparison_pf.png"}
    data = json.loads((tmp_path / "bench" / "bench.json").read_text())
    assert all("track" not in r and "scene" not in r for r in data["rows"])


def test_a_bench_of_one_back_end_gets_one_grid_of_every_scenario():
    rows = [_row("a", "hqp", "qp", "daqp", 0.9), _row("a", "srmtp", "qp", "daqp", 0.6),
            _row("b", "hqp", "qp", "daqp", 2.0, metric="path_deviation_integral"),
            _row("b", "srmtp", "qp", "daqp", 3.0, metric="path_deviation_integral"),
            _row("c", "-", "qp", "daqp", 0.01, metric="position_error_max_m")]
    grid = compact_grid(rows)
    assert grid["rows"] == ["a", "b", "c"]
    assert grid["columns"] == ["hqp / qp", "srmtp / qp", "none / qp"]
    nan = np.nan
    np.testing.assert_array_equal(grid["values"], [[0.9, 0.6, nan], [2.0, 3.0, nan],
                                                   [nan, nan, 0.01]])
    assert grid["betters"] == ["higher", "lower", "lower"]
    fig = overview_figure(rows)
    (panel, _colorbar) = fig.axes
    shown = panel.images[0].get_array().filled(np.nan)
    np.testing.assert_allclose(shown[0], [0.0, (0.9 - 0.6) / 0.9, nan])  # per scenario
    np.testing.assert_allclose(shown[1], [0.0, (3.0 - 2.0) / 2.0, nan])
    plt.close(fig)
