"""What the figures draw of a run's world: obstacle silhouettes, the R_o regions, the
path, the goal, on axes with equal scales (thesis figs. 5.2-5.13 show the same).

:func:`scene_drawing` turns a run's plot context (the obstacle geoms as Coal shapes, the
waypoints, the goal, R_o) into plain data (lists of numbers, so a bench row carries it
from a worker): each obstacle geom as points on its surface, in the world frame. A
projection of a convex geom is the convex hull of its projected surface points
(:func:`silhouette`); the region within R_o of it is that hull grown by a disc of
radius R_o (the Minkowski sum, also a hull), drawn dashed: where a velocity damper or a
CA task starts to act (thesis 4.2). matplotlib and scipy are imported by the drawing
functions only: a bench worker makes the plain data without them.
"""

from __future__ import annotations

import numpy as np

RING = 48  # points per circle of a round shape's outline
OBSTACLE_STYLE = {"facecolor": "0.6", "edgecolor": "0.35", "alpha": 0.75, "lw": 0.8}
REGION_STYLE = {"fill": False, "edgecolor": "0.35", "linestyle": "--", "lw": 0.9}
PATH_COLOUR, GOAL_COLOUR = "0.3", "tab:red"


def _ring(radius, z: float = 0.0, n: int = RING) -> np.ndarray:
    angle = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.full(n, z)])


def _sphere(n: int = 4 * RING) -> np.ndarray:
    """``n`` nearly uniform points on the unit sphere (a Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    polar, azimuth = np.arccos(1 - 2 * k / n), np.pi * (1 + 5 ** 0.5) * k
    return np.column_stack([np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth),
                            np.cos(polar)])


def local_surface_points(kind: str, shape) -> np.ndarray:
    """Points on the surface of a Coal shape, in its own frame (whose convex hull is the
    shape, up to the sampling)."""
    if kind == "sphere":
        return shape.radius * _sphere()
    if kind == "ellipsoid":
        return np.asarray(shape.radii) * _sphere()
    if kind == "capsule":
        ends = _sphere() * shape.radius
        return np.vstack([ends + [0, 0, shape.halfLength], ends - [0, 0, shape.halfLength]])
    if kind == "cylinder":
        return np.vstack([_ring(shape.radius, shape.halfLength),
                          _ring(shape.radius, -shape.halfLength)])
    if kind == "box":
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        return corners * np.asarray(shape.halfSide)
    return np.asarray(shape.points(), dtype=float).reshape(-1, 3)  # a mesh's convex hull


def scene_drawing(context: dict) -> dict:
    """A run's plot context as plain data: ``waypoints``, ``goal`` ([x, y, z] or None),
    ``radius`` (R_o or None) and ``obstacles`` (``name``, world-frame surface ``points``)."""
    obstacles = []
    for geom in context.get("obstacles", ()):
        R, p = geom.placement.rotation, geom.placement.translation
        points = local_surface_points(geom.kind, geom.shape) @ R.T + p
        obstacles.append({"name": geom.name, "points": np.round(points, 6).tolist()})
    waypoints, goal = context.get("waypoints"), context.get("goal")
    radius = context.get("radius")
    return {"waypoints": None if waypoints is None else np.asarray(waypoints).tolist(),
            "goal": None if goal is None else np.asarray(goal, dtype=float).tolist(),
            "radius": None if radius is None else float(radius), "obstacles": obstacles}


def silhouette(points, a: int, b: int, grow: float = 0.0) -> np.ndarray:
    """The outline (counter-clockwise polygon) of a convex body given by surface
    ``points``, projected on world axes (a, b), grown by ``grow`` [m] in every direction."""
    from scipy.spatial import ConvexHull, QhullError

    flat = np.asarray(points, dtype=float)[:, [a, b]]
    if grow > 0.0:
        disc = _ring(grow)[:, :2]
        flat = (flat[:, None, :] + disc[None, :, :]).reshape(-1, 2)
    try:
        return flat[ConvexHull(flat).vertices]
    except QhullError:  # flat in this projection (a plate seen edge-on): its extent
        lo, hi = flat.min(axis=0), flat.max(axis=0)
        return np.array([lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]])


def draw_scene_2d(ax, drawing: dict, a: int, b: int) -> None:
    """Obstacles (filled), their R_o regions (dashed), the path and the goal on world
    axes (a, b) of a 2D axes."""
    from matplotlib.patches import Polygon

    radius = drawing.get("radius")
    for k, obstacle in enumerate(drawing.get("obstacles", ())):
        ax.add_patch(Polygon(silhouette(obstacle["points"], a, b), closed=True,
                             label="obstacle" if k == 0 else None, **OBSTACLE_STYLE))
        if radius:
            ax.add_patch(Polygon(silhouette(obstacle["points"], a, b, grow=radius),
                                 closed=True, label="R_o" if k == 0 else None,
                                 **REGION_STYLE))
    if drawing.get("waypoints") is not None:
        wp = np.asarray(drawing["waypoints"])
        ax.plot(wp[:, a], wp[:, b], "--o", color=PATH_COLOUR, ms=2.5, lw=0.9, label="path",
                zorder=1)
    if drawing.get("goal") is not None:
        goal = drawing["goal"]
        ax.plot(goal[a], goal[b], "*", color=GOAL_COLOUR, ms=12, label="goal", zorder=5)


def draw_scene_3d(ax, drawing: dict) -> None:
    """Obstacles (translucent hulls), the path and the goal on a 3D axes."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    from scipy.spatial import ConvexHull, QhullError

    for obstacle in drawing.get("obstacles", ()):
        points = np.asarray(obstacle["points"])
        try:
            faces = points[ConvexHull(points).simplices]
        except QhullError:
            continue
        ax.add_collection3d(Poly3DCollection(faces, facecolor="0.6", edgecolor="none",
                                             alpha=0.35))
    if drawing.get("waypoints") is not None:
        ax.plot(*np.asarray(drawing["waypoints"]).T, "--", color=PATH_COLOUR, lw=0.9,
                label="path")
    if drawing.get("goal") is not None:
        ax.plot(*([c] for c in drawing["goal"]), "*", color=GOAL_COLOUR, ms=12, label="goal")


