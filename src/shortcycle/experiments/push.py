"""A push while stepping in place (paper Fig. 11), and the sweep of survivable pushes.

The robot steps in place; about 0.4 s before a touch-down it is pushed on
the torso, about 1 m above the floor, for 0.1 s. As in the paper (push near
6.0 s, the step touching down near 6.4 s moves), the push comes while the
swing foot can still move: here at 5.88 s, the right foot touching down at
6.30 s. A push of more than about 6 N s in 0.1 s asks for a ZMP behind the
heel, so the stiff robot tips about its heel. ZMP tracking (eq. 13) moves the
torso against it; the IMU-measured tipping (``tilt_term``, beyond the paper)
and the drifting generated ZMP pass ptor, and the landings of the next steps
move backwards: the robot steps back and keeps its balance. Without foot
placement adjustment it steps in place and falls.

The push timing matters: pushed at 6.0 s, only 0.23 s of the swing's
horizontal motion is left, and the free-leg limits of Table 2 let the landing
move by 8 cm; the one-step capture limit is then near 28 N s.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from shortcycle.closed_loop.realtime import RealtimeOptions
from shortcycle.footsteps.commands import FootstepCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.preview.table import GainTable, load_gain_table
from shortcycle.robot.description import JVRC1, RobotDescription, load_robot
from shortcycle.scenarios import Scenario, TimedCommand
from shortcycle.simulation.perturbation import Perturbation
from shortcycle.walk_command import simulate, write_logs, write_video

Array = NDArray[np.float64]

#: Start of the push [s] (before the touch-down at 6.30 s) and its duration [s].
PUSH_TIME, PUSH_DURATION = 5.88, 0.1
#: Lead of the push over the next touch-down [s] (Fig. 11: push near 6.0 s, landing near 6.4 s).
PUSH_LEAD = 0.42
#: Length of the run [s].
DURATION = 12.0
#: Directions of the sweep, as unit vectors in the world (robot faces +x).
DIRECTIONS = {
    "backward": np.array([-1.0, 0.0, 0.0]),
    "forward": np.array([1.0, 0.0, 0.0]),
    "sideways": np.array([0.0, 1.0, 0.0]),
}
#: Default impulse of ``shortcycle experiment push`` [N s], backwards: survived with
#: foot placement adjustment, not without (``shortcycle experiment push-sweep``).
DEFAULT_IMPULSE = 24.0
#: Upper end of the sweep's bisection [N s].
SWEEP_HIGH = 64.0


def stepping_scenario(duration: float = DURATION, robot: RobotDescription = JVRC1) -> Scenario:
    """Stepping in place for the whole run, with ``robot``'s gait."""
    gait = robot.parameters().gait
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
    impulse: float,
    direction: Array,
    adjust: bool,
    table: GainTable | None = None,
    ptor: float | None = None,
    tilt_term: bool = True,
    robot: RobotDescription = JVRC1,
    realtime: RealtimeOptions | None = None,
    perturbation: Perturbation | None = None,
) -> bool:
    """Whether the robot survives the push (no fall until the end of the run)."""
    result, _, _ = simulate(
        stepping_scenario(robot=robot),
        push=push_profile(impulse, direction),
        adjust=adjust,
        table=table,
        zmp_tolerance=ptor,
        tilt_term=tilt_term,
        robot=robot,
        realtime=realtime,
        perturbation=perturbation,
    )
    return not result.fell


def run_push(
    out: Path,
    impulse: float = DEFAULT_IMPULSE,
    adjust: bool = True,
    ptor: float | None = None,
    tilt_term: bool = True,
    video: bool = False,
    robot: RobotDescription = JVRC1,
    realtime: RealtimeOptions | None = None,
    perturbation: Perturbation | None = None,
) -> dict[str, Any]:
    """Run the Fig. 11 experiment on ``robot`` and write its logs, summary and figure (and
    ``push.mp4`` if ``video``)."""
    from shortcycle.plotting import plot_push

    scenario = stepping_scenario(robot=robot)
    direction = DIRECTIONS["backward"]
    result, gen, backend = simulate(
        scenario,
        push=push_profile(impulse, direction),
        adjust=adjust,
        progress=True,
        zmp_tolerance=ptor,
        tilt_term=tilt_term,
        robot=robot,
        realtime=realtime,
        perturbation=perturbation,
    )
    pattern, sim, summary = write_logs(result, gen, backend, scenario, out)
    summary["push"] = {
        "impulse_Ns": impulse,
        "direction": direction.tolist(),
        "start_s": PUSH_TIME,
        "duration_s": PUSH_DURATION,
        "adjust": adjust,
        "tilt_term": tilt_term,
        "ptor_m": gen.params.landing.zmp_tolerance,
    }
    summary["adjustments"] = sum(1 for e in gen.events if e.kind == "adjusted")
    summary["video"] = write_video(result, gen, out, "push.mp4", sim=sim, pattern=pattern) if video else None
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    plot_push(
        pattern,
        sim,
        out / "push.png",
        PUSH_TIME,
        f"Backward push of {impulse:g} N s at t = {PUSH_TIME:g} s, "
        + ("with" if adjust else "without")
        + " foot placement adjustment"
        + ("" if tilt_term or not adjust else " (paper's, no tilt term)")
        + (" - FELL" if result.fell else ""),
    )
    return summary


