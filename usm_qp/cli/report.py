"""``usm-qp report``: the model report of a robot (frames, masses, T(q) rank, agreement)."""

from __future__ import annotations

import argparse
from pathlib import Path

from usm_qp.paths import DEFAULT_ROBOT


def add_parser(sub) -> None:
    """Register the subcommand."""
    report = sub.add_parser("report", help="model report: frames, masses, T(q) rank, agreement")
    report.add_argument("--robot", default=str(DEFAULT_ROBOT), help="robot MJCF file")
    report.add_argument("--out", default="results/report", help="output folder")
    report.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write model_report.json and model.png; print the headline figures."""
    from usm_qp.kinematics import Robot
    from usm_qp.model_report import write_model_report

    robot = Robot.from_mjcf(args.robot)
    report = write_model_report(robot, Path(args.out))
    agree = report["mujoco_agreement"]
    print(f"{robot.path.name}: nq={report['nq']} nv={report['nv']} "
          f"mass={report['total_mass_kg']:.2f} kg length={report['total_length_m']:.2f} m "
          f"rank T straight/bent={report['thruster_matrix_rank']['straight']}/"
          f"{report['thruster_matrix_rank']['bent']} "
          f"MuJoCo-Pinocchio max |dJ|={agree['max_jacobian_error']:.1e}")
    print(f"wrote {args.out}/model_report.json and {args.out}/model.png")
    return 0
