"""The page section that benchmarks/closed_loop.py writes: ratio table, tick vs parts, targets.

``write_section`` replaces only the text between BEGIN and END in docs/benchmarks.md
(appending the section the first time), so the other sections of the page stay.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path

import mujoco
import numba
import numpy as np

BEGIN = "<!-- benchmarks/closed_loop.py: begin -->"
END = "<!-- benchmarks/closed_loop.py: end -->"
TARGETS = {("station_keeping", "-"): 0.5, ("ca_course", "hqp"): 0.15}  # ratio >= target
PARTS_TARGET = 1.3  # CA tick / sum of its parts <= this


def _median(values) -> float:
    return float(np.median(values))


def table(cases) -> str:
    """One row per case: RTFs, their ratio, the controller and its split, the loop beside
    bare physics."""
    lines = ["| scenario (resolution) | simulated [s] | closed-loop RTF | bare physics RTF | "
             "ratio | controller median [us] | kinematics / collision / solve / allocation "
             "[us] | physics + loop per tick [us] | bare physics per tick [us] |",
             "|---|---:|---:|---:|---:|---:|---|---:|---:|"]
    for c in cases:
        split = np.median(np.array(c.split_us), axis=0)
        lines.append(f"| {c.label} | {c.simulated_s:.1f} | {_median(c.rtf):.1f} | "
                     f"{_median(c.bare_rtf):.0f} | {_median(c.ratios()):.3f} | "
                     f"{_median(c.controller_us):.0f} | "
                     f"{' / '.join(f'{v:.0f}' for v in split)} | {_median(c.loop_us):.0f} | "
                     f"{_median(c.bare_tick_us):.0f} |")
    return "\n".join(lines)


def parts_table(parts: dict[str, dict]) -> str:
    """CA tick against the sum of its parts (medians [us])."""
    lines = ["| scenario (HQP) | ticks | tick | kinematics | collision | rows | solve | "
             "allocation | sum of parts | tick / sum |", "|---|---:|" + "---:|" * 8]
    for name, p in parts.items():
        cells = " | ".join(f"{p[k]:.0f}" for k in ("tick", "kinematics", "collision", "rows",
                                                   "solve", "allocation", "sum"))
        lines.append(f"| {name} | {p['ticks']} | {cells} | {p['ratio']:.2f}x |")
    return "\n".join(lines)


def targets(cases, parts: dict[str, dict]) -> str:
    """The targets, read off this run."""
    lines = []
    by_key = {(c.name, c.resolution): c for c in cases}
    for key, goal in TARGETS.items():
        if key in by_key:
            ratio = _median(by_key[key].ratios())
            lines.append(f"- {key[0]} ({key[1]}): ratio {ratio:.3f} (target >= {goal}): "
                         f"{'met' if ratio >= goal else 'missed'}.")
    for name, p in parts.items():
        lines.append(f"- {name} (HQP) tick vs the sum of its parts: {p['ratio']:.2f}x "
                     f"(target <= {PARTS_TARGET}x): "
                     f"{'met' if p['ratio'] <= PARTS_TARGET else 'missed'}.")
    return "\n".join(lines)


def machine(args, elapsed: float) -> str:
    """Where and how the figures were measured."""
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} logical cores "
            f"(shared; load average at the end {load}), Python {platform.python_version()}, "
            f"numpy {np.__version__}, numba {numba.__version__}, MuJoCo {mujoco.__version__}; "
            f"{args.repeat} rounds, medians; closed-loop runs of at most {args.duration:g} s "
            f"simulated; {elapsed / 60:.1f} min in all.")


def page(cases, parts, args, elapsed: float) -> str:
    """The whole section, between the markers."""
    return "\n".join([
        BEGIN, "# Closed loop: the controller at the speed of its parts", "",
        "Measured by `benchmarks/closed_loop.py` on " + machine(args, elapsed), "",
        "**ratio** = closed-loop real-time factor / bare-physics real-time factor, both on "
        "the scenario's own MuJoCo model in the same round: bare physics is `mj_step` "
        "alone at the scenario's physics rate (500 Hz), the closed loop is "
        "`usm_qp.simulation.runner.run` (controller at 100 Hz, hydrodynamics, thrusters, "
        "servos, logging). 1.0 would mean that the controller and the loop cost nothing "
        "beside MuJoCo. The controller split is the median of each part of "
        "`ControlOutput.timing` (kinematics: state, T(q), M11(q); collision: the tick's "
        "World query; solve: targets, rows, resolution, dynamic controller; allocation); "
        "'physics + loop' is the mean wall time per tick outside those parts (MuJoCo, "
        "thruster lag, hydrodynamics, the runner's bookkeeping, building the controller's "
        "output), beside bare physics per tick (mj_step alone, right after the closed "
        "loop's own step, so on warm caches).", "",
        table(cases), "", "## The collision-avoidance tick against its parts", "",
        "Each part timed alone on the states of a closed-loop run "
        "(`benchmarks/closed_loop_parts.py`), the tick and its parts taking turns:", "",
        parts_table(parts), "", "## Targets, from this run", "", targets(cases, parts), "",
        "Regenerate with:", "", "    .venv/bin/python benchmarks/closed_loop.py", END])


def write_section(path: Path, section: str) -> None:
    """Replace the section between the markers (or append it)."""
    text = path.read_text() if path.exists() else ""
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        text = head + section + rest.split(END, 1)[1]
    else:
        text = text.rstrip("\n") + "\n\n" + section + "\n"
    path.write_text(text)
