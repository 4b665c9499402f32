"""The one place where MuJoCo's state conventions meet Pinocchio's (docs/robot.md).

MuJoCo's free joint stores the base quaternion as (w, x, y, z) and its linear velocity
in world coordinates; Pinocchio stores (x, y, z, w) and the body-frame twist, which is
the thesis' zeta = [v_b^b; w_b^b; qdot] (eq. 2.4). With R = R_b^I,

    qvel = S zeta,   S = blkdiag(R, I_3, I_n),

and by duality (power is invariant) a MuJoCo generalised force maps as tau = S^T qfrc.
Joint order is the same in both (depth-first tree order of the MJCF); ``check_joint_order``
proves it for a given pair of models.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from usm_qp.errors import ModelError


def _base_rotation(q: np.ndarray) -> np.ndarray:
    return pin.Quaternion(np.asarray(q[3:7], dtype=float)).normalized().toRotationMatrix()


def qpos_from_q(q: np.ndarray) -> np.ndarray:
    """MuJoCo qpos (quaternion w x y z) from a Pinocchio configuration (x y z w)."""
    q = np.asarray(q, dtype=float)
    qpos = q.copy()
    qpos[3] = q[6]
    qpos[4:7] = q[3:6]
    return qpos


def q_from_qpos(qpos: np.ndarray) -> np.ndarray:
    """Pinocchio configuration (quaternion x y z w) from MuJoCo qpos (w x y z)."""
    qpos = np.asarray(qpos, dtype=float)
    q = qpos.copy()
    q[3:6] = qpos[4:7]
    q[6] = qpos[3]
    return q


def velocity_map(q: np.ndarray) -> np.ndarray:
    """S(q) with qvel = S zeta: rotates the base linear velocity from body to world axes."""
    S = np.eye(len(q) - 1)
    S[:3, :3] = _base_rotation(q)
    return S


def qvel_from_zeta(q: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    """MuJoCo qvel (world-frame base linear velocity) from zeta (body-frame)."""
    qvel = np.array(zeta, dtype=float)
    qvel[:3] = _base_rotation(q) @ qvel[:3]
    return qvel


def zeta_from_qvel(q: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """zeta = [v_b^b; w_b^b; qdot] (thesis eq. 2.4) from MuJoCo qvel."""
    zeta = np.array(qvel, dtype=float)
    zeta[:3] = _base_rotation(q).T @ zeta[:3]
    return zeta


def tau_from_qfrc(q: np.ndarray, qfrc: np.ndarray) -> np.ndarray:
    """Generalised force in the zeta convention (base force in body axes) from MuJoCo's."""
    return zeta_from_qvel(q, qfrc)


def qfrc_from_tau(q: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """MuJoCo generalised force (base force in world axes) from the zeta convention."""
    return qvel_from_zeta(q, tau)


def jacobian_to_zeta(q: np.ndarray, jac_qvel: np.ndarray) -> np.ndarray:
    """Re-express a Jacobian with respect to qvel (MuJoCo's) as one with respect to zeta."""
    return np.asarray(jac_qvel) @ velocity_map(q)


def check_joint_order(mj_model, joint_names: list[str]) -> None:
    """Raise ModelError unless MuJoCo's hinge joints come in Pinocchio's order."""
    names = [mj_model.joint(i).name for i in range(mj_model.njnt)][1:]
    if names != list(joint_names):
        raise ModelError(f"MuJoCo joint order {names} differs from Pinocchio's {joint_names}")
