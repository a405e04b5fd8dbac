"""Playback of one cycle's pattern at the control period: the 10 ms samples interpolated
to 1 ms, the legs solved again for the torso correction of eq. (13), and the
inverse-dynamics torque feed-forward.

Everything that does not depend on the sensors is prepared once per cycle
(:func:`prepare_playback`): the joint angles, their slopes, the feed-forward torques and the
ZMP reference at every control period. What is left for each period is the torso
correction of that period (:meth:`Playback.command`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from shortcycle.footsteps.footstep import Side
from shortcycle.generation.segment import Segment
from shortcycle.generation.values import Refrozen
from shortcycle.robot.feedforward import contact_torques
from shortcycle.robot.model import RobotModel
from shortcycle.robot.whole_body import WholeBody
from shortcycle.simulation.backend import JointCommand

Array = NDArray[np.float64]

#: Torso displacement used to linearise the leg IK in the correction [m].
IK_SLOPE_STEP = 1e-3


#: Time constant of the low-pass on the servos' velocity targets [s]: 2 ms, two control
#: periods. The targets are the commanded angles' rate, and those angles carry the torso
#: correction of eq. (13), which follows the measured ZMP every period; differentiated raw,
#: a measured ZMP that jumps between the feet from one period to the next is handed to the
#: servos' damping at once, and the loop can rock the robot between its feet at half the
#: control rate (walk-tour with masses x1.25: the soles' forces swapping 550 N every
#: millisecond for the last 6 s, 45 mm RMS of ZMP error; 8 mm with the filter). At 2 ms
#: that period-2 swing passes at a fifth, the pattern's own rates within 2 ms of lag
#: (the README's "The closed loop in MuJoCo" and "A world unlike the model").
VELOCITY_TIME_CONSTANT = 0.002


@njit(cache=True)
def _joint_targets(
    joints: Array,
    slopes: Array,
    correction: Array,
    before: Array,
    before_rates: Array,
    at_rest: bool,
    dt: float,
    smoothing: float,
    positions: Array,
    velocities: Array,
) -> bool:
    """One period's targets into ``positions`` (``joints`` with the legs moved by ``slopes``
    (n, 2) times the torso ``correction`` (2,) [m]) and ``velocities`` (the rate since the
    command ``before`` over ``dt`` [s], low-passed from ``before_rates``: a first-order
    filter of gain ``smoothing`` = dt / (tau + dt) per period; zero ``at_rest``); whether
    they are finite."""
    total = 0.0
    for k in range(joints.shape[0]):
        p = joints[k] + (slopes[k, 0] * correction[0] + slopes[k, 1] * correction[1])
        if at_rest:
            v = 0.0
        else:
            v = before_rates[k] + smoothing * ((p - before[k]) / dt - before_rates[k])
        positions[k], velocities[k] = p, v
        total += p + v
    return math.isfinite(total)


@dataclass(frozen=True, eq=False)
class Playback(Refrozen):
    """One cycle's pattern, ready to be played at the control period.

    Period ``i`` of the cycle lies ``w`` of the way from sample ``k`` to ``k + 1`` of the
    ``n + 1`` samples: those of the current segment (0 .. n - 1; two for the paper's 20 ms
    of 10 ms samples) and the first of the next (n), in the current pattern's frame
    (:func:`period_weights`); the arrays below hold the samples interpolated linearly to
    every period. They are read-only.

    Attributes:
        joints: Joint angles at the periods [rad], shape (periods, n).
        slopes: Their change per metre of torso correction in x and y [rad/m],
            shape (periods, n, 2).
        zmp: The generated ZMP, Fig. 3 (i), the feedback's reference [m], shape (periods, 2).
        feet: Planned sole poses (x, y, yaw) [m, rad], left and right, where the measured
            ZMP is placed, shape (periods, 2, 3).
        torques: Feed-forward joint torques [N m], shape (periods, n), or None.
        com_acceleration: The pattern's CoM acceleration [m/s²], world frame, shape
            (periods, 3): what the IMU's accelerometer feels beside gravity
            (:mod:`shortcycle.feedback.attitude`).
        last_configuration: The configuration of the last sample played this cycle
            (pinocchio order), the one before the next cycle's first.
    """

    joints: Array
    slopes: Array
    zmp: Array
    feet: Array
    torques: Array | None
    com_acceleration: Array
    last_configuration: Array

    def zmp_reference(self, i: int) -> Array:
        """The feedback's ZMP reference at period ``i`` of the cycle [m], shape (2,)."""
        return self.zmp[i]

    def command(self, i: int, correction: Array, last: JointCommand | None, dt: float) -> JointCommand | None:
        """Joint targets at period ``i`` of the cycle, with the torso moved by ``correction``
        [m] (the legs follow linearly), velocities the rate since ``last`` over ``dt`` [s]
        low-passed with :data:`VELOCITY_TIME_CONSTANT` from ``last``'s (zero without ``last``);
        None if not finite (the caller keeps the last command)."""
        n = self.joints.shape[1]
        positions, velocities = np.empty(n), np.empty(n)
        at_rest = last is None
        before, rates = (positions, velocities) if last is None else (last.positions, last.velocities)
        joints, slopes = self.joints[i], self.slopes[i]
        smoothing = dt / (VELOCITY_TIME_CONSTANT + dt)
        finite = _joint_targets(
            joints, slopes, correction, before, rates, at_rest, dt, smoothing, positions, velocities
        )
        if not finite:
            return None
        return JointCommand(positions, velocities, None if self.torques is None else self.torques[i])


