"""A model report: frames, masses, thruster-matrix rank and MuJoCo/Pinocchio agreement.

``usm-qp report --out DIR`` writes ``DIR/model_report.json`` and ``DIR/model.png``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from usm_qp.control.added_mass import RHO_WATER
from usm_qp.kinematics import Robot
from usm_qp.kinematics.mujoco_convert import check_joint_order, jacobian_to_zeta, qpos_from_q

BENT_JOINTS_DEG = (20.0, -15.0, 25.0, 10.0, -20.0, 15.0, -25.0, -10.0)  # repeated as needed


def bent_configuration(robot: Robot) -> np.ndarray:
    """A fixed bent configuration used by the report and the docs: BENT_JOINTS_DEG in
    joint order, repeated for robots with more joints, within each joint's limits."""
    q = robot.neutral()
    angles = np.radians(np.resize(BENT_JOINTS_DEG, robot.n_joints))
    q[7:] = np.clip(angles, robot.joint_lower, robot.joint_upper)
    return q


def chain_points(robot: Robot, state) -> np.ndarray:
    """The body's centre line, tail -> front: the rear tip, every joint, the front tip."""
    joints = [robot.model.getJointId(m.joint) for m in robot.modules if m.joint is not None]
    points = [state.position("rear")]
    points += [state.data.oMi[j].translation.copy() for j in joints]
    points.append(state.position("end_effector"))
    return np.array(points)


def mujoco_agreement(robot: Robot, n_configs: int = 20, seed: int = 0) -> dict[str, float]:
    """Largest placement and Jacobian differences between MuJoCo and Pinocchio."""
    import mujoco

    mj_model = mujoco.MjModel.from_xml_path(str(robot.path))
    check_joint_order(mj_model, robot.joint_names)
    data = mujoco.MjData(mj_model)
    jacp, jacr = np.zeros((3, mj_model.nv)), np.zeros((3, mj_model.nv))
    rng = np.random.default_rng(seed)
    worst_pos = worst_jac = 0.0
    for _ in range(n_configs):
        q = robot.random_configuration(rng)
        data.qpos[:] = qpos_from_q(q)
        mujoco.mj_forward(mj_model, data)
        state = robot.state(q)
        for name in robot.frame_names:
            sid = mj_model.site(name).id
            dp = np.abs(state.position(name) - data.site_xpos[sid]).max()
            worst_pos = max(worst_pos, float(dp))
            mujoco.mj_jacSite(mj_model, data, jacp, jacr, sid)
            J_mj = jacobian_to_zeta(q, np.vstack([jacp, jacr]))
            worst_jac = max(worst_jac, float(np.abs(state.jacobian(name, "world") - J_mj).max()))
    return {"configurations": n_configs, "max_position_error_m": worst_pos,
            "max_jacobian_error": worst_jac}


def model_report(robot: Robot) -> dict:
    """Everything a user checks first about a robot description, as plain data."""
    straight, bent = robot.neutral(), bent_configuration(robot)
    T_straight, T_bent = robot.thruster_matrix(straight), robot.thruster_matrix(bent)
    return {
        "robot": str(robot.path),
        "nq": robot.nq,
        "nv": robot.nv,
        "joints": robot.joint_names,
        "joint_limits_deg": [float(np.degrees(robot.joint_upper.min())),
                             float(np.degrees(robot.joint_upper.max()))],
        "frames": robot.frame_names,
        "roles": robot.roles,
        "modules": [{"name": m.name, "body": m.body, "joint": m.joint, "length_m": m.length,
                     "radius_m": m.radius, "mass_kg": m.mass, "volume_l": 1e3 * m.volume}
                    for m in robot.modules],
        "rear_modules": list(robot.rear_modules),
        "thrusters": [{"site": name, "lower_n": float(lo), "upper_n": float(hi)}
                      for name, lo, hi in zip(robot.thruster_names, *robot.thrust_limits,
                                              strict=True)],
        "total_mass_kg": robot.total_mass,
        "displaced_mass_kg": RHO_WATER * robot.total_volume,
        "total_length_m": robot.total_length,
        "thruster_matrix_rank": {
            "straight": int(np.linalg.matrix_rank(T_straight, tol=1e-9)),
            "bent": int(np.linalg.matrix_rank(T_bent, tol=1e-9)),
        },
        "thruster_matrix_sigma_min_bent": float(np.linalg.svd(T_bent, compute_uv=False)[-1]),
        "mujoco_agreement": mujoco_agreement(robot),
    }


def plot_model(robot: Robot, path: Path) -> None:
    """Top and side views of the straight and bent robot with thruster directions."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for col, (label, q) in enumerate((("straight", robot.neutral()),
                                      ("bent", bent_configuration(robot)))):
        state = robot.state(q)
        pts = chain_points(robot, state)
        for row, (a, b, name) in enumerate(((0, 1, "y [m]"), (0, 2, "z [m]"))):
            ax = axes[row, col]
            ax.plot(pts[:, a], pts[:, b], "-o", color="goldenrod", lw=6, ms=3)
            for t in robot.thruster_names:
                p, d = state.position(t), state.rotation(t)[:, 0] * 0.25
                ax.annotate("", xy=(p[a] + d[a], p[b] + d[b]), xytext=(p[a], p[b]),
                            arrowprops={"arrowstyle": "->", "color": "tab:blue"})
            ax.set_ylabel(name)
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_title(f"{label}: {'top' if row == 0 else 'side'} view")
        axes[1, col].set_xlabel("x [m]")
    fig.suptitle(f"{robot.path.name}: thruster axes in blue (command: usm-qp report)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_model_report(robot: Robot, out: Path) -> dict:
    """Write model_report.json and model.png into ``out``; returns the report."""
    report = model_report(robot)
    out.mkdir(parents=True, exist_ok=True)
    (out / "model_report.json").write_text(json.dumps(report, indent=2))
    plot_model(robot, out / "model.png")
    return report
