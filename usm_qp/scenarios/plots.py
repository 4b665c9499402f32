"""PNG plots of a run: trajectory, base velocities vs references, thrust with saturation lines."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless; must precede pyplot
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from usm_qp.simulation.runner import RunLog  # noqa: E402

_VEL = ("u [m/s]", "v [m/s]", "w [m/s]", "p [rad/s]", "q [rad/s]", "r [rad/s]")


def write_plots(log: RunLog, out: Path, series: dict | None = None,
                context: dict | None = None) -> list[Path]:
    """Write trajectory.png, velocities.png and thrust.png into ``out`` (and, for guided
    runs, the path or obstacle views, path_deviation.png or distances.png)."""
    out = Path(out)
    series, context = series or {}, context or {}
    paths = []
    if "waypoints" in context or "obstacles" in context:
        from usm_qp.scenarios.guided_plots import write_guided_plots

        paths += write_guided_plots(log, out, series, context)
    fig, (ax_xy, ax_z) = plt.subplots(1, 2, figsize=(10, 4))
    ax_xy.plot(log.q[:, 0], log.q[:, 1])
    ax_xy.set(xlabel="x [m]", ylabel="y [m]", title="base trajectory (top view)")
    ax_xy.axis("equal")
    ax_z.plot(log.t, log.q[:, 2])
    ax_z.set(xlabel="t [s]", ylabel="z [m]", title="base height (z up)")
    paths.append(_save(fig, out / "trajectory.png"))

    fig, axes = plt.subplots(3, 2, figsize=(10, 7), sharex=True)
    for i, ax in enumerate(axes.T.flat):
        ax.plot(log.t, log.zeta[:, i], label="V")
        if np.isfinite(log.V_r[:, i]).any():
            ax.plot(log.t, log.V_r[:, i], "--", label="V_r")
        ax.set_ylabel(_VEL[i])
    axes[0, 0].legend()
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle("base velocity (body frame) and reference")
    paths.append(_save(fig, out / "velocities.png"))

    paths.append(_save(_thrust_figure(log), out / "thrust.png"))
    return paths


def _thrust_figure(log: RunLog):
    """Thrust per thruster with the limits: one dotted pair of lines per distinct
    (lower, upper) range, labelled with the thrusters that have it."""
    fig, ax = plt.subplots(figsize=(10, 4))
    for j in range(log.thrust.shape[1]):
        ax.plot(log.t, log.thrust[:, j], label=f"thruster {j + 1}")
    ranges: dict[tuple[float, float], list[int]] = {}
    for j, limits in enumerate(zip(log.thrust_lower, log.thrust_upper, strict=True)):
        ranges.setdefault((float(limits[0]), float(limits[1])), []).append(j + 1)
    for k, ((lower, upper), which) in enumerate(ranges.items()):
        style = {"color": ("k", "0.45", "0.7")[k % 3], "linestyle": (":", "-.", "--")[k // 3 % 3],
                 "linewidth": 1}
        ax.axhline(lower, **style, label=f"limits [{lower:g}, {upper:g}] N: "
                                         f"{', '.join(map(str, which))}")
        ax.axhline(upper, **style)
    ax.set(xlabel="t [s]", ylabel="thrust [N]", title="thrust per thruster and its limits")
    ax.legend(ncol=4, fontsize="small")
    return fig


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
