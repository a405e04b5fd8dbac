"""Stand-ins for a campaign's simulation (``campaign.run.run_one``): pure, fast functions of
the task, so that the scheduling, the bisection and the resume can be tested against a
known answer. Importable by a subprocess (the kill test) and by pool workers."""

from __future__ import annotations

import time

from shortcycle.campaign.run import METRICS


def threshold(task) -> float:
    """The largest impulse this fake robot survives [N s]: 10 + direction / 20 (+5 with the
    adjustment), so every point has its own answer."""
    push = task.point.pushes[0]
    return 10.0 + (push.direction % 360.0) / 20.0 + (5.0 if task.point.adjust else 0.0)


def fake_run(task) -> dict:
    """The row of ``task``: a fall when the push's impulse passes :func:`threshold`."""
    impulse = task.point.with_value(task.key, task.value).pushes[0].impulse
    row = dict.fromkeys(METRICS, None)
    fell = impulse > threshold(task)
    row.update(
        fell=fell, fall_time_s=6.5 if fell else None, seed=0, wall_s=0.0, stop_reason="", adjustments=0
    )
    row["distance_m"] = impulse  # something to compare
    return row


def slow_fake_run(task) -> dict:
    """:func:`fake_run` after 0.3 s, so that a campaign can be killed half-way."""
    time.sleep(0.3)
    return fake_run(task)


def failing_fake_run(task) -> dict:
    """:func:`fake_run`, but the pushes towards -90 degrees raise (after the others had time
    to finish on a pool); the others take 0.2 s."""
    if task.point.pushes[0].direction == -90.0:
        time.sleep(0.05)
        raise ZeroDivisionError("a bug in the run")
    time.sleep(0.2)
    return fake_run(task)


def dying_fake_run(task) -> dict:
    """:func:`fake_run`, but the worker process running a push towards -90 degrees dies
    after 0.3 s (a crash, the out-of-memory killer); the others take 0.05 s."""
    import os

    if task.point.pushes[0].direction == -90.0:
        time.sleep(0.3)
        os._exit(1)
    time.sleep(0.05)
    return fake_run(task)


def rows_of(path) -> list[dict[str, str]]:
    """The rows of a campaign's ``runs.csv``."""
    import csv

    with path.open() as f:
        return list(csv.DictReader(f))
