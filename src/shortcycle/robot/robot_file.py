"""Robot files: a :class:`~shortcycle.robot.description.RobotDescription` read from TOML,
every field checked and named when wrong, and the built-in robots (``shortcycle/robots``)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path
from types import MappingProxyType
from typing import Any

from shortcycle.exceptions import InputError
from shortcycle.footsteps.footstep import Side
from shortcycle.parameters import GaitParameters, LandingParameters, check_fields
from shortcycle.robot.description import DEFAULT_KNEE_MARGIN, InstalledFile, RobotDescription
from shortcycle.tomlfile import read_toml

#: The robots that come with shortcycle, by name: their files in ``shortcycle/robots``.
BUILTIN_ROBOTS = ("jvrc1", "talos")
#: How far a file's ``hip_width`` may differ from the URDF's hip centres [m]: a value read
#: off a drawing to the millimetre.
HIP_WIDTH_TOLERANCE = 1e-3
_ROBOTS = Path(__file__).resolve().parent.parent / "robots"
_TOP_KEYS = {
    "name",
    "base_frame",
    "hip_width",
    "pelvis_height",
    "urdf",
    "legs",
    "ankle_frames",
    "sole",
    "nominal_joints",
    "gait",
    "servo",
    "meshes",
    "push_impulse",
    "knee_margin",
    "landing",
    "torque_limit",
    "com_height_range",
}


def check_ready(robot: RobotDescription) -> None:
    """Refuse now what a simulation of ``robot`` would find only when it starts: a URDF that
    is not installed, a joint no ``[[servo]]`` entry matches; a ``hip_width`` that is not
    the URDF's (a file written for another robot, or another URDF); and a ``[[servo]]`` or
    ``[[torque_limit]]`` entry that gives no joint its values, matching none or only joints an
    earlier entry matched (a typo or an order that would leave the joints it meant at other
    gains or limits without a word).

    Raises:
        InputError: Naming the field.
    """
    import fnmatch

    from shortcycle.robot.description import first_match
    from shortcycle.robot.model import RobotModel

    robot.urdf_path  # noqa: B018 -- raises if its package is missing
    model = RobotModel(robot)
    left, right = (model.leg_geometry(side).hip for side in Side)  # pelvis frame [m]
    width = abs(float(left[1] - right[1]))
    if abs(width - robot.hip_width) > HIP_WIDTH_TOLERANCE:
        raise InputError(
            "robot.hip_width", f"the URDF's hip centres are {width:.4f} m apart, not {robot.hip_width} m"
        )
    names = model.joint_names
    for name in names:
        robot.servo_gains(name)
    for table, patterns in (
        ("servo", [e[0] for e in robot.servo]),
        ("torque_limit", [e[0] for e in robot.torque_limit]),
    ):
        used = {first_match(patterns, name) for name in names}
        for i, pattern in enumerate(patterns):
            if i in used:
                continue
            if any(fnmatch.fnmatchcase(name, pattern) for name in names):  # first match wins
                problem = f"{pattern!r} gives no joint its values: the entries before it match them all"
            else:
                problem = f"{pattern!r} matches no joint of the URDF"
            raise InputError(f"robot.{table}[{i}].match", problem)


def check_meshes(robot: RobotDescription) -> None:
    """Refuse now, for a command that draws ``robot`` (a video, the viewer, ``robot check``),
    a ``meshes`` folder that is missing or lacks one of the URDF's visual meshes: the
    drawing would leave those parts out without a word.

    Raises:
        InputError: Naming ``robot.meshes`` (or ``robot.meshes.folder``).
    """
    from shortcycle.robot.meshes import missing_meshes

    folder = robot.meshes_root  # raises if it is missing
    if folder is None:
        return
    missing, named = missing_meshes(robot.urdf_path, folder)
    if missing:
        raise InputError(
            "robot.meshes",
            f"{len(missing)} of the URDF's {named} visual meshes are not under {folder} "
            f"(the first: {missing[0]})",
        )


def load_robot(spec: str | Path) -> RobotDescription:
    """The robot of a built-in name (:data:`BUILTIN_ROBOTS`) or of a TOML file.

    Raises:
        InputError: The file is missing, not TOML, or a field is missing or malformed
            (the message names it).
    """
    path = _ROBOTS / f"{spec}.toml" if str(spec) in BUILTIN_ROBOTS else Path(spec)
    if not path.is_file():
        names = ", ".join(BUILTIN_ROBOTS)
        raise InputError("robot", f"{spec!r} is neither a built-in robot ({names}) nor a file")
    return robot_from_data(read_toml(path, InputError, "robot file", "robot"), path.parent)


def robot_from_data(data: Mapping[str, Any], folder: Path) -> RobotDescription:
    """A :class:`RobotDescription` from the tables of a robot file (paths relative to
    ``folder``)."""
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise InputError(
            f"robot.{unknown[0]}", f"is not a robot field (known: {', '.join(sorted(_TOP_KEYS))})"
        )
    urdf = _table(data, "urdf", required=False)
    if isinstance(data.get("urdf"), str):
        if not data["urdf"].strip():
            raise InputError("robot.urdf", "must be a path, got an empty one")
        path = (folder / data["urdf"]).resolve()
        if not path.is_file():
            raise InputError("robot.urdf", f"no file {path}")
        location: object = str(path)
    elif urdf:
        _only_keys(urdf, "urdf", {"distribution", "file", "install"})
        install = urdf.get("install", "")
        if not isinstance(install, str):
            raise InputError("robot.urdf.install", f"must be a command, got {install!r}")
        location = InstalledFile(_text(urdf, "urdf.distribution"), _text(urdf, "urdf.file"), install)
    else:
        raise InputError("robot.urdf", "is missing: a path, or {distribution = ..., file = ...}")
    legs, ankles, sole = _table(data, "legs"), _table(data, "ankle_frames"), _table(data, "sole")
    _only_keys(legs, "legs", SIDES)
    _only_keys(ankles, "ankle_frames", SIDES)
    _only_keys(sole, "sole", SOLE_KEYS)
    leg_joints = {}
    for side in Side:
        joints = legs.get(side.value)
        if not isinstance(joints, list) or not all(isinstance(j, str) for j in joints):
            raise InputError(f"robot.legs.{side.value}", f"must be a list of joint names, got {joints!r}")
        leg_joints[side] = tuple(joints)
    nominal = _table(data, "nominal_joints", required=False)
    gait = _table(data, "gait", required=False)
    offset, half = _numbers(sole, "sole.offset", 3), _numbers(sole, "sole.half_size", 2)
    check_fields("gait", GaitParameters, gait)
    landing = _table(data, "landing", required=False)
    check_fields("landing", LandingParameters, landing)
    return RobotDescription(
        name=_text(data, "name"),
        urdf=location,
        base_frame=_text(data, "base_frame"),
        leg_joints=MappingProxyType(leg_joints),
        ankle_frames=MappingProxyType({side: _text(ankles, f"ankle_frames.{side.value}") for side in Side}),
        sole_offset=(offset[0], offset[1], offset[2]),
        sole_half_size=(half[0], half[1]),
        hip_width=_number(data, "hip_width"),
        pelvis_height=_number(data, "pelvis_height"),
        nominal_joints=MappingProxyType({str(k): _number(nominal, k, "nominal_joints.") for k in nominal}),
        gait=MappingProxyType({str(k): _number(gait, k, "gait.") for k in gait}),
        landing=MappingProxyType(
            {str(k): _landing_value(landing[k], f"robot.landing.{k}", k in _FLAGS) for k in landing}
        ),
        servo=_servo(data.get("servo")),
        torque_limit=_torque_limit(data.get("torque_limit")),
        com_height_range=_com_heights(data),
        meshes=_meshes(data.get("meshes"), folder, location),
        push_impulse=_number(data, "push_impulse") if "push_impulse" in data else 24.0,
        knee_margin=_number(data, "knee_margin") if "knee_margin" in data else DEFAULT_KNEE_MARGIN,
    )


def _meshes(entry: object, folder: Path, urdf: object) -> object:
    """The ``meshes`` field: a folder relative to the file, or {distribution, folder} (the
    install hint of the URDF's, ``urdf``, if from the same distribution)."""
    if entry is None:
        return None
    if isinstance(entry, str):
        return str((folder / entry).resolve())
    if not isinstance(entry, dict) or set(entry) != {"distribution", "folder"}:
        raise InputError(
            "robot.meshes",
            f'must be a folder, meshes = "path" before the first table, or a [meshes] table of '
            f"distribution and folder, got {entry!r}",
        )
    distribution, file = _text(entry, "meshes.distribution"), _text(entry, "meshes.folder")
    install = urdf.install if isinstance(urdf, InstalledFile) and urdf.distribution == distribution else ""
    return InstalledFile(distribution, file, install, field="robot.meshes.folder")


#: The fields of ``[landing]`` that are true or false (``adjust``, ``quicken``).
_FLAGS = frozenset(f.name for f in fields(LandingParameters) if str(f.type) == "bool")


def _landing_value(value: object, name: str, flag: bool = False) -> object:
    """True or false for a ``flag``; otherwise a number, or a list of three numbers as a tuple
    (x, y, yaw)."""
    if flag:
        if not isinstance(value, bool):
            raise InputError(name, f"must be true or false, got {value!r}")
        return value
    if isinstance(value, list):
        if len(value) != 3:
            raise InputError(name, f"must be a number or three numbers (x, y, yaw), got {value!r}")
        return tuple(_as_number(v, f"{name}[{i}]") for i, v in enumerate(value))
    return _as_number(value, name)


def _servo(entries: object) -> tuple[tuple[str, float, float], ...]:
    """The ``[[servo]]`` tables: pattern, kp, kv each, kp and kv positive."""
    if not isinstance(entries, list) or not entries:
        raise InputError("robot.servo", "needs [[servo]] tables with match, kp and kv")
    servo = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict) or set(entry) != {"match", "kp", "kv"}:
            raise InputError(f"robot.servo[{i}]", f"must have match, kp and kv, got {entry!r}")
        gains = (_number(entry, "kp", f"servo[{i}]."), _number(entry, "kv", f"servo[{i}]."))
        if not all(math.isfinite(g) and g > 0.0 for g in gains):
            raise InputError(f"robot.servo[{i}]", f"kp and kv must be positive finite numbers, got {gains}")
        servo.append((_text(entry, f"servo[{i}].match"), *gains))
    return tuple(servo)