def scene_points(drawing: dict) -> np.ndarray:
    """Every point of the drawing (obstacle surfaces, waypoints, goal), for axis limits."""
    parts = [np.asarray(o["points"]) for o in drawing.get("obstacles", ())]
    if drawing.get("waypoints") is not None:
        parts.append(np.asarray(drawing["waypoints"]))
    if drawing.get("goal") is not None:
        parts.append(np.asarray([drawing["goal"]]))
    return np.vstack(parts) if parts else np.empty((0, 3))


def equal_scale_3d(ax, points, pad: float = 0.05, min_fraction: float = 0.08) -> None:
    """Limits around ``points`` and a box aspect proportional to them, so a metre is as
    long along x, y and z; an axis whose extent is below ``min_fraction`` of the largest
    gets wider limits (the same scale still), so a flat run is a flat, visible box."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = max(float((hi - lo).max()), 1e-3) * (1 + 2 * pad)
    extent = np.maximum((hi - lo) + 2 * pad * span / (1 + 2 * pad), min_fraction * span)
    centre = (lo + hi) / 2
    ax.set(xlim=(centre[0] - extent[0] / 2, centre[0] + extent[0] / 2),
           ylim=(centre[1] - extent[1] / 2, centre[1] + extent[1] / 2),
           zlim=(centre[2] - extent[2] / 2, centre[2] + extent[2] / 2))
    ax.set_box_aspect(extent)
    for name, share in zip("xyz", extent / extent.max(), strict=True):  # short axes: few ticks
        ax.locator_params(axis=name, nbins=max(2, int(round(6 * share))))


def equal_scale_2d(ax, points, a: int, b: int, pad: float = 0.06) -> None:
    """Limits tight around ``points`` on world axes (a, b), equal scales (the axes box
    takes the data's proportions)."""
    flat = np.asarray(points, dtype=float).reshape(-1, 3)[:, [a, b]]
    lo, hi = flat.min(axis=0), flat.max(axis=0)
    margin = pad * max(float((hi - lo).max()), 1e-3)
    ax.set(xlim=(lo[0] - margin, hi[0] + margin), ylim=(lo[1] - margin, hi[1] + margin))
    ax.set_aspect("equal", adjustable="box")
