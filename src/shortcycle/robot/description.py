"""Everything robot-specific, in one place.

Another humanoid with 6-DoF legs (a spherical hip, pitch-roll-yaw or
yaw-roll-pitch from the pelvis, a knee pitch, an ankle roll-pitch or pitch-roll
with intersecting axes: the leg IK reads which from the URDF) is added by
writing a :class:`RobotDescription`, not by editing the generator.
"""

from __future__ import annotations

import fnmatch
import importlib.metadata
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import MappingProxyType

import numpy as np

from shortcycle.exceptions import InputError
from shortcycle.footsteps.footstep import Side
from shortcycle.parameters import (
    MAX_IMPULSE,
    Parameters,
    robot_parameters,
)

#: The CoM heights a robot may ask a gain table for [m] (its size grows with the range: 1 mm
#: steps; a CoM higher than 3 m is no humanoid's).
COM_HEIGHT_LIMITS = (0.0, 3.0)

#: The largest ``knee_margin`` [rad] (excluded): a knee kept bent by 1.2 rad or more lowers the
#: pelvis of any walking posture.
MAX_KNEE_MARGIN = 1.2

#: ``knee_margin`` where a robot file does not say [rad] (the field's docstring).
DEFAULT_KNEE_MARGIN = 0.3


def first_match(patterns: tuple[str, ...] | list[str], name: str) -> int | None:
    """The index of the first shell pattern of ``patterns`` that matches ``name``, or None
    (the rule of ``[[servo]]`` and ``[[torque_limit]]``: first match wins)."""
    return next((i for i, pattern in enumerate(patterns) if fnmatch.fnmatchcase(name, pattern)), None)


