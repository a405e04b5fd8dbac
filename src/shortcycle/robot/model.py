"""The robot in pinocchio: a free-flyer at the pelvis, sole frames, index maps.

Configuration vectors follow pinocchio: ``q = [base position (3, world), base
quaternion (x, y, z, w), joint angles in model order]``; velocities
``v = [base linear velocity (3, base frame), base angular velocity (3, base
frame), joint rates]``.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from shortcycle.exceptions import InputError
from shortcycle.footsteps.footstep import Side
from shortcycle.robot.description import RobotDescription
from shortcycle.robot.robot_file import JVRC1

Array = NDArray[np.float64]

#: Name of the sole frame added for each side.
SOLE_FRAMES = {Side.LEFT: "l_sole", Side.RIGHT: "r_sole"}


#: Axis of pinocchio's revolute joint models.
_AXES = {"JointModelRX": "X", "JointModelRY": "Y", "JointModelRZ": "Z"}
#: Hip axis orders from the pelvis the IK solves (JVRC-1: pitch-roll-yaw; TALOS: yaw-roll-pitch).
HIP_ORDERS = ("YXZ", "ZXY")
#: Ankle axis orders from the knee (JVRC-1: roll-pitch; TALOS: pitch-roll).
ANKLE_ORDERS = ("XY", "YX")


@dataclass(frozen=True)
class LegGeometry:
    """A leg's structure, as the analytic IK takes it.

    Attributes:
        hip: Hip centre in the pelvis frame [m], shape (3,).
        knee: Knee joint in the thigh frame [m] (x-z plane), shape (3,).
        ankle: Ankle centre in the shank frame [m] (x-z plane), shape (3,).
        hip_order: Index in :data:`HIP_ORDERS` of the hip's axes, pelvis first.
        ankle_order: Index in :data:`ANKLE_ORDERS` of the ankle's axes, knee first.
    """

    hip: Array
    knee: Array
    ankle: Array
    hip_order: int
    ankle_order: int


def _check_names(model: pin.Model, description: RobotDescription) -> None:
    """Refuse a description naming a joint or frame the URDF does not have."""
    for side in Side:
        for i, name in enumerate(description.leg_joints[side]):
            if not model.existJointName(name):
                raise InputError(f"robot.legs.{side.value}[{i}]", f"no joint {name!r} in the URDF")
        frame = description.ankle_frames[side]
        if not model.existFrame(frame):
            raise InputError(f"robot.ankle_frames.{side.value}", f"no frame {frame!r} in the URDF")
        _check_leg(model, description, side)
    base = description.base_frame
    if not model.existBodyName(base):
        raise InputError("robot.base_frame", f"no link {base!r} in the URDF")
    _check_base(description.urdf_path, base)
    for name, angle in description.nominal_joints.items():
        if not model.existJointName(name):
            raise InputError(f"robot.nominal_joints.{name}", "no such joint in the URDF")
        i = model.idx_qs[model.getJointId(name)]
        low, high = float(model.lowerPositionLimit[i]), float(model.upperPositionLimit[i])
        if not low <= angle <= high:
            limits = f"[{low:g}, {high:g}]"
            raise InputError(f"robot.nominal_joints.{name}", f"{angle:g} rad is outside its limits {limits}")


def _check_leg(model: pin.Model, description: RobotDescription, side: Side) -> None:
    """Refuse a leg whose joints are not one chain from the base, hip first, whose ankle frame
    hangs on another joint than its last, or whose hip is on the other side of the pelvis
    (y > 0 is the left, z up and x forward): the IK would solve the other leg, or none."""
    names = description.leg_joints[side]
    ids = [model.getJointId(name) for name in names]
    where = f"robot.legs.{side.value}"
    if model.parents[ids[0]] != 1:  # joint 1 is the free flyer of the base
        raise InputError(f"{where}[0]", f"{names[0]!r} must hang from the base link (the hip's first joint)")
    for i in range(1, len(ids)):
        if model.parents[ids[i]] != ids[i - 1]:
            raise InputError(
                f"{where}[{i}]", f"{names[i]!r} does not follow {names[i - 1]!r} in the URDF's chain"
            )
    y = float(model.jointPlacements[ids[0]].translation[1])
    if (y > 0.0) != (side is Side.LEFT):
        found = "left" if y > 0.0 else "right"
        raise InputError(
            where, f"these joints are the {found} leg's: their hip is at y = {y:.3f} m of the base"
        )
    frame = description.ankle_frames[side]
    if model.frames[model.getFrameId(frame)].parentJoint != ids[-1]:
        raise InputError(
            f"robot.ankle_frames.{side.value}", f"{frame!r} is not on the leg's last joint {names[-1]!r}"
        )


def _check_base(urdf: Path | str, base: str) -> None:
    """Refuse a base link that is neither the URDF's root link nor the one link fixed to it:
    the simulator's free joint goes there, with the root link (if not the base) removed; so
    that root link must be massless and its joint to the base without an offset (pinocchio's
    free flyer is on the root link: a mass or an offset there would be in the controller's
    model and not in the simulated robot; a mass of at most 0.1 % of the robot's is let
    pass, as the dummy root links of exported URDFs have)."""
    root = ET.parse(urdf).getroot()
    joints = []
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is not None and child is not None:
            joints.append((parent.get("link"), child.get("link"), joint.get("type"), joint))
    children = {child for _, child, _, _ in joints}
    links = {link.get("name"): link for link in root.findall("link")}
    roots = set(links) - children
    if base in roots:
        return
    into = [(up, kind, joint) for up, child, kind, joint in joints if child == base]
    if into and into[0][1] == "fixed" and into[0][0] in roots:
        top, _, fixed = into[0]
        if sum(1 for up, _, _, _ in joints if up == top) == 1:
            offset = _origin(fixed)
            if any(abs(v) > 1e-12 for v in offset):
                raise InputError(
                    "robot.base_frame",
                    f"the joint from the root link {top!r} to {base!r} has an offset {offset}, which "
                    "the simulator would drop: make the root link the base, or the joint's origin zero",
                )
            mass, total = _mass(links[top]), sum(_mass(link) for link in links.values())
            if mass > 1e-3 * total:  # a dummy's gram or so (exported URDFs have them): left out
                raise InputError(
                    "robot.base_frame",
                    f"the root link {top!r} above {base!r} has a mass of {mass:g} kg, which the "
                    "simulator would drop: make the root link the base",
                )
            return
    raise InputError("robot.base_frame", f"{base!r} must be the URDF's root link or the one link fixed to it")


def _origin(joint: ET.Element) -> tuple[float, ...]:
    """A URDF joint's origin, (x, y, z, roll, pitch, yaw) [m, rad]."""
    origin = joint.find("origin")
    if origin is None:
        return (0.0,) * 6
    xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()]
    rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
    return (*xyz, *rpy)


