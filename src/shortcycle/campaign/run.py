"""One run of a campaign: one closed-loop simulation, and the figures of its ``runs.csv`` row.

:func:`run_one` is what a worker executes, in a process of the pool or on a Ray node:
a pure function of its :class:`Task` (the simulation is deterministic in lock-step), so
the pool and Ray give the same rows.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from shortcycle.campaign.spec import Point
from shortcycle.events import unprinted

#: Metric columns of ``runs.csv``, after the grid's columns and the bisection's.
METRICS = (
    "fell",
    "fall_time_s",
    "distance_m",
    "displacement_m",
    "zmp_rms_x_m",
    "zmp_rms_y_m",
    "push_phase",
    "adjustments",
    "stop_reason",
    "seed",
    "wall_s",
)


@dataclass(frozen=True)
class Task:
    """One simulation: a grid point with the bisection's value set.

    Attributes:
        robot: Built-in robot name or absolute robot file path.
        point: The grid point.
        key: The bisection's key (None: no bisection).
        value: The bisection's value for this run.
        realtime: Run in real time with this generation worker ("process" or "thread");
            None: lock-step.
    """

    robot: str
    point: Point
    key: str | None = None
    value: float | None = None
    realtime: str | None = None


@functools.lru_cache(maxsize=4)
def _robot(spec: str) -> Any:
    """The robot of ``spec``, read once per worker process."""
    from shortcycle.robot.robot_file import load_robot

    return load_robot(spec)


def run_one(task: Task) -> dict[str, Any]:
    """Simulate ``task`` and return its metrics (:data:`METRICS`).

    ``fell`` is true for a fall and for a run the controller had to stop (a failed
    generation: ``stop_reason`` says why); ``push_phase`` is where in its step the first
    push came (:func:`push_phase`); ``wall_s`` is the run's wall time [s]. The generator's
    event lines are not printed (those of parallel runs would interleave); ``adjustments``
    counts its foot placement adjustments.
    """
    from shortcycle.closed_loop.realtime import RealtimeOptions
    from shortcycle.simulation.pushes import push_profile
    from shortcycle.walk_command import simulate

    start = time.perf_counter()
    robot = _robot(task.robot)
    point = task.point.with_value(task.key, task.value)
    with unprinted():  # the generator's event lines of many runs would interleave
        result, gen, _ = simulate(
            point.scenario,
            push=push_profile(point.pushes) if point.pushes else None,
            adjust=point.adjust,
            zmp_tolerance=point.ptor,
            tilt_term=point.tilt,
            robot=robot,
            realtime=None if task.realtime is None else RealtimeOptions(worker=task.realtime),
            perturbation=point.perturbation,
            quicken=point.quicken,
        )
    whole = result.log.figures.summary()
    zmp: dict[str, float | None] = dict(whole["zmp_tracking_m"])  # type: ignore[call-overload]
    pattern = result.pattern.columns()
    return {
        "fell": bool(result.fell or result.stop_reason),
        "fall_time_s": result.fall_time,
        "distance_m": whole["distance_walked_m"],
        "displacement_m": whole["displacement_m"],
        "zmp_rms_x_m": zmp["rms_x"],
        "zmp_rms_y_m": zmp["rms_y"],
        "push_phase": push_phase(np.asarray(pattern["t"]), list(pattern["phase"]), point.pushes[0].t)
        if point.pushes
        else None,
        "adjustments": sum(1 for e in gen.events if e.kind == "adjusted"),
        "stop_reason": result.stop_reason or "",
        "seed": int(point.perturbation.seed),
        "wall_s": time.perf_counter() - start,
    }


def push_phase(t: np.ndarray, phase: list[str], t_push: float) -> float | None:
    """Where in its step a push at ``t_push`` [s] came, in [0, 1): 0 at the lift-off of
    the free foot, through its single support and the double support that follows, to the
    next lift-off; from the executed pattern's sample times ``t`` [s] and support
    ``phase`` ("LS", "RS", "DS", "STAND"). The step's length is that of the steps before the
    push where two lift-offs came before it, so that the phase of a grid point does not
    depend on the run's outcome (the step timing adjustment shortens the steps after a
    push; the same push at 3.0 s read 0.75 and 0.92); else the step the push came in. None
    if no foot had lifted off before the push or the step length is unknown (the pattern
    ends too soon)."""
    single = np.array([p in ("LS", "RS") for p in phase])
    lift_offs = t[1:][single[1:] & ~single[:-1]]
    before = lift_offs[lift_offs <= t_push]
    if before.size == 0 or lift_offs.size < 2:
        return None
    step = float(np.median(np.diff(before))) if before.size >= 2 else float(lift_offs[1] - lift_offs[0])
    fraction = (t_push - before[-1]) / step
    return float(fraction) if math.isfinite(fraction) and fraction < 1.0 else None
