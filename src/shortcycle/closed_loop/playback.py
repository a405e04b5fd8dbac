"""Playback of one cycle's pattern at the control period: the 10 ms samples interpolated
to 1 ms, the legs solved again for the torso correction of eq. (13), and the
inverse-dynamics torque feed-forward."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from shortcycle.footsteps.footstep import Side
from shortcycle.generation.segment import Segment
from shortcycle.robot.feedforward import contact_torques
from shortcycle.robot.model import RobotModel
from shortcycle.robot.whole_body import WholeBody
from shortcycle.simulation.backend import JointCommand

Array = NDArray[np.float64]

#: Torso displacement used to linearise the leg IK in the correction [m].
IK_SLOPE_STEP = 1e-3


@dataclass(frozen=True)
class Playback:
    """One cycle's samples, ready to be played at the control period.

    The three samples are those of the current segment (0, 1) and the first of the next
    (2), in the current pattern's frame.

    Attributes:
        joints: Joint angles at the samples [rad], shape (3, n).
        slopes: Their change per metre of torso correction in x and y [rad/m], shape (3, n, 2).
        zmp: The generated ZMP at the samples, Fig. 3 (i), the feedback's reference [m], (3, 2).
        torques: Feed-forward joint torques at the samples [N m], shape (3, n), or None.
        last_configuration: The configuration of the last sample played this cycle
            (pinocchio order), the one before the next cycle's first.
    """

    joints: Array
    slopes: Array
    zmp: Array
    torques: Array | None
    last_configuration: Array

    def zmp_reference(self, k: int, w: float) -> Array:
        """The feedback's ZMP reference at ``w`` of the way from sample ``k`` to ``k + 1`` [m]."""
        return np.asarray((1.0 - w) * self.zmp[k] + w * self.zmp[k + 1])

    def command(
        self, k: int, w: float, correction: Array, last: JointCommand | None, dt: float
    ) -> JointCommand | None:
        """Joint targets at ``w`` of the way from sample ``k`` to ``k + 1``, with the torso moved
        by ``correction`` [m] (the legs follow linearly), velocities by difference with
        ``last`` over ``dt`` [s]; None if not finite (the caller keeps the last command)."""
        nominal = (1.0 - w) * self.joints[k] + w * self.joints[k + 1]
        slope = (1.0 - w) * self.slopes[k] + w * self.slopes[k + 1]
        positions = nominal + slope @ correction
        velocities = np.zeros_like(positions) if last is None else (positions - last.positions) / dt
        if not math.isfinite(float(positions.sum() + velocities.sum())):
            return None
        torques = None if self.torques is None else (1.0 - w) * self.torques[k] + w * self.torques[k + 1]
        return JointCommand(positions, velocities, torques)


def prepare_playback(
    body: WholeBody,
    model: RobotModel,
    current: Segment,
    nxt: Segment,
    absorbed: Array,
    previous_q: Array,
    dt: float,
    torque_feedforward: bool = True,
) -> Playback:
    """The playback of ``current``, joined to the first sample of ``nxt``.

    Args:
        body: Kinematics and dynamics of the robot.
        model: Its pinocchio model (for the feed-forward).
        current: The segment to play.
        nxt: The next segment; it absorbed ``absorbed`` [m] of the torso correction, so its
            torso is moved back and its legs solved again to bring it into this frame.
        previous_q: The configuration played before ``current``'s first sample.
        dt: Sampling period T of the pattern [s].
        torque_feedforward: Compute the feed-forward torques.
    """
    assert current.base_pose is not None and nxt.base_pose is not None
    assert current.joints is not None and current.zmp_gen is not None and nxt.zmp_gen is not None
    base_next = nxt.base_pose[:2, :3].copy()
    base_next[:, :2] -= absorbed
    q_next = body.configurations(base_next, nxt.torso_rpy[:2], nxt.feet[:2], nxt.upper_joints[:2]).q
    q_current = np.column_stack(
        [current.base_pose[:, :3], current.base_pose[:, 4:7], current.base_pose[:, 3:4], current.joints]
    )
    q = np.vstack([q_current, q_next])  # pinocchio configurations, 4 rows
    base = np.vstack([current.base_pose[:, :3], base_next[:1]])
    rpy = np.vstack([current.torso_rpy, nxt.torso_rpy[:1]])
    feet = np.concatenate([current.feet, nxt.feet[:1]])
    upper = np.vstack([current.upper_joints, nxt.upper_joints[:1]])
    zmp_ref = np.vstack([current.zmp_ref, nxt.zmp_ref[:1]])
    joints, slopes = _joint_samples(body, base, rpy, feet, upper)
    torques = None
    if torque_feedforward:
        qs = np.vstack([previous_q[None, :], q])  # 5 rows: one before, four
        v, a = body.finite_differences(qs, dt)
        torques = np.array(
            [
                contact_torques(model, qs[i + 1], v[i], a[i], contact_weights(feet[i], zmp_ref[i]))
                for i in range(3)
            ]
        )
    zmp = np.vstack([current.zmp_gen, nxt.zmp_gen[:1]])
    return Playback(joints, slopes, zmp, torques, q[1].copy())


def _joint_samples(
    body: WholeBody, base: Array, rpy: Array, feet: Array, upper: Array
) -> tuple[Array, Array]:
    """Joint angles at the three samples and their change per metre of torso correction in x
    and y (the leg IK at the torso moved by 1 mm), shape (3, n) and (3, n, 2).

    Between samples, and for the small corrections of eq. (13), the legs follow by linear
    interpolation of these: one IK batch per cycle instead of one per control period.
    """
    e = IK_SLOPE_STEP
    bases = np.vstack([base] * 3)
    bases[3:6, 0] += e
    bases[6:9, 1] += e
    q = body.configurations(
        bases, np.concatenate([rpy] * 3), np.concatenate([feet] * 3), np.concatenate([upper] * 3)
    ).q
    nominal = q[0:3, 7:]
    slopes = np.stack([(q[3:6, 7:] - nominal) / e, (q[6:9, 7:] - nominal) / e], axis=2)
    return nominal, slopes


def contact_weights(feet: Array, zmp: Array) -> dict[Side, float]:
    """Share of the floor wrench per foot at a sample (soles (2, 4), reference ZMP (2,) [m]):
    a foot in the air carries none; in double support the shares follow where the reference
    ZMP lies between the soles."""
    down = feet[:, 2] <= 1e-6
    if down.all():
        left, right = feet[0, :2], feet[1, :2]
        axis = left - right
        s = float(np.clip(np.dot(zmp - right, axis) / max(float(np.dot(axis, axis)), 1e-9), 0.05, 0.95))
        return {Side.LEFT: s, Side.RIGHT: 1.0 - s}
    return {Side.LEFT: 1.0 if down[0] else 0.0, Side.RIGHT: 1.0 if down[1] else 0.0}
