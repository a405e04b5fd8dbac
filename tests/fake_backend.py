"""A deterministic fake robot for fast closed-loop tests, where physics is not the point.

:class:`KinematicBackend` implements the ``Backend`` protocol of
``shortcycle.simulation.backend`` (``dt``, ``reset``, ``step``, ``close``) as a perfectly
stiff robot that never slips:

* the measured joints are the commanded ones (positions and velocities);
* the base follows from the joints by forward kinematics (its own pinocchio model and
  data) with one sole, the *anchor*, fixed where it was put on the floor: so the base
  goes where the commanded legs carry it, which is where the pattern puts it if the
  controller's IK and interpolation are right. The anchor passes to the other foot when
  that foot is lower (the anchor is being lifted); the new anchor is laid flat on the
  floor (z = 0, no roll or pitch). ``reset`` puts the robot where it is told, on the
  floor or hung in the air;
* a sole within ``CONTACT_HEIGHT`` of the floor is loaded; the weight ``m g`` is shared by
  the loaded soles by where the chosen ZMP lies between them, and every loaded sole has
  its centre of pressure at the place ``zmp(t, sole_positions, loaded)`` chooses (default:
  the mean of the loaded sole centres). So the measured ZMP is that place whichever soles
  the sensor rule counts (it ignores a sole under 20 N), though a real sole could not
  press outside its plate;
* the gyro is the base's rotation over the step, the accelerometer the specific force of
  the base's second difference of position;
* optionally the IMU also reports a tipping of the whole robot, ``tilt(t)`` (a rotation
  vector, world frame [rad]) on top of the kinematic base orientation, with its rate in
  the gyro; nothing else sees it (the joints, soles and base position stay kinematic).

A push force is recorded (:attr:`pushes`) but moves nothing.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from shortcycle.footsteps.footstep import Side
from shortcycle.robot.model import RobotModel
from shortcycle.simulation.backend import JointCommand, Observation

#: A sole lower than this is on the floor and loaded [m]. The swing rises 0.1 mm in its
#: first few ms (cubic start), so lift-off and touch-down are seen within ~10 ms.
CONTACT_HEIGHT = 1e-4
#: The other sole must be this much lower than the anchor to take over [m]: above the
#: error of interpolating joint angles linearly between 10 ms samples (~1e-6 m), below
#: the swing's first millimetre.
HANDOVER = 2e-5
GRAVITY = 9.81

ZmpChoice = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


def mean_of_loaded(t: float, sole_positions: np.ndarray, loaded: np.ndarray) -> np.ndarray:
    """The default ZMP: the mean of the loaded sole centres."""
    return np.asarray(sole_positions[loaded, :2].mean(axis=0))


class KinematicBackend:
    """A robot that does what it is told (see the module doc).

    Args:
        robot: Pinocchio model of the robot (a fresh :class:`RobotModel` by default).
        dt: Control period [s].
        zmp: Where to put the measured ZMP, from the time [s], the sole positions (2, 3)
            and which soles are loaded (2,) bool.
        tilt: Tipping the IMU reports on top of the kinematics, rotation vector (3,) [rad]
            world frame, from the time [s]; None: none.
    """

    def __init__(
        self,
        robot: RobotModel | None = None,
        dt: float = 0.001,
        zmp: ZmpChoice | None = None,
        tilt: Callable[[float], np.ndarray] | None = None,
    ):
        self.robot = robot or RobotModel()
        self.data = self.robot.model.createData()
        self.dt = dt
        self.zmp = zmp or mean_of_loaded
        self.tilt = tilt
        self.steps = 0
        self.pushes = 0
        self.closed = False
        #: (time [s], side, pose on the floor) of each sole taking over the support: where it
        #: had landed (or stood at the start).
        self.handovers: list[tuple[float, Side, pin.SE3]] = []

    # -- the protocol --------------------------------------------------------------------

    def reset(self, base_position, base_quaternion_wxyz, joint_positions) -> Observation:
        w, x, y, z = (float(c) for c in base_quaternion_wxyz)
        base = pin.SE3(pin.Quaternion(w, x, y, z).normalized().toRotationMatrix(), np.array(base_position))
        self.joints = np.array(joint_positions, dtype=float)
        self.velocities = np.zeros_like(self.joints)
        relative = self._soles_in_base(self.joints)
        self.anchor = 0
        self.anchor_pose = base * relative[0]  # where it was put: on the floor, or hung in the air
        self.t = 0.0
        self.base = base
        self._positions = [self.base.translation.copy()] * 3
        self.omega = np.zeros(3)
        return self._observe(relative)

    def step(self, command: JointCommand, push_force=None) -> Observation:
        if not math.isfinite(float(command.positions.sum() + command.velocities.sum())):
            raise ValueError("non-finite joint command refused")
        if push_force is not None and np.any(push_force):
            self.pushes += 1
        previous = self.base
        self.joints = np.array(command.positions, dtype=float)
        self.velocities = np.array(command.velocities, dtype=float)
        relative = self._soles_in_base(self.joints)
        self.base = self.anchor_pose * relative[self.anchor].inverse()
        other = 1 - self.anchor
        if (self.base * relative[other]).translation[2] < -HANDOVER:  # the anchor is being lifted
            self.anchor = other
            self.anchor_pose = _flat(self.base * relative[other])
            self.base = self.anchor_pose * relative[other].inverse()
            self.handovers.append(
                (self.t + self.dt, Side.LEFT if other == 0 else Side.RIGHT, self.anchor_pose)
            )
        before = self._imu_rotation(previous.rotation, self.t)
        self._positions = [*self._positions[1:], self.base.translation.copy()]
        self.t = round((self.t + self.dt) / self.dt) * self.dt
        self.omega = pin.log3(before.T @ self._imu_rotation(self.base.rotation, self.t)) / self.dt
        self.steps += 1
        return self._observe(relative)

    def close(self) -> None:
        self.closed = True

    def sole_positions(self) -> np.ndarray:
        """Where the soles are now, from the fake's forward kinematics [m], (2, 3), left, right."""
        return np.array([(self.base * r).translation for r in self._soles_in_base(self.joints)])

    # -- measurements ------------------------------------------------------------------------

    def _imu_rotation(self, rotation: np.ndarray, t: float) -> np.ndarray:
        """The pelvis orientation the IMU reports at time ``t``: the kinematic one, tipped."""
        if self.tilt is None:
            return rotation
        return pin.exp3(np.asarray(self.tilt(t), dtype=float)) @ rotation

    def _soles_in_base(self, joints: np.ndarray) -> list[pin.SE3]:
        """Sole frames relative to the pelvis for these joint angles, (left, right)."""
        q = pin.neutral(self.robot.model)
        q[7:] = joints
        pin.framesForwardKinematics(self.robot.model, self.data, q)
        return [self.data.oMf[self.robot.sole_frame[side]].copy() for side in Side]

    def _observe(self, relative: list[pin.SE3]) -> Observation:
        frames = [self.base * r for r in relative]
        soles = np.array([f.translation for f in frames])
        loaded = soles[:, 2] < CONTACT_HEIGHT
        force, torque = np.zeros((2, 3)), np.zeros((2, 3))
        if loaded.any():
            weight = self.robot.mass * GRAVITY
            p = np.asarray(self.zmp(self.t, soles, loaded), dtype=float)
            if loaded.all():
                left, right = soles[0, :2], soles[1, :2]
                axis = left - right
                s = float(np.clip(np.dot(p - right, axis) / np.dot(axis, axis), 0.0, 1.0))
                shares = np.array([s, 1.0 - s])
            else:
                shares = loaded.astype(float)
            for j in np.flatnonzero(loaded):
                force[j] = (0.0, 0.0, shares[j] * weight)
                lever = np.array([p[0] - soles[j, 0], p[1] - soles[j, 1], -soles[j, 2]])
                torque[j] = np.cross(lever, force[j])  # pressing at p, about the sole frame origin
        x0, x1, x2 = self._positions
        acceleration = (x2 - 2.0 * x1 + x0) / self.dt**2
        R = self._imu_rotation(self.base.rotation, self.t)
        quaternion = pin.Quaternion(R)
        return Observation(
            t=self.t,
            base_position=self.base.translation.copy(),
            base_quaternion=np.array([quaternion.w, quaternion.x, quaternion.y, quaternion.z]),
            joint_positions=self.joints.copy(),
            joint_velocities=self.velocities.copy(),
            sole_force=force,
            sole_torque=torque,
            sole_position=soles,
            gyro=self.omega.copy(),
            accelerometer=R.T @ (acceleration + np.array([0.0, 0.0, GRAVITY])),
            sole_force_local=np.array([f.rotation.T @ force[i] for i, f in enumerate(frames)]),
            sole_torque_local=np.array([f.rotation.T @ torque[i] for i, f in enumerate(frames)]),
        )


def _flat(pose: pin.SE3) -> pin.SE3:
    """A sole pose laid on the floor: z = 0, its yaw kept, no roll or pitch."""
    yaw = math.atan2(pose.rotation[1, 0], pose.rotation[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return pin.SE3(rotation, np.array([pose.translation[0], pose.translation[1], 0.0]))
