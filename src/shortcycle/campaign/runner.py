"""Running a campaign: every grid point's runs on an executor, each finished run appended
to ``runs.csv`` at once, and a campaign interrupted and started again resuming from it.

``runs.csv`` has one row per simulation: the grid values as written in the campaign
file, the bisection's value (a column named by its key, e.g. ``push.impulse``), then
:data:`shortcycle.campaign.run.METRICS`. A row is written and flushed as its run
finishes, so a campaign killed at any moment loses only the runs under way. Started
again with the same output folder, the rows found there are taken as done (a torn last
line is dropped) and only the rest is run: the bisections go on from their recorded
outcomes, and the result is the same as one uninterrupted campaign's.
"""

from __future__ import annotations

import csv
import io
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from shortcycle.campaign.executors import Executor
from shortcycle.campaign.run import METRICS, Task
from shortcycle.campaign.spec import Campaign, Point
from shortcycle.exceptions import OutputError

#: The file of the runs, in the output folder.
RUNS = "runs.csv"


def cell(value: Any) -> str:
    """A value as ``runs.csv`` writes it: text as is, true/false, numbers by ``repr`` (so
    that they read back exactly), nothing for None."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float | np.floating):
        return repr(float(value))
    if isinstance(value, np.integer):
        return str(int(value))
    return str(value)


def header(campaign: Campaign) -> list[str]:
    """The columns of ``runs.csv``."""
    bisect = [campaign.bisect.key] if campaign.bisect else []
    return ["point", *campaign.grid_keys, *bisect, *metrics(campaign)]


def metrics(campaign: Campaign) -> list[str]:
    """The metric columns (``seed`` is the grid's column where the grid has one)."""
    return [m for m in METRICS if m not in campaign.grid_keys]


def grid_cells(point: Point) -> tuple[str, ...]:
    """The grid values of ``point`` as ``runs.csv`` writes them: its identity there."""
    return tuple(cell(v) for _, v in point.values)


@dataclass
class PointState:
    """The runs of one grid point so far: its rows, and with a bisection its outcomes
    (value -> survived)."""

    point: Point
    outcomes: dict[float, bool] = field(default_factory=dict)
    rows: list[dict[str, str]] = field(default_factory=list)
    running: bool = False

    def next_value(self, campaign: Campaign) -> tuple[bool, float | None]:
        """(whether a run is due, its bisection value)."""
        if campaign.bisect is None:
            return not self.rows, None
        value = campaign.bisect.next_value(self.outcomes)
        return value is not None, value


def read_done(path: Path, columns: list[str]) -> list[dict[str, str]]:
    """The complete rows of an earlier ``runs.csv`` (a torn last line is cut off the file).

    Raises:
        OutputError: naming ``--out``, if the file has other columns (another campaign's).
    """
    if not path.exists():
        return []
    text = path.read_text()
    if text and not text.endswith("\n"):  # killed while writing: drop the torn line
        text = text[: text.rfind("\n") + 1]
        path.write_text(text)
    reader = csv.DictReader(io.StringIO(text))
    if text and reader.fieldnames != columns:
        raise OutputError(
            "--out",
            f"{path} holds the runs of another campaign (its columns differ); "
            "give another --out or remove the file",
        )
    rows = list(reader)
    for line, row in enumerate(rows, start=2):
        if row.get("fell") not in ("true", "false"):  # what decides a bisection
            raise OutputError(
                "--out", f"{path} line {line}: fell must be true or false, got {row.get('fell')!r}"
            )
    return rows


def run_campaign(
    campaign: Campaign,
    out: Path,
    executor: Executor,
    progress: bool = True,
) -> list[PointState]:
    """Run what is left of ``campaign`` into ``out / runs.csv`` on ``executor``.

    Returns:
        Every point's state (its outcomes and rows), in the campaign's order.
    """
    from tqdm import tqdm

    columns, measured = header(campaign), metrics(campaign)
    path = out / RUNS
    states = [PointState(p) for p in campaign.points]
    by_key = {grid_cells(state.point): i for i, state in enumerate(states)}
    for row in read_done(path, columns):
        _record(states, by_key, campaign, row)
    bound = campaign.bisect.most_runs() if campaign.bisect else 1
    remaining = sum(max(0, bound - len(s.rows)) for s in states if s.next_value(campaign)[0])
    bar = tqdm(
        total=remaining,
        unit="run",
        desc=campaign.name,
        disable=not progress,
        file=sys.stderr,
        bar_format="{l_bar}{bar}| {n}/{total} runs [{elapsed}<{remaining}]",
    )
    new_file = not path.exists() or path.stat().st_size == 0
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        if new_file:
            writer.writeheader()
            f.flush()
        running = 0
        try:
            while True:
                for i, value in _due(states, campaign, executor.capacity - running):
                    states[i].running = True
                    task = Task(campaign.robot, states[i].point, _key(campaign), value, campaign.realtime)
                    executor.submit((i, value), task)
                    running += 1
                if running == 0:
                    break
                (i, value), result = executor.wait()
                running -= 1
                state = states[i]
                state.running = False
                row = {"point": str(i), **dict(zip(campaign.grid_keys, grid_cells(state.point), strict=True))}
                if campaign.bisect is not None:
                    row[campaign.bisect.key] = cell(value)
                row.update({k: cell(result[k]) for k in measured})
                writer.writerow(row)
                f.flush()
                _record(states, by_key, campaign, row)
                if state.next_value(campaign) == (True, value):
                    raise RuntimeError(f"the run of point {i} at {value} was not recorded")
                bar.update(1)
                if not state.next_value(campaign)[0]:  # the point finished early: fewer runs left
                    bar.total -= max(0, bound - len(state.rows))
                    bar.refresh()
        finally:
            executor.close()
            bar.close()
    return states


def _key(campaign: Campaign) -> str | None:
    return campaign.bisect.key if campaign.bisect else None


def _due(states: list[PointState], campaign: Campaign, free: int) -> Iterator[tuple[int, float | None]]:
    """Up to ``free`` runs to start: the next of each point with none under way."""
    for i, state in enumerate(states):
        if free <= 0:
            return
        if state.running:
            continue
        due, value = state.next_value(campaign)
        if due:
            free -= 1
            yield i, value


def _record(
    states: list[PointState], by_key: dict[tuple[str, ...], int], campaign: Campaign, row: dict[str, str]
) -> None:
    """Count ``row`` for its point (rows of points no longer in the campaign are kept in
    the file and ignored)."""
    grid = tuple(row[k] for k in campaign.grid_keys)
    i = by_key.get(grid)
    if i is None:
        return
    if campaign.bisect is not None:
        states[i].outcomes[float(row[campaign.bisect.key])] = row["fell"] != "true"
    states[i].rows.append(row)