@functools.cache
def period_weights(periods: int, steps_per_sample: int) -> tuple[NDArray[np.intp], Array]:
    """Where each control period of a cycle lies between the samples: period ``i`` is ``w[i]``
    of the way from sample ``k[i]`` to ``k[i] + 1``, with ``steps_per_sample`` periods per
    sampling period T. Shapes (periods,), read-only."""
    position = [i / steps_per_sample for i in range(periods)]
    k = np.array([int(s) for s in position], dtype=np.intp)
    w = np.array([s - j for s, j in zip(position, k.tolist(), strict=True)])
    k.setflags(write=False)
    w.setflags(write=False)
    return k, w


def prepare_playback(
    body: WholeBody,
    model: RobotModel,
    current: Segment,
    nxt: Segment,
    absorbed: Array,
    previous_q: Array,
    dt: float,
    steps_per_sample: int,
    periods: int,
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
        steps_per_sample: Control periods per sampling period.
        periods: Control periods of the cycle (those of the segment's samples).
        torque_feedforward: Compute the feed-forward torques.
    """
    assert current.base_pose is not None and nxt.base_pose is not None
    assert current.joints is not None and current.zmp_gen is not None and nxt.zmp_gen is not None
    m = len(current) + 1  # the samples played between: the segment's and the next one's first
    base_next = nxt.base_pose[:2, :3].copy()
    base_next[:, :2] -= absorbed
    base = np.vstack([current.base_pose[:, :3], base_next[:1]])
    rpy = np.vstack([current.torso_rpy, nxt.torso_rpy[:1]])
    feet = np.concatenate([current.feet, nxt.feet[:1]])
    upper = np.vstack([current.upper_joints, nxt.upper_joints[:1]])
    zmp_ref = np.vstack([current.zmp_ref, nxt.zmp_ref[:1]])
    following = (base_next[1:2], nxt.torso_rpy[1:2], nxt.feet[1:2], nxt.upper_joints[1:2])
    q_samples, slopes, q_following = _solve_samples(body, base, rpy, feet, upper, following)
    q_current = np.column_stack(
        [current.base_pose[:, :3], current.base_pose[:, 4:7], current.base_pose[:, 3:4], current.joints]
    )
    n = current.joints.shape[1]
    zmp = np.vstack([current.zmp_gen, nxt.zmp_gen[:1]])
    planned_feet = feet[:, :, [0, 1, 3]].copy()  # x, y, yaw
    planned_feet[:, :, 2] = np.unwrap(planned_feet[:, :, 2], axis=0)  # no jump of 2 pi between samples
    com_acceleration = np.vstack([current.com_acceleration, nxt.com_acceleration[:1]])
    columns = [q_samples[:, 7:], slopes.reshape(m, 2 * n), zmp, planned_feet.reshape(m, 6), com_acceleration]
    if torque_feedforward:
        # pinocchio configurations: the one before, the segment's, the next segment's two
        qs = np.vstack([previous_q[None, :], q_current, q_samples[m - 1 : m], q_following])
        v, a = body.finite_differences(qs, dt)
        columns.append(
            np.array(
                [
                    contact_torques(model, qs[i + 1], v[i], a[i], contact_weights(feet[i], zmp_ref[i]))
                    for i in range(m)
                ]
            )
        )
    # the samples side by side, interpolated in one go: (1 - w) x[k] + w x[k + 1] per period
    samples = np.hstack(columns)
    k, w = period_weights(periods, steps_per_sample)
    table = (1.0 - w[:, None]) * samples[k] + w[:, None] * samples[k + 1]
    return Playback(
        joints=table[:, :n],
        slopes=table[:, n : 3 * n].reshape(periods, n, 2),
        zmp=table[:, 3 * n : 3 * n + 2],
        feet=table[:, 3 * n + 2 : 3 * n + 8].reshape(periods, 2, 3),
        com_acceleration=table[:, 3 * n + 8 : 3 * n + 11],
        torques=table[:, 3 * n + 11 :] if torque_feedforward else None,
        last_configuration=q_current[-1].copy(),
    )


def _solve_samples(
    body: WholeBody,
    base: Array,
    rpy: Array,
    feet: Array,
    upper: Array,
    following: tuple[Array, Array, Array, Array],
) -> tuple[Array, Array, Array]:
    """The cycle's leg IK in one batch: the configurations at its m samples (rows of ``base``
    etc.), the change of their joint angles per metre of torso correction in x and y (the leg
    IK at the torso moved by 1 mm), and the configuration of the sample after them (for the
    feed-forward's finite differences), given as one-row (base, rpy, feet, upper). Shapes
    (m, nq), (m, n, 2), (1, nq).

    Between samples, and for the small corrections of eq. (13), the legs follow by linear
    interpolation of these: one IK batch per cycle instead of one per control period.
    """
    e, m = IK_SLOPE_STEP, base.shape[0]
    bases = np.vstack([base] * 3 + [following[0]])
    bases[m : 2 * m, 0] += e
    bases[2 * m : 3 * m, 1] += e
    q = body.configurations(
        bases,
        np.concatenate([rpy] * 3 + [following[1]]),
        np.concatenate([feet] * 3 + [following[2]]),
        np.concatenate([upper] * 3 + [following[3]]),
    ).q
    nominal = q[0:m, 7:]
    slopes = np.stack([(q[m : 2 * m, 7:] - nominal) / e, (q[2 * m : 3 * m, 7:] - nominal) / e], axis=2)
    return q[0:m], slopes, q[3 * m : 3 * m + 1]


def contact_weights(feet: Array, zmp: Array) -> dict[Side, float]:
    """Share of the floor wrench per foot at a sample (soles (2, 4), reference ZMP (2,) [m]):
    a foot in the air carries none; in double support the shares follow where the reference
    ZMP lies between the soles."""
    left_down, right_down = bool(feet[0, 2] <= 1e-6), bool(feet[1, 2] <= 1e-6)
    if left_down and right_down:
        left, right = feet[0, :2], feet[1, :2]
        axis = left - right
        s = float(np.dot(zmp - right, axis) / max(float(np.dot(axis, axis)), 1e-9))
        s = min(max(s, 0.05), 0.95)
        return {Side.LEFT: s, Side.RIGHT: 1.0 - s}
    return {Side.LEFT: 1.0 if left_down else 0.0, Side.RIGHT: 1.0 if right_down else 0.0}


def warm_up() -> None:
    """Call :meth:`Playback.command`'s kernel once with the loop's types (read-only rows, a
    writable correction): see :func:`shortcycle.feedback.period.warm_up`."""
    joints, slopes = np.zeros((1, 1)), np.zeros((1, 1, 2))
    for a in (joints, slopes):
        a.setflags(write=False)
    out = np.zeros(1)
    for at_rest in (True, False):
        _joint_targets(joints[0], slopes[0], np.zeros(2), out, out, at_rest, 0.001, 0.5, out, np.zeros(1))
