"""The ``shortcycle robot`` command, and the robot of ``--robot``."""

from __future__ import annotations

import argparse
import sys

from shortcycle.exceptions import InputError
from shortcycle.robot.description import RobotDescription
from shortcycle.robot.robot_file import BUILTIN_ROBOTS, JVRC1, check_meshes, check_ready, load_robot

#: Exit status of a robot that fails a check (as a run whose robot fell).
EXIT_CHECK_FAILED = 1


def robot_of(spec: str | None, meshes: bool = False, starts: bool = True) -> RobotDescription:
    """The robot of ``--robot`` (JVRC-1 by default), its URDF found before any long run, and
    its mesh folder if ``meshes`` (a video, the viewer, ``robot check``: only they draw it);
    with ``starts``, a robot file the generator cannot start from is refused too
    (:func:`check_starts`; the built-in robots start)."""
    robot = JVRC1 if spec is None else load_robot(spec)
    if spec is not None:
        check_ready(robot)  # its URDF's package, and every servo and torque-limit pattern
    else:
        robot.urdf_path  # noqa: B018 -- a missing package is said now, not after a computation
    if meshes:
        check_meshes(robot)  # and a missing mesh folder, or meshes missing from it
    if starts and spec is not None and str(spec) not in BUILTIN_ROBOTS:
        check_starts(robot)
    return robot


def check_starts(robot: RobotDescription, field: str = "--robot") -> None:
    """Refuse now a robot the generator cannot start from (standing with its CoM beyond its
    gain table), which its first cycle would find, after the output folder was prepared.

    Raises:
        InputError: naming ``field``.
    """
    from shortcycle.exceptions import GainTableRangeError
    from shortcycle.generation.generator import PatternGenerator

    try:
        PatternGenerator(robot=robot)
    except GainTableRangeError as exc:
        raise InputError(field, str(exc)) from None


def robot_command(args: argparse.Namespace) -> int:
    """``robot list`` and ``robot check NAME|FILE``."""
    if args.action == "check":
        return check_command(args.name)
    if args.name is not None:
        raise InputError("robot list", f"takes no robot, got {args.name!r}")
    for name in BUILTIN_ROBOTS:
        robot = load_robot(name)
        try:
            where = robot.urdf_path
        except InputError as exc:
            where = f"not installed ({exc.problem})"
        print(f"{name:8s} {robot.name:8s} {where}")
    return 0


def check_command(spec: str | None) -> int:
    """``robot check``: one line per check; exits 1 if one failed, naming it."""
    from shortcycle.robot.check import Check, check_robot

    if spec is None:
        raise InputError("robot check", "needs a robot: a built-in name (shortcycle robot list) or a file")
    robot = robot_of(spec, meshes=True, starts=False)  # checked ready there; starting is a check
    robot.parameters()  # a malformed field is refused before the first check line

    def report(check: Check) -> None:
        print(f"{'ok  ' if check.passed else 'FAIL'} {check.name}: {check.found}")

    failed = [c.name for c in check_robot(robot, report) if not c.passed]
    if failed:
        print(f"shortcycle: error: {robot.name} failed: {', '.join(failed)}", file=sys.stderr)
        return EXIT_CHECK_FAILED
    print(f"{robot.name}: every check passed")
    return 0
