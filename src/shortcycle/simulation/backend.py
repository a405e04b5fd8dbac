"""The seam between the controller and the world (simulator or robot).

The controller only sees these types; it never imports MuJoCo, so a real
robot can stand in for the simulator by implementing :class:`Backend`.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


class Observation(NamedTuple):
    """What the robot measures, SI units, world frame unless stated (immutable; a named tuple,
    the lightest to make once per control period).

    Attributes:
        t: Time [s].
        base_position: Pelvis position [m], shape (3,).
        base_quaternion: Pelvis orientation, quaternion **w, x, y, z**, shape (4,).
        joint_positions: Joint angles in the robot model's order [rad], shape (n,).
        joint_velocities: Joint rates [rad/s], shape (n,).
        sole_force: Per side (left, right), ground reaction force on the sole, world
            frame [N], shape (2, 3).
        sole_torque: Per side, ground reaction torque about the sole frame origin,
            world frame [N m], shape (2, 3).
        sole_position: Per side, sole frame origin [m], shape (2, 3).
        gyro: Pelvis angular velocity in the pelvis frame [rad/s], shape (3,).
        accelerometer: Pelvis specific force in the pelvis frame [m/s²], shape (3,).
        sole_force_local: Per side, the ground reaction force on the sole in the sole's own
            frame [N], shape (2, 3): what a sole force/torque sensor measures.
        sole_torque_local: The same torque, about the sole frame origin [N m], shape (2, 3).

    The controller reads the joints, the sole sensors in their own frames, and the IMU
    (``gyro``, ``accelerometer``); ``t``, ``base_position``, ``base_quaternion`` and the
    world-frame ``sole_force``, ``sole_torque`` and ``sole_position`` are the simulator's
    truth, for the timing of pushes, the logs and telling a fall.
    """

    t: float
    base_position: Array
    base_quaternion: Array
    joint_positions: Array
    joint_velocities: Array
    sole_force: Array
    sole_torque: Array
    sole_position: Array
    gyro: Array
    accelerometer: Array
    sole_force_local: Array
    sole_torque_local: Array


class JointCommand(NamedTuple):
    """Targets for the joint servos, in the robot model's joint order (immutable, a named tuple).

    Attributes:
        positions: Target angles [rad], shape (n,).
        velocities: Target rates [rad/s], shape (n,) (velocity feed-forward).
        torques: Feed-forward joint torques [N m], shape (n,), or None.
    """

    positions: Array
    velocities: Array
    torques: Array | None = None


class Backend(Protocol):
    """A robot: simulated or real."""

    dt: float

    def reset(self, base_position: Array, base_quaternion_wxyz: Array, joint_positions: Array) -> Observation:
        """Put the robot in a configuration at rest and return what it measures."""
        ...

    def step(self, command: JointCommand, push_force: Array | None = None) -> Observation:
        """Apply the command for one period ``dt`` [s] (and an external force on the
        torso, world frame [N], for experiments) and return the new measurements."""
        ...

    def close(self) -> None:
        """Release the backend's resources."""
        ...
