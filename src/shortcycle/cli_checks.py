"""The checks of the ``shortcycle`` command's flags, and what each command writes."""

from __future__ import annotations

import argparse
import math
from typing import Any

from shortcycle.exceptions import InputError, shown

#: Files each command may write in its output folder.
PLAN_OUTPUTS = ("pattern.csv", "summary.json", "pattern.png")
WALK_OUTPUTS = (
    "pattern.csv",
    "sim.csv",
    "summary.json",
    "zmp.png",
    "torso.png",
    "feet.png",
    "realtime.png",
    "walk.mp4",
)
EXPERIMENT_OUTPUTS = {
    "sudden-change": ("pattern.csv", "summary.json", "sudden_change.png"),
    "stepping": ("pattern.csv", "sim.csv", "summary.json", "fig5_zmp_torso.png", "fig6_torso_correction.png"),
    "push": ("pattern.csv", "sim.csv", "summary.json", "push.png", "push.mp4"),
    "push-sweep": ("runs.csv", "campaign.json", "summary.json", "sweep.md", "sweep.png"),
}
CAMPAIGN_OUTPUTS = ("runs.csv", "campaign.json", "summary.json", "table.md", "map.png")
DRIVE_OUTPUTS = ("pattern.csv", "sim.csv", "summary.json", "zmp.png", "torso.png", "feet.png", "realtime.png")
#: Optional flags of ``experiment`` (argparse destinations) that each experiment reads.
EXPERIMENT_FLAGS = {
    "sudden-change": ("no_adjust",),
    "stepping": ("realtime", "worker", "perturb"),
    "push": ("impulse", "ptor", "no_adjust", "no_tilt", "video", "realtime", "worker", "perturb"),
    "push-sweep": ("ptor", "no_tilt", "realtime", "worker", "perturb"),
}
#: Largest number of cycles ``bench`` times (about 5 minutes at 3 ms a cycle).
MAX_BENCH_CYCLES = 100_000
#: Relative tolerance of "a whole number of samples".
_WHOLE_TOLERANCE = 1e-6


# -- checks of numeric flags ----------------------------------------------------------------


def check_finite(flag: str, value: float, unit: str) -> float:
    """``value`` if it is a finite number; InputError naming ``flag`` otherwise."""
    if not math.isfinite(value):
        raise InputError(flag, f"must be a finite number [{unit}], got {value}")
    return value


def check_range(flag: str, value: float, low: float, high: float, unit: str, low_open: bool = False) -> float:
    """``value`` if it is finite and in [low, high] (``(low, high]`` if ``low_open``) [unit]."""
    check_finite(flag, value, unit)
    if value < low or value > high or (low_open and value == low):
        bracket = "(" if low_open else "["
        raise InputError(flag, f"must be in {bracket}{low:g}, {high:g}] {unit}, got {shown(value)} {unit}")
    return value


def preview_samples(value: float, dt: float, longest: float) -> int:
    """The number of samples of a ``--preview`` of ``value`` [s]: a whole number of samples of
    ``dt`` [s], from one sample to ``longest`` [s]."""
    check_finite("--preview", value, "s")
    count = value / dt
    n = round(count)
    whole = abs(count - n) <= _WHOLE_TOLERANCE * max(1.0, count)
    if not (whole and 1 <= n <= round(longest / dt)):
        raise InputError(
            "--preview",
            f"must be a whole number of samples of {dt:g} s, from one sample ({dt:g} s) to {longest:g} s, "
            f"got {value:g} s",
        )
    return n


def check_zh(value: float, zh_min: float, zh_max: float, step: float) -> float:
    """``--zh`` [m] if the gain table holds it (within half a grid step of its ends)."""
    check_finite("--zh", value, "m")
    if not zh_min - 0.5 * step <= value <= zh_max + 0.5 * step:
        raise InputError("--zh", f"{value:g} m is outside the gain table [{zh_min:g}, {zh_max:g}] m")
    return value


#: Exit statuses of the command (see :mod:`shortcycle.cli`).
EXIT_OK = 0
EXIT_FELL = 1
EXIT_USAGE = 2
EXIT_FAILED = 3
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141


def perturbation_of(args: argparse.Namespace) -> Any:
    """The perturbation of ``--perturb``, every one given (None: the world is the model)."""
    from shortcycle.simulation.perturbation import parse_perturbation

    if args.perturb is None:
        return None
    if not all(text.strip() for text in args.perturb):
        raise InputError("--perturb", "is empty; give KEY=VALUE[,KEY=VALUE...]")
    return parse_perturbation(",".join(args.perturb))


def realtime_of(args: argparse.Namespace) -> Any:
    """The real-time options of ``--realtime`` and ``--worker`` (None: lock-step)."""
    if args.worker is not None and not args.realtime:
        raise InputError("--worker", "goes with --realtime")
    if not args.realtime:
        return None
    from shortcycle.closed_loop.realtime import RealtimeOptions

    return RealtimeOptions(worker=args.worker or "process")


def check_mujoco_environment(view: bool, video: bool = False) -> None:
    """MUJOCO_GL (and, for the viewer, the display; for a video, its renderer) before
    anything imports MuJoCo."""
    from shortcycle.simulation.environment import check_display, check_mujoco_gl, check_video_renderer

    check_mujoco_gl()
    if view:
        check_display()
    elif video:
        check_video_renderer()
