"""``usm-qp report``: the model report of a robot (frames, masses, T(q) rank, agreement)."""

from __future__ import annotations

import argparse
from pathlib import Path

from usm_qp.cli.common import add_subcommand
from usm_qp.paths import DEFAULT_ROBOT

DESCRIPTION = """\
Loads a robot MJCF as usm-qp sees it (Pinocchio for kinematics, MuJoCo for simulation) \
and writes model_report.json and model.png: its frames and roles, module masses and \
lengths, the rank of the thruster matrix T(q) straight and bent, and how closely \
MuJoCo's Jacobians agree with Pinocchio's."""
EXAMPLES = """\
  usm-qp report                               # the Eely, into results/report/
  usm-qp report --robot robots/usm7.xml --out /tmp/usm7
"""


def add_parser(sub) -> None:
    """Register the subcommand."""
    report = add_subcommand(sub, "report", "model report of a robot: frames, masses, T(q) "
                            "rank, MuJoCo agreement", DESCRIPTION, EXAMPLES)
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