def _torque_limit(entries: object) -> tuple[tuple[str, float], ...]:
    """The optional ``[[torque_limit]]`` tables: pattern and limit [N m] each."""
    if entries is None:
        return ()
    if not isinstance(entries, list):
        raise InputError("robot.torque_limit", "must be [[torque_limit]] tables with match and limit")
    limits = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict) or set(entry) != {"match", "limit"}:
            raise InputError(f"robot.torque_limit[{i}]", f"must have match and limit, got {entry!r}")
        limit = _number(entry, "limit", f"torque_limit[{i}].")
        if not (math.isfinite(limit) and limit > 0.0):
            raise InputError(f"robot.torque_limit[{i}].limit", f"must be a positive torque, not {limit} N m")
        limits.append((_text(entry, f"torque_limit[{i}].match"), limit))
    return tuple(limits)


def _com_heights(data: Mapping[str, Any]) -> tuple[float, float]:
    """``com_height_range`` (low, high) [m] (checked by the description)."""
    if "com_height_range" not in data:
        return 0.001, 1.0
    low, high = _numbers(data, "com_height_range", 2)
    return low, high


#: Keys of the tables of a robot file that name one thing per side, and of ``[sole]``.
SIDES = {side.value for side in Side}
SOLE_KEYS = {"offset", "half_size"}


