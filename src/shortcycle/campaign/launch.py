"""A campaign run from start to finish on the executor of ``--workers`` and ``--ray``."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

from shortcycle.campaign.executors import RunFunction, make_executor
from shortcycle.campaign.run import run_one
from shortcycle.campaign.runner import PointState, run_campaign
from shortcycle.campaign.spec import Campaign


@dataclass(frozen=True)
class Launch:
    """What ran: every point's state, where (``executor``: "ray", "pool" or "this
    process", on ``workers``) and the wall time it took [s]."""

    states: list[PointState]
    executor: str
    workers: int
    wall_s: float


def launch(
    campaign: Campaign,
    out: Path,
    workers: int | None = None,
    ray: str | None = None,
    run: RunFunction = run_one,
    progress: bool = True,
) -> Launch:
    """Run what is left of ``campaign`` into ``out`` (see :mod:`shortcycle.campaign.runner`);
    an interruption leaves ``runs.csv`` to resume from, and says so on stderr."""
    from shortcycle.preview.table import load_gain_table
    from shortcycle.robot.robot_file import load_robot

    load_gain_table(load_robot(campaign.robot).parameters().preview)  # built once, before the workers
    if campaign.realtime is not None:
        workers = 1  # one run at a time: each paces a loop and a generator
    start = time.perf_counter()
    executor = make_executor(run, workers, ray)
    kind = "ray" if ray is not None else ("pool" if executor.capacity > 1 else "this process")
    try:
        states = run_campaign(campaign, out, executor, progress=progress)
    except KeyboardInterrupt:
        print(f"shortcycle: the finished runs are in {out}/runs.csv; run it again to resume", file=sys.stderr)
        raise
    return Launch(states, kind, executor.capacity, time.perf_counter() - start)
