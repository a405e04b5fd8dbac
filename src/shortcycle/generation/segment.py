"""Output of one generation cycle: an immutable 20 ms piece of the pattern."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from shortcycle.generation.values import Refrozen, assembled

Array = NDArray[np.float64]

#: ``ndarray.sum`` without its Python wrapper (the same summation).
_sum = np.add.reduce
#: The columns of a pinocchio configuration (x, y, z, quaternion x, y, z, w, joints) that
#: give a segment's base pose (x, y, z, quaternion w, x, y, z).
_BASE_POSE = np.array([0, 1, 2, 6, 3, 4, 5])


@dataclass(frozen=True, eq=False)
class CoMState(Refrozen):
    """Horizontal CoM state at the start of a cycle, for x and y.

    Attributes:
        q: [position m, velocity m/s, acceleration m/s²] per axis, shape (3, 2).
        u_prev: Jerk of the sample before [m/s³], shape (2,); fixes Δq(0) of eq. (6).
    """

    q: Array
    u_prev: Array

    @staticmethod
    def at_rest(x: float, y: float) -> CoMState:
        """CoM at (x, y) [m] with zero velocity, acceleration and jerk."""
        q = np.zeros((3, 2))
        q[0] = (x, y)
        return CoMState(q=q, u_prev=np.zeros(2))


@dataclass(frozen=True, eq=False)
class Segment(Refrozen):
    """The pattern of one cycle, sampled every T from ``t[0]`` (world frame, SI units).

    Attributes:
        t: Sample times [s], shape (n,).
        com: CoM position [m], shape (n, 3).
        com_velocity: CoM velocity [m/s], shape (n, 3).
        com_acceleration: CoM acceleration [m/s²], shape (n, 3).
        zmp_ref: Target ZMP on the floor [m], shape (n, 2).
        zmp_cart: ZMP of the cart-table model ``C q`` [m], shape (n, 2).
        feet: Sole poses (x, y, z, yaw) [m, rad], shape (n, 2, 4), left then right.
        feet_velocity: Their time derivatives, shape (n, 2, 4).
        phase: Support phase per sample: "LS", "RS", "DS" or "STAND".
        torso_rpy: Pelvis roll, pitch, yaw [rad], shape (n, 3).
        upper_joints: Upper-body joint references [rad], shape (n, n_upper).
        jerk: CoM jerk of the preview model [m/s³], shape (n, 2).
        base_pose: Commanded pelvis pose (x, y, z [m], quaternion w, x, y, z),
            world frame, shape (n, 7); None without a whole-body model.
        joints: Commanded joint angles in the robot model's order [rad], shape (n, n_joints).
        zmp_gen: Multibody ZMP of the corrected motion, Fig. 3 (i) [m], shape (n, 2).
        zmp_main: Multibody ZMP of the uncorrected main pass, Fig. 3 (f) [m], shape (n, 2).
        correction: Torso correction ΔQh of Fig. 3 (g) [m], shape (n, 2).
        landings: Per sample, the landing the upper layer commanded (x, y [m], yaw [rad]) for
            the next step of each foot (before the adjustment, the region and the limits),
            left then right, shape (n, 2, 3); the foot's pose where it has none.
    """

    t: Array
    com: Array
    com_velocity: Array
    com_acceleration: Array
    zmp_ref: Array
    zmp_cart: Array
    feet: Array
    feet_velocity: Array
    phase: tuple[str, ...]
    torso_rpy: Array
    upper_joints: Array
    jerk: Array
    base_pose: Array | None = None
    joints: Array | None = None
    zmp_gen: Array | None = None
    zmp_main: Array | None = None
    correction: Array | None = None
    landings: Array | None = None

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def is_finite(self) -> bool:
        """True if every number of the segment is finite (their sum is: a NaN or an infinity
        anywhere makes it so, and finite numbers this large are not a walking pattern). The
        arrays :func:`build_segment` makes are views of one buffer, summed at once."""
        arrays = [value for value in vars(self).values() if isinstance(value, np.ndarray)]
        buffer = arrays[0].base
        if (
            buffer is not None
            and all(a.base is buffer for a in arrays)
            and sum(a.size for a in arrays) == buffer.size
        ):
            return math.isfinite(float(_sum(buffer, axis=None)))
        return math.isfinite(sum(float(_sum(a, axis=None)) for a in arrays))


#: The fields of a segment, in their order.
_SEGMENT_FIELDS = tuple(f.name for f in fields(Segment))


def build_segment(
    t: Array,
    phase: tuple[str, ...],
    feet: Array,
    feet_velocity: Array,
    torso_rpy: Array,
    upper_joints: Array,
    com: Array,
    com_velocity: Array,
    com_acceleration: Array,
    zmp_ref: Array,
    zmp_cart: Array,
    jerk: Array,
    q: Array | None = None,
    zmp_gen: Array | None = None,
    zmp_main: Array | None = None,
    correction: Array | None = None,
    landings: Array | None = None,
) -> Segment:
    """The segment of the first ``n = len(t)`` samples of each argument (every array is
    copied); ``q`` are pinocchio configurations (quaternion x, y, z, w), turned into the
    segment's base pose (quaternion w first) and joint angles; ``landings`` (2, 3), the
    commanded landings of the cycle, are repeated on every sample (default: the feet's poses
    at the first sample)."""
    n = t.shape[0]
    parts: dict[str, Array] = {
        "t": t,
        "com": com[:n],
        "com_velocity": com_velocity[:n],
        "com_acceleration": com_acceleration[:n],
        "zmp_ref": zmp_ref[:n],
        "zmp_cart": zmp_cart[:n],
        "feet": feet[:n],
        "feet_velocity": feet_velocity[:n],
        "torso_rpy": torso_rpy[:n],
        "upper_joints": upper_joints[:n],
        "jerk": jerk[:n],
    }
    if q is not None:
        parts["base_pose"] = q[:n].take(_BASE_POSE, axis=1)
        parts["joints"] = q[:n, 7:]
    for name, value in (("zmp_gen", zmp_gen), ("zmp_main", zmp_main), ("correction", correction)):
        if value is not None:
            parts[name] = value[:n]
    at_sample = feet[:1, :, [0, 1, 3]] if landings is None else np.asarray(landings, dtype=float)[None]
    parts["landings"] = np.repeat(at_sample, n, axis=0)
    buffer = np.concatenate([value.ravel() for value in parts.values()]).astype(float, copy=False)
    buffer.setflags(write=False)  # and so its views
    views: dict[str, object] = dict.fromkeys(_SEGMENT_FIELDS)  # in their order, the optional None
    views["phase"] = phase
    at = 0
    for name, value in parts.items():
        views[name] = buffer[at : at + value.size].reshape(value.shape)
        at += value.size
    return assembled(Segment, **views)