@dataclass(frozen=True)
class RobotDescription:
    """Names, geometry and nominal posture of a humanoid.

    Attributes:
        name: Robot name.
        urdf: Callable returning the URDF path (imported lazily).
        base_frame: Frame of the floating base (the pelvis, "torso" of the paper).
        leg_joints: Per side, the six leg joints from hip to ankle, URDF names.
        ankle_frames: Per side, the frame at the ankle joint (roll/pitch axes crossing).
        sole_offset: Sole frame origin in the ankle frame [m]: the centre of the
            sole plate, on its bottom face. The ZMP reference sits here.
        sole_half_size: Half length (x) and half width (y) of the sole plate [m].
        hip_width: Lateral distance between the two hip joint centres [m]; the controller
            takes the hips from the URDF, and a robot file's value is checked against it
            (:func:`shortcycle.robot.robot_file.check_ready`, within 1 mm).
        pelvis_height: Pelvis height above the floor while walking [m].
        nominal_joints: Upper-body joint angles of the nominal posture [rad];
            joints not named are at zero.
        gait: Gait parameters of this robot (fields of :class:`GaitParameters`, e.g.
            ``com_height``, ``foot_spacing``), over the defaults.
        landing: Landing region and free-leg limits of this robot (fields of
            :class:`LandingParameters`: numbers, or (x, y, yaw) triples), over the defaults.
        servo: Position servos of the simulated robot: (pattern, kp [N m/rad],
            kv [N m s/rad]), the first whose shell-style pattern matches a joint's name.
        torque_limit: Torque limits [N m] over the URDF's ``effort``: (pattern, limit), the
            first whose pattern matches a joint's name; joints no pattern matches keep the
            URDF's effort (:attr:`torque_limits`).
        com_height_range: CoM heights the gain table must cover [m] (the preview gains are
            looked up by the CoM height of every cycle): (lowest, highest).
        push_impulse: The backward push of ``shortcycle experiment push`` [N s]: one the
            robot survives with the foot placement adjustment and not without
            (``experiment push-sweep`` finds the two thresholds).
        knee_margin: The least bend of the pattern's knees beyond the stretched leg [rad]:
            where a leg would stretch farther (a long stride under a pelvis left behind),
            the pattern's pelvis comes down instead, smoothly, until the knee keeps this
            bend (:func:`shortcycle.robot.leg_ik.fill_configurations`; a knee near the
            stretched leg turns fast for a small change of reach, which the multibody ZMP
            sees as spikes of decimetres; where even the lowered pelvis leaves a knee within
            half of it, the multibody ZMP is not trusted,
            :meth:`shortcycle.robot.whole_body.WholeBody.trusted_zmp`). In [0, 1.2); 0.3 by
            default.
        meshes: Where the URDF's ``package://NAME/...`` mesh files are: a callable giving
            the folder that stands for ``package://NAME``, a path, or None (no video meshes).
    """

    name: str
    urdf: object
    base_frame: str
    leg_joints: Mapping[Side, tuple[str, ...]]
    ankle_frames: Mapping[Side, str]
    sole_offset: tuple[float, float, float]
    sole_half_size: tuple[float, float]
    hip_width: float
    pelvis_height: float
    nominal_joints: Mapping[str, float] = field(default_factory=dict)
    gait: Mapping[str, float] = field(default_factory=dict)
    landing: Mapping[str, object] = field(default_factory=dict)
    servo: tuple[tuple[str, float, float], ...] = (("*", 500.0, 25.0),)
    torque_limit: tuple[tuple[str, float], ...] = ()
    com_height_range: tuple[float, float] = (0.001, 1.0)
    meshes: object = None
    push_impulse: float = 24.0
    knee_margin: float = DEFAULT_KNEE_MARGIN

    def __post_init__(self) -> None:
        for side in Side:
            joints = self.leg_joints.get(side, ())
            if len(joints) != 6 or len(set(joints)) != 6:
                raise InputError(f"robot.legs.{side.value}", f"must name 6 different joints, got {joints!r}")
            if not self.ankle_frames.get(side):
                raise InputError(f"robot.ankle_frames.{side.value}", "is missing")
        if set(self.leg_joints[Side.LEFT]) & set(self.leg_joints[Side.RIGHT]):
            raise InputError("robot.legs", "the two legs must not share a joint")
        if self.ankle_frames[Side.LEFT] == self.ankle_frames[Side.RIGHT]:
            raise InputError("robot.ankle_frames", "the two ankles must be different frames")
        legs = set(self.leg_joints[Side.LEFT]) | set(self.leg_joints[Side.RIGHT])
        for name in self.nominal_joints:
            if name in legs:
                raise InputError(f"robot.nominal_joints.{name}", "is a leg joint: the pattern sets the legs")
        _check_numbers("robot.sole.offset", self.sole_offset, 3, positive=False)
        _check_numbers("robot.sole.half_size", self.sole_half_size, 2, positive=True)
        _check_numbers("robot.hip_width", (self.hip_width,), 1, positive=True)
        _check_numbers("robot.pelvis_height", (self.pelvis_height,), 1, positive=True)
        _check_numbers("robot.push_impulse", (self.push_impulse,), 1, positive=True)
        if self.push_impulse > MAX_IMPULSE:  # as --impulse
            raise InputError(
                "robot.push_impulse", f"must be in (0, {MAX_IMPULSE:g}] N s, got {self.push_impulse:g}"
            )
        _check_numbers("robot.knee_margin", (self.knee_margin,), 1, positive=False)
        if not 0.0 <= self.knee_margin < MAX_KNEE_MARGIN:
            raise InputError(
                "robot.knee_margin", f"must be in [0, {MAX_KNEE_MARGIN:g}) rad, got {self.knee_margin:g}"
            )
        for name, angle in self.nominal_joints.items():
            _check_numbers(f"robot.nominal_joints.{name}", (angle,), 1, positive=False)
        _check_numbers("robot.com_height_range", self.com_height_range, 2, positive=True)
        low, high = self.com_height_range
        if high <= low or not COM_HEIGHT_LIMITS[0] < low < high <= COM_HEIGHT_LIMITS[1]:
            raise InputError(
                "robot.com_height_range",
                f"must be (lowest, highest) within ({COM_HEIGHT_LIMITS[0]:g}, {COM_HEIGHT_LIMITS[1]:g}] m, "
                f"got {self.com_height_range}",
            )
        for i, (_, limit) in enumerate(self.torque_limit):
            _check_numbers(f"robot.torque_limit[{i}].limit", (limit,), 1, positive=True)

    @property
    def urdf_path(self) -> str:
        """Path of the URDF file."""
        return self.urdf() if callable(self.urdf) else str(self.urdf)

    @cached_property
    def _urdf_joints(self) -> Mapping[str, tuple[float, float, float]]:
        """(lower [rad], upper [rad], effort [N m]) of every revolute joint of the URDF, by
        name, in model order (one reading of the URDF for both kinds of limit)."""
        import pinocchio as pin

        model = pin.buildModelFromUrdf(self.urdf_path)
        joints = {}
        for jid in range(1, model.njoints):
            i, v = model.idx_qs[jid], model.idx_vs[jid]
            joints[model.names[jid]] = (
                float(model.lowerPositionLimit[i]),
                float(model.upperPositionLimit[i]),
                float(model.effortLimit[v]),
            )
        return MappingProxyType(joints)

    @cached_property
    def joint_limits(self) -> Mapping[str, tuple[float, float]]:
        """(lower, upper) limits [rad] of every revolute joint, by URDF name, in model order."""
        return MappingProxyType({name: (lo, hi) for name, (lo, hi, _) in self._urdf_joints.items()})

    @cached_property
    def torque_limits(self) -> Mapping[str, float]:
        """Largest torque of each revolute joint [N m], by URDF name, in model order: the first
        :attr:`torque_limit` pattern that matches, else the URDF's ``effort``.

        Raises:
            InputError: A joint has neither (no effort, or zero, in the URDF).
        """
        limits = {}
        patterns = [pattern for pattern, _ in self.torque_limit]
        for name, (_, _, effort) in self._urdf_joints.items():
            entry = first_match(patterns, name)
            limit = None if entry is None else self.torque_limit[entry][1]
            if limit is None:
                limit = effort
                if not (math.isfinite(limit) and limit > 0.0):
                    raise InputError(
                        "robot.torque_limit",
                        f"the URDF gives the joint {name!r} no effort limit ({limit}); name one "
                        "with [[torque_limit]] match and limit [N m]",
                    )
            limits[name] = limit
        return MappingProxyType(limits)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """All joint names of the URDF, in model order."""
        return tuple(self.joint_limits)

    @property
    def upper_body_joints(self) -> tuple[str, ...]:
        """Joints that are not leg joints (waist, neck, arms, fingers)."""
        legs = set(self.leg_joints[Side.LEFT]) | set(self.leg_joints[Side.RIGHT])
        return tuple(name for name in self.joint_names if name not in legs)

    @property
    def upper_body_limits(self) -> Mapping[str, tuple[float, float]]:
        """Limits of the upper-body joints [rad]."""
        limits = self.joint_limits
        return MappingProxyType({name: limits[name] for name in self.upper_body_joints})

    def parameters(self, base: Parameters | None = None) -> Parameters:
        """``base`` (by default, the defaults) with this robot's gait and landing fields and
        the CoM height range of its gain table."""
        return robot_parameters(self.gait, base, self.landing, self.com_height_range)

    @property
    def meshes_root(self) -> str | None:
        """The folder of the visual meshes, or None.

        Raises:
            InputError: naming ``robot.meshes``, if the folder is missing.
        """
        if self.meshes is None:
            return None
        folder = self.meshes() if callable(self.meshes) else str(self.meshes)
        if not Path(folder).is_dir():
            raise InputError("robot.meshes", f"no folder {folder}")
        return folder

    def servo_gains(self, joint: str) -> tuple[float, float]:
        """(kp [N m/rad], kv [N m s/rad]) of the servo of ``joint``."""
        entry = first_match([pattern for pattern, _, _ in self.servo], joint)
        if entry is None:
            raise InputError("robot.servo", f"no entry matches the joint {joint!r}")
        return self.servo[entry][1], self.servo[entry][2]

    def nominal_upper_body(self) -> np.ndarray:
        """Nominal angles of :attr:`upper_body_joints` [rad]."""
        return np.array([self.nominal_joints.get(name, 0.0) for name in self.upper_body_joints])


