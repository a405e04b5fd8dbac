"""The ``shortcycle drive`` command: the robot driven live from the keyboard, in real time
(:mod:`shortcycle.drive`)."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from shortcycle.cli_checks import DRIVE_OUTPUTS, EXIT_FAILED, EXIT_FELL, EXIT_OK, check_range
from shortcycle.cli_robot import robot_of
from shortcycle.exceptions import InputError
from shortcycle.output import out_folder, prepare_output, print_wrote, streamed_run

#: Live driving lasts this long by default [s]; a key script, until 2 s after its last key.
LIVE_DURATION, AFTER_SCRIPT = 300.0, 2.0


def drive_command(args: argparse.Namespace) -> int:
    """``drive [--robot R] [--keys FILE] [--duration S] [--out DIR] [--worker W]``."""
    from shortcycle.drive import MAX_DURATION, load_key_script, run_drive

    presses = None if args.keys is None else load_key_script(args.keys)
    if presses is None:
        from shortcycle.simulation.environment import check_display

        check_display(needs="drive needs a display for its viewer (--keys FILE drives headless)")
    if args.duration is not None:
        check_range("--duration", args.duration, 0.0, MAX_DURATION, "s", low_open=True)
        duration = float(args.duration)
        late = [p for p in presses or () if p.t >= duration]
        if late:
            raise InputError(
                "--duration",
                f"{duration:g} s ends before the key script's press at {late[0].t:g} s; give a longer one",
            )
    elif presses:
        duration = max(p.t + p.hold for p in presses) + AFTER_SCRIPT
        if duration > MAX_DURATION:
            longest = f"beyond the longest drive ({MAX_DURATION:g} s)"
            raise InputError("--keys", f"the script lasts {duration:g} s, {longest}")
    elif presses is not None:  # a script without presses: nothing says how long to stand
        stand = "has no [[press]] table; give one, or --duration to stand still"
        raise InputError(f"--keys {args.keys}", stand)
    else:
        duration = LIVE_DURATION
    robot = robot_of(args.robot)
    cycle = robot.parameters().gait.cycle
    duration = math.ceil(duration / cycle - 1e-9) * cycle  # whole cycles
    from shortcycle.closed_loop.realtime import RealtimeOptions

    out = prepare_output(out_folder(args.out, "out/drive"), DRIVE_OUTPUTS)
    with streamed_run(out, DRIVE_OUTPUTS, "drive"):  # a second Ctrl-C, or one with --keys: as walk
        summary = run_drive(robot, out, duration, presses, RealtimeOptions(worker=args.worker or "process"))
    zmp, rt = summary["zmp_tracking_m"], summary["realtime"]
    outcome = f"FELL at {summary['fall_time_s']:.2f} s" if summary["fell"] else "no fall"
    print(
        f"drive: {outcome}, {summary['displacement_m']:.2f} m from the start, ZMP tracking RMS "
        f"{1e3 * (zmp['rms_x'] or 0):.1f} / {1e3 * (zmp['rms_y'] or 0):.1f} mm, "
        f"{summary['drive']['adjustments_per_minute']:.0f} adjustments per minute, "
        f"{rt['late_generations']} of {rt['cycles']} generations late"
    )
    print_wrote(out, DRIVE_OUTPUTS)
    if summary.get("stop_reason"):
        print(f"shortcycle: error: the run stopped early: {summary['stop_reason']}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_FELL if summary["fell"] else EXIT_OK


def add_drive(sub: Any, handler: object) -> None:
    """The ``drive`` subcommand's flags."""
    drive = sub.add_parser(
        "drive", help="drive the robot live from the keyboard, in real time (MuJoCo viewer)"
    )
    drive.add_argument("--robot", default=None, help="built-in robot or robot TOML file (default: jvrc1)")
    drive.add_argument(
        "--keys", default=None, help="a timed key script (TOML [[press]] t, key, hold) replayed headless"
    )
    drive.add_argument(
        "--duration",
        type=float,
        default=None,
        help=f"seconds to drive (default: {LIVE_DURATION:g} live, 2 s after a key script's last key)",
    )
    drive.add_argument("--out", default=None, help="output directory (default: out/drive)")
    drive.add_argument(
        "--worker",
        choices=("process", "thread"),
        default=None,
        help="where the generation runs (default: process)",
    )
    drive.set_defaults(func=handler)
