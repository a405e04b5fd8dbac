"""Where the soles are, as a robot knows it: one sole where the plan put it down, the other
placed from it by the leg kinematics of the joint encoders (the simulator's sole positions
are not read).

The reference sole is the one the plan loads, the sole nearer to the generated ZMP
(:func:`reference_sole`): in single support the support sole, in double support the one
the load is moving away from until the ZMP passes the middle. The other sole is where the
encoders put it relative to the reference (:class:`SoleKinematics`), both taken flat on
the floor (x, y, yaw): a landing that went elsewhere than planned, a sole that slid or a
step the servos did not quite make is measured so, and the ZMP between the two soles is
placed where the soles are.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from shortcycle.feedback.period import loaded_sole, place_soles
from shortcycle.footsteps.footstep import Side
from shortcycle.robot.model import RobotModel

Array = NDArray[np.float64]


class SoleKinematics:
    """The right sole's pose in the left sole's frame from the leg joints' angles.

    A reduced pinocchio model of the legs alone (every other joint locked: they do not
    move one sole relative to the other), so that the forward kinematics of every control
    period is a few microseconds.
    """

    def __init__(self, robot: RobotModel) -> None:
        full = robot.model
        legs = {int(i) for side in Side for i in robot.leg_q[side]}
        locked = [
            j
            for j in range(2, full.njoints)  # 0: the universe, 1: the free flyer
            if full.idx_qs[j] not in legs
        ]
        self._model = pin.buildReducedModel(full, locked, pin.neutral(full))
        self._data = self._model.createData()
        names = [robot.model.names[j] for j in range(2, full.njoints) if j not in locked]
        #: Positions in the robot's joint order (q[7:]) of the reduced model's joints.
        self._columns = np.array([robot.joint_names.index(n) for n in names])
        self._frames = tuple(self._model.getFrameId(full.frames[robot.sole_frame[s]].name) for s in Side)
        self._q = pin.neutral(self._model)

    def placements(self, joint_positions: Array) -> tuple[pin.SE3, pin.SE3]:
        """The left and right sole frames in the pelvis frame, from ``joint_positions``
        [rad] (the robot's joint order)."""
        left, right = self._soles(joint_positions)
        return left.copy(), right.copy()

    def homogeneous(self, joint_positions: Array, left: Array, right: Array) -> None:
        """:meth:`placements` as 4 x 4 homogeneous matrices, row by row, into ``left`` and
        ``right`` (16,)."""
        for out, sole in zip((left, right), self._soles(joint_positions), strict=True):
            out.reshape(4, 4)[:] = sole.homogeneous

    def _soles(self, joint_positions: Array) -> tuple[pin.SE3, pin.SE3]:
        """The forward kinematics of ``joint_positions``: the sole frames as pinocchio
        holds them (overwritten by the next call)."""
        q = self._q
        q[7:] = joint_positions[self._columns]
        pin.forwardKinematics(self._model, self._data, q)
        left, right = (pin.updateFramePlacement(self._model, self._data, frame) for frame in self._frames)
        return left, right

    def relative(self, joint_positions: Array) -> pin.SE3:
        """The right sole frame in the left sole frame, from ``joint_positions`` [rad]."""
        left, right = self.placements(joint_positions)
        return left.actInv(right)


def reference_sole(feet: Array, zmp: Array) -> int:
    """The sole the plan loads: 0 (left) or 1 (right), the nearer to the ZMP ``zmp`` [m]
    of the planned soles ``feet`` (x, y, yaw) [m, rad], shape (2, 3)."""
    return int(loaded_sole(np.asarray(feet, dtype=np.float64), np.asarray(zmp, dtype=np.float64)))


def soles_on_floor(planned: Array, right_in_left: pin.SE3, reference: int) -> Array:
    """Both soles (x, y, yaw) [m, rad], shape (2, 3): the ``reference`` sole (0 left, 1
    right) where the plan puts it (``planned``, shape (2, 3)), the other from it by
    ``right_in_left`` (:meth:`SoleKinematics.relative`), both flat on the floor."""
    T = right_in_left if reference == 0 else right_in_left.inverse()
    R, p = T.rotation, T.translation
    feet = np.empty((2, 3))
    place_soles(np.asarray(planned, dtype=np.float64), reference, R[0, 0], R[1, 0], p[0], p[1], feet)
    return feet
