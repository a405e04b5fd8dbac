"""The floor's inclination, estimated while walking, and the lean it asks for (beyond the
paper, which walks on a level floor).

The pattern is planned in the floor's frame (z along its normal). On an inclined floor
gravity has a component ``a_g`` along it, and the cart-table model along the floor
becomes ``c'' = ω² (c - p) + a_g``, with ``ω² = g_n / z_c`` (``g_n`` the component along
the normal): the robot walks as on a level floor if its CoM is kept ``z_c a_g / g_n``
up the slope from where the level pattern has it (:func:`lean`), and the ZMP then lands
where the pattern expects it. Without the lean a 0.05 rad slope puts the ZMP 4 cm
downhill of its reference, which the torso feedback and the foot placement adjustment
chase until the robot falls (the walk-tour fell 17 to 25 s in on ±0.05 rad of pitch
or ±0.03 rad of roll).

The floor's normal in the gravity frame is the loaded sole's normal (a loaded sole is flat
on the floor): the pelvis orientation estimated from the IMU
(:mod:`shortcycle.feedback.attitude`) composed with the sole's orientation from the
encoders, averaged with a time constant :data:`TAU` while the sole's centre of pressure is
inside it (:func:`flat_on_floor`) and the pelvis is not tipping (its roll and pitch rates
under :data:`STILL`), so that a push tipping the robot about a sole edge is not taken for
a slope. The tipping of :mod:`shortcycle.feedback.tilt` is then
measured relative to the floor (:func:`relative_to_floor`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from shortcycle.feedback.period import flat, floor_step
from shortcycle.feedback.zmp import LOADED

Array = NDArray[np.float64]

#: Time constant of the floor's estimate [s].
TAU = 1.0
#: The estimate follows the sole only while the pelvis' roll and pitch rates are under
#: this [rad/s] (walking: under 0.05; a push tips it at 0.2 to 1).
STILL = 0.1
#: A sole is taken as flat while its centre of pressure is within this fraction of its
#: half length and width.
INNER = 0.7
#: Largest inclination the estimate accepts [rad] (the perturbations' slopes stay within
#: 0.35; beyond this a reading is a foot not flat on the floor).
STEEPEST = 0.3


class Floor(NamedTuple):
    """The floor's unit normal in the gravity frame (z up), shape (3,)."""

    normal: Array

    @staticmethod
    def level() -> Floor:
        return Floor(np.array([0.0, 0.0, 1.0]))

    def rotation(self) -> Array:
        """The floor frame in the gravity frame: the rotation taking z to the normal, no yaw."""
        z = np.array([0.0, 0.0, 1.0])
        axis = np.cross(z, self.normal)
        s = float(np.linalg.norm(axis))
        if s < 1e-12:
            return np.eye(3)
        return np.asarray(pin.exp3(axis / s * math.atan2(s, float(self.normal[2]))))


def flat_on_floor(force: Array, torque: Array, half_size: tuple[float, float]) -> bool:
    """Whether a sole lies flat on the floor by its force/torque sensor (sole frame [N],
    [N m] about the sole frame origin, its centre): loaded, and its centre of pressure
    within :data:`INNER` of its half length and width (a sole tipping about an edge has
    it on the edge)."""
    return bool(
        flat(float(force[2]), float(torque[0]), float(torque[1]), half_size[0], half_size[1], LOADED, INNER)
    )


def follow(floor: Floor, sole_rotation: Array, pelvis_rate_xy: float, dt: float, tau: float = TAU) -> Floor:
    """The estimate one period later, from the loaded sole's orientation ``sole_rotation``
    (gravity frame, (3, 3)) and the pelvis' roll and pitch rate ``pelvis_rate_xy`` [rad/s]."""
    n = np.array(floor.normal, dtype=np.float64)
    nx, ny, nz = (float(v) for v in sole_rotation[:, 2])
    moved = floor_step(n, nx, ny, nz, pelvis_rate_xy, dt / tau, STILL, math.cos(STEEPEST))
    return Floor(n) if moved else floor


def lean(floor: Floor, com_height: float) -> Array:
    """The CoM's offset up the slope [m], (x, y) in the floor frame: ``-z_c a_g / g_n``,
    with ``a_g`` and ``g_n`` gravity's components along the floor and along its normal
    (applied every control period: it moves as smoothly as the estimate)."""
    n = floor.normal  # gravity's direction in the floor frame is (n_x, n_y, -n_z)
    return np.array([-com_height * n[0] / n[2], -com_height * n[1] / n[2]])


def relative_to_floor(floor: Floor, pelvis_rotation: Array) -> Array:
    """The pelvis orientation in the floor frame, (3, 3), from the one in the gravity frame."""
    return floor.rotation().T @ pelvis_rotation