def largest_survived(
    direction: Array,
    adjust: bool,
    high: float = SWEEP_HIGH,
    iterations: int = 7,
    table: GainTable | None = None,
    ptor: float | None = None,
    tilt_term: bool = True,
    robot: RobotDescription = JVRC1,
    realtime: RealtimeOptions | None = None,
    perturbation: Perturbation | None = None,
) -> float:
    """The largest impulse survived [N s], by bisection between 0 and ``high``
    (resolution ``high / 2**iterations``)."""
    table = table or load_gain_table(robot.parameters().preview)
    low = 0.0
    if survives(high, direction, adjust, table, ptor, tilt_term, robot, realtime, perturbation):
        return high
    for _ in range(iterations):
        mid = 0.5 * (low + high)
        if survives(mid, direction, adjust, table, ptor, tilt_term, robot, realtime, perturbation):
            low = mid
        else:
            high = mid
    return low


def _sweep_task(
    task: tuple[str, bool, int, float | None, bool, str, RealtimeOptions | None, Perturbation | None],
) -> tuple[str, bool, float]:
    name, adjust, iterations, ptor, tilt_term, robot, realtime, perturbation = task  # robot: name or file
    direction, model = DIRECTIONS[name], load_robot(robot)
    value = largest_survived(
        direction, adjust, SWEEP_HIGH, iterations, None, ptor, tilt_term, model, realtime, perturbation
    )
    return name, adjust, value


def run_sweep(
    out: Path,
    iterations: int = 7,
    directions: tuple[str, ...] = tuple(DIRECTIONS),
    ptor: float | None = None,
    tilt_term: bool = True,
    jobs: int | None = None,
    robot: str = "jvrc1",
    realtime: RealtimeOptions | None = None,
    perturbation: Perturbation | None = None,
) -> dict[str, Any]:
    """The largest impulses survived with and without adjustment, as a table and a plot,
    for ``robot`` (a built-in name or a robot file).

    The bisections (one per direction and setting) run in ``jobs`` processes
    (default: one per core).
    """
    from concurrent.futures import ProcessPoolExecutor

    from shortcycle.plotting import plot_sweep

    # the cache built once, before the workers read it
    load_gain_table(load_robot(robot).parameters().preview)
    settings = (iterations, ptor, tilt_term, robot, realtime, perturbation)
    tasks = [(name, adjust, *settings) for name in directions for adjust in (True, False)]
    workers = max(1, min(len(tasks), jobs or os.cpu_count() or 1))
    if workers == 1:
        results = [_sweep_task(task) for task in tasks]
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = list(pool.map(_sweep_task, tasks))
    found = {(name, adjust): value for name, adjust, value in results}
    rows: dict[str, dict[str, float]] = {}
    for name in directions:
        with_adj, without = found[(name, True)], found[(name, False)]
        rows[name] = {
            "with_adjustment_Ns": with_adj,
            "without_adjustment_Ns": without,
            "ratio": with_adj / without if without > 0.0 else float("inf"),
        }
    out.mkdir(parents=True, exist_ok=True)
    summary = {
        "robot": load_robot(robot).name,
        "push_time_s": PUSH_TIME,
        "push_duration_s": PUSH_DURATION,
        "resolution_Ns": SWEEP_HIGH / 2**iterations,
        "ptor_m": 0.02 if ptor is None else ptor,
        "tilt_term": tilt_term,
        "realtime": realtime is not None,
        "perturbation": {} if perturbation is None else perturbation.changed(),
        "largest_survived": rows,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    lines = ["| direction | with adjustment [N s] | without [N s] | ratio |", "| --- | --- | --- | --- |"]
    lines += [
        f"| {k} | {v['with_adjustment_Ns']:.1f} | {v['without_adjustment_Ns']:.1f} | {v['ratio']:.2f} |"
        for k, v in rows.items()
    ]
    (out / "sweep.md").write_text("\n".join(lines) + "\n")
    plot_sweep(rows, out / "sweep.png")
    return summary
