"""A push while stepping in place (paper Fig. 11), and the sweep of survivable pushes.

The robot steps in place; near t = 6 s it is pushed on the torso, about 1 m
above the floor, for 0.1 s. ZMP tracking (eq. 13) accelerates the torso
against the push and keeps the feet on the ground, but leaves the torso
behind; the generated ZMP then drifts, the error passes ptor and the landing
of the next steps moves in the direction of the push: the robot steps and
keeps its balance. Without foot placement adjustment it does not.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from shortcycle.footsteps.commands import FootstepCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.parameters import GaitParameters
from shortcycle.preview.table import GainTable, load_gain_table
from shortcycle.scenarios import Scenario, TimedCommand
from shortcycle.walk import simulate, write_logs

Array = NDArray[np.float64]

#: Start of the push [s] and its duration [s].
PUSH_TIME, PUSH_DURATION = 6.0, 0.1
#: Length of the run [s].
DURATION = 12.0
#: Directions of the sweep, as unit vectors in the world (robot faces +x).
DIRECTIONS = {
    "backward": np.array([-1.0, 0.0, 0.0]),
    "forward": np.array([1.0, 0.0, 0.0]),
    "sideways": np.array([0.0, 1.0, 0.0]),
}
#: Default impulse of ``shortcycle experiment push`` [N s], backwards.
DEFAULT_IMPULSE = 16.0


def stepping_scenario(duration: float = DURATION) -> Scenario:
    """Stepping in place for the whole run."""
    gait = GaitParameters()
    n = int((duration - gait.start_duration) / gait.step_duration) + 2
    half = 0.5 * gait.foot_spacing
    steps = tuple(
        Footstep(s, Pose2D(0.0, s.sign * half), gait.step_duration, gait.double_support_duration)
        for s in [Side.LEFT, Side.RIGHT] * (n // 2 + 1)
    )
    return Scenario(
        "push-stepping",
        "stepping in place, pushed near t = 6 s",
        (TimedCommand(0.0, FootstepCommand(steps)),),
        duration,
    )


def push_profile(impulse: float, direction: Array):
    """Force [N] of a push of ``impulse`` [N s] over PUSH_DURATION from PUSH_TIME."""
    force = impulse / PUSH_DURATION * direction

    def profile(t: float) -> Array:
        return force if PUSH_TIME <= t < PUSH_TIME + PUSH_DURATION else np.zeros(3)

    return profile


def survives(
    impulse: float, direction: Array, adjust: bool, table: GainTable | None = None, ptor: float | None = None
) -> bool:
    """Whether the robot survives the push (no fall until the end of the run)."""
    result, _, _ = simulate(
        stepping_scenario(),
        push=push_profile(impulse, direction),
        adjust=adjust,
        table=table,
        zmp_tolerance=ptor,
    )
    return not result.fell


def run_push(
    out: Path, impulse: float = DEFAULT_IMPULSE, adjust: bool = True, ptor: float | None = None
) -> dict[str, Any]:
    """Run the Fig. 11 experiment and write its logs, summary and figure."""
    from shortcycle.plotting import plot_push

    scenario = stepping_scenario()
    direction = DIRECTIONS["backward"]
    result, gen, backend = simulate(
        scenario, push=push_profile(impulse, direction), adjust=adjust, progress=True, zmp_tolerance=ptor
    )
    pattern, sim, summary = write_logs(result, gen, backend, scenario, out)
    summary["push"] = {
        "impulse_Ns": impulse,
        "direction": direction.tolist(),
        "start_s": PUSH_TIME,
        "duration_s": PUSH_DURATION,
        "adjust": adjust,
        "ptor_m": gen.params.landing.zmp_tolerance,
    }
    summary["adjustments"] = sum(1 for e in gen.events if e.kind == "adjusted")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    plot_push(
        pattern,
        sim,
        out / "push.png",
        PUSH_TIME,
        f"Backward push of {impulse:g} N s at t = {PUSH_TIME:g} s, "
        + ("with" if adjust else "without")
        + " foot placement adjustment"
        + (" - FELL" if result.fell else ""),
    )
    return summary


def largest_survived(
    direction: Array,
    adjust: bool,
    high: float = 120.0,
    iterations: int = 5,
    table: GainTable | None = None,
    ptor: float | None = None,
) -> float:
    """The largest impulse survived [N s], by bisection between 0 and ``high``."""
    table = table or load_gain_table()
    low = 0.0
    if survives(high, direction, adjust, table, ptor):
        return high
    for _ in range(iterations):
        mid = 0.5 * (low + high)
        if survives(mid, direction, adjust, table, ptor):
            low = mid
        else:
            high = mid
    return low


def run_sweep(
    out: Path, iterations: int = 5, directions: tuple[str, ...] = tuple(DIRECTIONS), ptor: float | None = None
) -> dict[str, Any]:
    """The largest impulses survived with and without adjustment, as a table and a plot."""
    from shortcycle.plotting import plot_sweep

    table = load_gain_table()
    rows = {}
    for name in directions:
        rows[name] = {
            "with_adjustment_Ns": largest_survived(
                DIRECTIONS[name], True, iterations=iterations, table=table, ptor=ptor
            ),
            "without_adjustment_Ns": largest_survived(
                DIRECTIONS[name], False, iterations=iterations, table=table, ptor=ptor
            ),
        }
    out.mkdir(parents=True, exist_ok=True)
    summary = {
        "push_duration_s": PUSH_DURATION,
        "resolution_Ns": 120.0 / 2**iterations,
        "ptor_m": 0.02 if ptor is None else ptor,
        "largest_survived": rows,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    lines = ["| direction | with adjustment [N s] | without [N s] |", "| --- | --- | --- |"]
    lines += [
        f"| {k} | {v['with_adjustment_Ns']:.1f} | {v['without_adjustment_Ns']:.1f} |" for k, v in rows.items()
    ]
    (out / "sweep.md").write_text("\n".join(lines) + "\n")
    plot_sweep(rows, out / "sweep.png")
    return summary