def _only_keys(table: Mapping[str, Any], name: str, keys: set[str]) -> None:
    """Refuse a key of ``table`` (``robot.<name>``) that is not one of ``keys``."""
    for key in table:
        if key not in keys:
            known = ", ".join(sorted(keys))
            raise InputError(f"robot.{name}.{key}", f"is not a field of [{name}] (known: {known})")


def _table(data: Mapping[str, Any], key: str, required: bool = True) -> Mapping[str, Any]:
    value = data.get(key)
    if value is None and not required:
        return {}
    if not isinstance(value, dict):
        if isinstance(value, str) and key == "urdf":
            return {}
        if value is None:
            raise InputError(f"robot.{key}", f"is missing: the robot file needs a [{key}] table")
        if key == "urdf":
            raise InputError("robot.urdf", f"must be a path or {{distribution, file}}, got {value!r}")
        raise InputError(f"robot.{key}", f"must be a table, got {value!r}")
    return value


def _text(data: Mapping[str, Any], key: str) -> str:
    value = data.get(key.rsplit(".", 1)[-1])
    if value is None:
        raise InputError(f"robot.{key}", "is missing (a name)")
    if not isinstance(value, str) or not value:
        raise InputError(f"robot.{key}", f"must be a name, got {value!r}")
    return value


def _number(data: Mapping[str, Any], key: str, prefix: str = "") -> float:
    return _as_number(data.get(key), f"robot.{prefix}{key}")


def _as_number(value: object, field_name: str) -> float:
    if value is None:
        raise InputError(field_name, "is missing (a number)")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(field_name, f"must be a number, got {value!r}")
    return float(value)


def _numbers(data: Mapping[str, Any], key: str, count: int) -> tuple[float, ...]:
    value = data.get(key.rsplit(".", 1)[-1])
    if not isinstance(value, list) or len(value) != count:
        raise InputError(f"robot.{key}", f"must be a list of {count} numbers, got {value!r}")
    return tuple(_as_number(v, f"robot.{key}[{i}]") for i, v in enumerate(value))


#: AIST's JVRC-1 (62.4 kg), from ``shortcycle/robots/jvrc1.toml``.
JVRC1 = load_robot("jvrc1")