def _mass(link: ET.Element) -> float:
    """A URDF link's mass [kg] (0 without an inertial)."""
    mass = link.find("inertial/mass")
    return 0.0 if mass is None else float(mass.get("value", "0"))


@contextlib.contextmanager
def _native_stderr() -> Iterator[Callable[[], str]]:
    """Hold back what compiled code writes to the process's stderr (file descriptor 2) while
    in the block; yields a function giving it afterwards (where it cannot be held back, no
    temporary file or no descriptor 2, it goes to stderr as usual and the function gives "")."""
    import tempfile

    held = {"text": ""}
    try:
        capture = tempfile.TemporaryFile()
    except OSError:
        yield lambda: held["text"]
        return
    with capture:
        try:
            if sys.stderr is not None:
                sys.stderr.flush()
            saved = os.dup(2)
        except (OSError, ValueError):
            yield lambda: held["text"]
            return
        try:
            os.dup2(capture.fileno(), 2)
        except OSError:
            os.close(saved)
            yield lambda: held["text"]
            return
        try:
            yield lambda: held["text"]
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            capture.seek(0)
            held["text"] = capture.read().decode(errors="replace")


class RobotModel:
    """Pinocchio model and data of a robot description, with sole frames.

    Attributes:
        description: The robot description.
        model: Pinocchio model with a free-flyer root joint.
        data: Pinocchio data for it (the thread that built the model; others:
            :meth:`thread_data`).
        mass: Total mass [kg].
        leg_q: Per side, indices in q of the six leg joints (hip to ankle).
        upper_q: Indices in q of :attr:`RobotDescription.upper_body_joints`.
        sole_frame: Per side, pinocchio frame id of the sole frame.
    """

    def __init__(self, description: RobotDescription = JVRC1) -> None:
        self.description = description
        path = description.urdf_path
        with _native_stderr() as said:  # the URDF parser writes its complaint there itself
            try:
                model = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
            except ValueError as exc:  # pinocchio's word for a file it cannot read as a URDF
                failure: ValueError | None = exc
            else:
                failure = None
        if failure is not None:
            why = " ".join(said().split()) or str(failure)
            raise InputError("robot.urdf", f"{path} is not a URDF pinocchio reads: {why}")
        if said().strip():  # the parser's warnings on a file it read: passed on
            sys.stderr.write(said())
        _check_names(model, description)
        self.sole_frame: dict[Side, int] = {}
        for side, ankle in description.ankle_frames.items():
            ankle_id = model.getFrameId(ankle)
            parent = model.frames[ankle_id]
            placement = parent.placement * pin.SE3(np.eye(3), np.array(description.sole_offset))
            frame = pin.Frame(
                SOLE_FRAMES[side], parent.parentJoint, ankle_id, placement, pin.FrameType.OP_FRAME
            )
            self.sole_frame[side] = model.addFrame(frame)
        self.model = model
        self.data = model.createData()
        self._owner = threading.get_ident()
        self._datas: dict[int, pin.Data] = {}
        self.mass = float(sum(inertia.mass for inertia in model.inertias))
        self.leg_q = {side: self.q_indices(names) for side, names in description.leg_joints.items()}
        self.upper_q = self.q_indices(description.upper_body_joints)

    def thread_data(self) -> pin.Data:
        """Pinocchio data of the calling thread: :attr:`data` in the thread that built the
        model, one of its own in any other (a sequence of calls on one data, as the
        feed-forward's, must not be interleaved with another thread's: with the real-time
        thread worker, the loop may continue the plan while the worker prepares a playback)."""
        ident = threading.get_ident()
        if ident == self._owner:
            return self.data
        data = self._datas.get(ident)
        if data is None:
            data = self._datas.setdefault(ident, self.model.createData())
        return data

    @property
    def nq(self) -> int:
        """Size of the configuration vector."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Size of the velocity vector."""
        return int(self.model.nv)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the revolute joints in model order (q[7:] follows it)."""
        return tuple(self.model.names[2:])

    def q_indices(self, names: tuple[str, ...]) -> Array:
        """Indices in q of the named joints."""
        return np.array([self.model.idx_qs[self.model.getJointId(n)] for n in names], dtype=int)

    def leg_geometry(self, side: Side) -> LegGeometry:
        """The leg's structure and offsets, read from the URDF's joint axes.

        Raises:
            InputError: the leg is not a spherical hip (three intersecting axes, pitch-roll-yaw
                or yaw-roll-pitch from the pelvis) - knee pitch - ankle (two intersecting
                axes, roll-pitch or pitch-roll) chain with its joint frames aligned with the
                pelvis at q = 0, as the analytic IK solves; the message names what was found.
        """
        names = self.description.leg_joints[side]
        ids = [self.model.getJointId(n) for n in names]
        placements = [self.model.jointPlacements[i] for i in ids]
        axes = "".join(_AXES.get(self.model.joints[i].shortname(), "?") for i in ids)
        hip, knee, ankle = axes[:3], axes[3], axes[4:]
        if hip not in HIP_ORDERS or knee != "Y" or ankle not in ANKLE_ORDERS:
            raise InputError(
                f"robot.{side.value}_leg",
                f"joint axes {'-'.join(axes)} (x roll, y pitch, z yaw, ? not a revolute about x, y "
                "or z): the analytic IK needs a hip Y-X-Z or Z-X-Y, a knee Y, an ankle X-Y or Y-X",
            )
        for index in (1, 2, 5):
            if np.abs(placements[index].translation).max() > 1e-9:
                raise InputError(
                    f"robot.{names[index]}", "offset from the previous joint: axes do not intersect"
                )
        for p in placements:
            if np.abs(p.rotation - np.eye(3)).max() > 1e-9:
                raise InputError(
                    f"robot.{side.value}_leg",
                    "joint frames must be aligned with the pelvis at q = 0",
                )
        knee_offset = placements[3].translation.copy()
        ankle_offset = placements[4].translation.copy()
        if abs(knee_offset[1]) > 1e-9 or abs(ankle_offset[1]) > 1e-9:
            raise InputError(
                f"robot.{side.value}_leg", "knee and ankle offsets must lie in the sagittal plane"
            )
        return LegGeometry(
            placements[0].translation.copy(),
            knee_offset,
            ankle_offset,
            HIP_ORDERS.index(hip),
            ANKLE_ORDERS.index(ankle),
        )

    def neutral(self) -> Array:
        """Neutral configuration (pinocchio's)."""
        return np.asarray(pin.neutral(self.model))
