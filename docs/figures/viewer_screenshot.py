"""The screenshot of the live viewer in docs/viewer.md, taken on a virtual display.

    xvfb-run -a -s "-screen 0 960x720x24" .venv/bin/python docs/figures/viewer_screenshot.py \
        [--scenario ca_single_tb] [--at 20] [--out docs/figures/viewer.png]

Runs the scenario with the live viewer (:class:`usm_qp.reports.viewer.LiveViewer`, as
``usm-qp run NAME --viewer`` does), and at simulated time ``--at`` grabs the screen with
the ffmpeg that imageio-ffmpeg ships (``x11grab``), keeps the viewer's window (the top
left two thirds of the screen) and ends the run.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from PIL import Image

from usm_qp.reports.decorations import Decorations
from usm_qp.reports.viewer import LiveViewer, grab_screen
from usm_qp.scenarios import load_scenario
from usm_qp.scenarios.catalog import find_scenario
from usm_qp.scenarios.runner import load_robot, run_scenario
from usm_qp.simulation.scene_model import simulation_model

FIGURE = Path(__file__).resolve().parent / "viewer.png"


def main() -> None:
    """Run the scenario in the viewer and take the screenshot."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="ca_single_tb")
    parser.add_argument("--at", type=float, default=20.0, help="simulated time [s]")
    parser.add_argument("--out", type=Path, default=FIGURE)
    parser.add_argument("--azimuth", type=float, default=200.0)
    parser.add_argument("--elevation", type=float, default=-55.0)
    parser.add_argument("--distance", type=float, default=9.0)
    args = parser.parse_args()
    scenario = load_scenario(find_scenario(args.scenario),
                             sets=[f"duration_s={args.at + 1.0}"])
    robot = load_robot(scenario)
    model = simulation_model(scenario.robot_path, scenario.scene_path)
    viewer = LiveViewer(model, Decorations.for_scenario(scenario, robot), speed=10.0)
    viewer.handle.cam.azimuth, viewer.handle.cam.elevation = args.azimuth, args.elevation
    viewer.handle.cam.distance = args.distance

    def screenshot(tick) -> bool:
        """At ``--at``: draw this tick, grab the screen, end the run."""
        if tick.t < args.at:
            return False
        viewer.show(tick, texts=True)
        time.sleep(1.0)  # let the render thread draw this state
        grab_screen(args.out)
        return True

    try:
        run_scenario(scenario, robot, on_tick=[viewer, screenshot])
    finally:
        viewer.close()
    image = Image.open(args.out)
    w, h = image.size
    image.crop((0, 0, 2 * w // 3, 2 * h // 3)).save(args.out, optimize=True)
    print(f"wrote {args.out} ({scenario.name} at t = {args.at:g} s)")


if __name__ == "__main__":
    main()