def _check_numbers(name: str, values: tuple[float, ...], count: int, positive: bool) -> None:
    """``count`` finite numbers (positive if ``positive``) [m or rad]; InputError naming ``name``."""
    shown = repr(values[0]) if count == 1 and len(values) == 1 else repr(list(values))
    if len(values) != count:
        raise InputError(name, f"must be {count} numbers, got {shown}")
    for value in values:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise InputError(
                name, f"must be {'a finite number' if count == 1 else 'finite numbers'}, got {shown}"
            )
        if positive and value <= 0.0:
            raise InputError(name, f"must be positive, got {shown}")


@dataclass(frozen=True)
class InstalledFile:
    """A file inside an installed Python distribution (found when asked for).

    Attributes:
        distribution: The distribution's name on PyPI.
        file: The file's path among the distribution's installed files.
        install: What to run when it is missing.
        field: The robot file's field that names it, for the error.
    """

    distribution: str
    file: str
    install: str = ""
    field: str = "robot.urdf"

    def __call__(self) -> str:
        try:
            path = importlib.metadata.distribution(self.distribution).locate_file(self.file)
        except importlib.metadata.PackageNotFoundError:
            hint = f": {self.install}" if self.install else ""
            raise InputError(self.field, f"needs the package {self.distribution}{hint}") from None
        if not Path(str(path)).exists():
            raise InputError(self.field, f"{self.file} is not in the installed {self.distribution}")
        return str(path)
