"""The argument parser of the ``shortcycle`` command."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping
from typing import Any, NoReturn

from shortcycle import __version__
from shortcycle.cli_checks import EXPERIMENT_OUTPUTS, MAX_BENCH_CYCLES
from shortcycle.parameters import MAX_IMPULSE

#: Runs one command with its parsed arguments; returns the exit status.
Handler = Callable[[argparse.Namespace], int]


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr (argparse puts the usage
    before it), naming the command and its help; exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser(handlers: Mapping[str, Handler]) -> argparse.ArgumentParser:
    """The argument parser of the ``shortcycle`` command; ``handlers`` runs each command."""
    parser = OneLineParser(prog="shortcycle", description="Short-cycle walking pattern generation.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_gains(sub, handlers["gains"])
    _add_plan(sub, handlers["plan"])
    _add_walk(sub, handlers["walk"])
    _add_experiment(sub, handlers["experiment"])
    _add_bench(sub, handlers["bench"])
    _add_robot(sub, handlers["robot"])
    from shortcycle.cli_drive import add_drive

    add_drive(sub, handlers["drive"])
    from shortcycle.cli_campaign import add_campaign

    add_campaign(sub, handlers["campaign"])
    for command in sub.choices.values():  # an unknown flag is told with its command's usage
        command.set_defaults(command_parser=command)
    return parser


#: Help of ``--robot``.
ROBOT_HELP = "built-in robot (shortcycle robot list) or robot TOML file (default: jvrc1)"


def _add_gains(sub: Any, handler: Handler) -> None:
    gains = sub.add_parser("gains", help="print the preview gains for one CoM height")
    gains.add_argument("--zh", type=float, required=True, help="CoM height above the ZMP plane [m]")
    gains.add_argument(
        "--preview",
        type=float,
        default=None,
        help="preview length [s], whole samples of 0.01 s (default 1.6)",
    )
    gains.add_argument("--json", action="store_true", help="print JSON")
    gains.set_defaults(func=handler)


def _add_plan(sub: Any, handler: Handler) -> None:
    plan = sub.add_parser("plan", help="run the generator alone (no physics) through a scenario")
    plan.add_argument(
        "scenario", nargs="?", default=None, help="built-in name or TOML file (default: forward)"
    )
    plan.add_argument("--out", default=None, help="output directory (default: out/plan)")
    plan.add_argument("--list", action="store_true", help="list the built-in scenarios")
    plan.add_argument(
        "--cart-table", action="store_true", help="cart-table model only (no whole-body correction)"
    )
    plan.add_argument("--robot", default=None, help=ROBOT_HELP)
    plan.set_defaults(func=handler)


def add_realtime_flags(parser: Any, which: str = "") -> None:
    """``--realtime``, ``--worker`` and ``--perturb``."""
    parser.add_argument(
        "--perturb",
        action="append",
        default=None,
        metavar="KEY=VALUE[,...]",
        help=f"{which}a simulated world unlike the model: slope_pitch, slope_roll [rad], "
        "floor_bumps [m], friction, mass_scale, torso_com_x, torso_com_y [m], servo_scale, "
        "ft_noise [N], torque_noise [N m], "
        "gyro_noise [rad/s], sensor_delay [ms], seed; repeatable, each giving other keys",
    )
    parser.add_argument(
        "--realtime",
        action="store_true",
        help=f"{which}run in real time: the 1 ms loop paced by the wall clock, the generation "
        "beside it, a late generation dropped for the continuation (default: lock-step, reproducible)",
    )
    parser.add_argument(
        "--worker",
        choices=("process", "thread"),
        default=None,
        help="with --realtime: where the generation runs (default: process, the smaller loop jitter)",
    )


def _add_walk(sub: Any, handler: Handler) -> None:
    walk = sub.add_parser("walk", help="walk a robot (default JVRC-1) in MuJoCo, closed loop (the main job)")
    walk.add_argument(
        "scenario", nargs="?", default="walk-tour", help="built-in name or TOML file (default: walk-tour)"
    )
    walk.add_argument("--out", default=None, help="output directory (default: out/walk)")
    walk.add_argument("--no-video", action="store_true", help="do not render walk.mp4")
    walk.add_argument(
        "--view", action="store_true", help="replay in MuJoCo's viewer (needs a display; writes no files)"
    )
    walk.add_argument("--robot", default=None, help=ROBOT_HELP)
    walk.add_argument(
        "--push",
        action="append",
        default=None,
        metavar="T:IMPULSE:DIRECTION_DEG[:DURATION_S]",
        help="a push on the torso at T [s] of IMPULSE [N s] towards DIRECTION_DEG (world: 0 = +x, "
        "90 = +y) over DURATION_S (default 0.1 s); repeatable",
    )
    add_realtime_flags(walk)
    walk.set_defaults(func=handler)


def _add_experiment(sub: Any, handler: Handler) -> None:
    experiment = sub.add_parser("experiment", help="run an experiment of the paper")
    experiment.add_argument("name", choices=list(EXPERIMENT_OUTPUTS), help="which experiment")
    experiment.add_argument(
        "--impulse",
        type=float,
        default=None,
        help=f"push: impulse [N s], 0 to {MAX_IMPULSE:g} (default: the robot's push_impulse, 24 on JVRC-1)",
    )
    experiment.add_argument(
        "--ptor",
        type=float,
        default=None,
        help="push, push-sweep: ZMP tolerance of the foot placement adjustment [m] (default 0.02)",
    )
    experiment.add_argument(
        "--no-adjust", action="store_true", help="sudden-change, push: without foot placement adjustment"
    )
    experiment.add_argument(
        "--no-tilt",
        action="store_true",
        help="push, push-sweep: adjust from the generated ZMP error only, as in the paper "
        "(without the IMU-measured tipping)",
    )
    experiment.add_argument("--video", action="store_true", help="push: also render push.mp4 (offscreen)")
    experiment.add_argument("--out", default=None, help="output directory (default: out/<name>)")
    experiment.add_argument("--robot", default=None, help=ROBOT_HELP)
    add_realtime_flags(experiment, "stepping, push, push-sweep: ")
    experiment.set_defaults(func=handler)


def _add_bench(sub: Any, handler: Handler) -> None:
    bench = sub.add_parser("bench", help="time the sections of the generation cycle (Table 1)")
    bench.add_argument(
        "scenario", nargs="?", default="forward", help="built-in name or TOML file (default: forward)"
    )
    bench.add_argument(
        "--cycles", type=int, default=600, help=f"cycles to time, 1 to {MAX_BENCH_CYCLES} (default 600)"
    )
    bench.add_argument("--json", action="store_true", help="print JSON")
    bench.add_argument("--robot", default=None, help=ROBOT_HELP)
    bench.set_defaults(func=handler)


def _add_robot(sub: Any, handler: Handler) -> None:
    robot = sub.add_parser("robot", help="the robots: list the built-in ones, check one")
    robot.add_argument(
        "action", choices=["list", "check"], help="list: the built-in robots; check: run the porting checks"
    )
    robot.add_argument("name", nargs="?", default=None, help="check: built-in robot or robot TOML file")
    robot.set_defaults(func=handler)
