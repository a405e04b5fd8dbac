"""The ``shortcycle robot`` command, and the robot of ``--robot``."""

from __future__ import annotations

import argparse
import sys

from shortcycle.exceptions import InputError
from shortcycle.robot.description import RobotDescription
from shortcycle.robot.robot_file import BUILTIN_ROBOTS, JVRC1, check_meshes, check_ready, load_robot

#: Exit status of a robot that fails a check (as a run whose robot fell).
EXIT_CHECK_FAILED = 1


def robot_of(spec: str | None, meshes: bool = False) -> RobotDescription:
    """The robot of ``--robot`` (JVRC-1 by default), its URDF found before any long run, and
    its mesh folder if ``meshes`` (a video, the viewer, ``robot check``: only they draw it)."""
    robot = JVRC1 if spec is None else load_robot(spec)
    if spec is not None:
        check_ready(robot)  # its URDF's package, and every servo and torque-limit pattern
    else:
        robot.urdf_path  # noqa: B018 -- a missing package is said now, not after a computation
    if meshes:
        check_meshes(robot)  # and a missing mesh folder, or meshes missing from it
    return robot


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
    robot = robot_of(spec, meshes=True)  # checked ready there
    robot.parameters()  # a malformed field is refused before the first check line

    def report(check: Check) -> None:
        print(f"{'ok  ' if check.passed else 'FAIL'} {check.name}: {check.found}")

    failed = [c.name for c in check_robot(robot, report) if not c.passed]
    if failed:
        print(f"shortcycle: error: {robot.name} failed: {', '.join(failed)}", file=sys.stderr)
        return EXIT_CHECK_FAILED
    print(f"{robot.name}: every check passed")
    return 0
