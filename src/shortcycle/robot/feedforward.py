"""Joint torques of the pattern for torque feed-forward: inverse dynamics with the
floor wrench shared by the feet in contact."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from shortcycle.footsteps.footstep import Side
from shortcycle.robot.model import RobotModel

Array = NDArray[np.float64]


def contact_torques(robot: RobotModel, q: Array, v: Array, a: Array, weights: dict[Side, float]) -> Array:
    """Joint torques [N m] (joints only, model order) that realise (q, v, a) with the feet of
    positive weight on the floor.

    RNEA gives the generalized forces with the whole external wrench on the base;
    the contact wrenches ``F`` must supply that base wrench, ``J_bᵀ F = τ_b``. With
    two feet, the solution of least weighted norm ``Σ |F_i|² / w_i`` shares it by the
    weights; the joints then need ``τ_j - J_jᵀ F``.
    """
    model, data = robot.model, robot.thread_data()
    tau = pin.rnea(model, data, q, v, a)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    blocks, scales = [], []
    for side, weight in weights.items():
        if weight <= 0.0:
            continue
        J = pin.getFrameJacobian(model, data, robot.sole_frame[side], pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        blocks.append(J)
        scales.append(weight)
    if not blocks:
        return np.asarray(tau[6:])
    J = np.vstack(blocks)  # (6 c, nv)
    W = np.repeat(np.array(scales), 6)  # weights per contact row
    Jb = J[:, :6].T  # (6, 6 c)
    # least weighted norm: F = W Jbᵀ... with A = Jb: F = W Aᵀ (A W Aᵀ)⁻¹ τ_b
    AW = Jb * W
    F = AW.T @ np.linalg.solve(AW @ Jb.T, tau[:6])
    return np.asarray(tau[6:] - J[:, 6:].T @ F)
