"""Running a campaign: every grid point's runs on an executor, each finished run appended
to ``runs.csv`` at once, and a campaign interrupted and started again resuming from it.

``runs.csv`` has one row per simulation: the grid values as written in the campaign
file, the bisection's value (a column named by its key, e.g. ``push.impulse``), then
:data:`shortcycle.campaign.run.METRICS`. A row is written and flushed as its run
finishes, so a campaign killed at any moment loses only the runs under way. Started
again with the same output folder, the rows found there are taken as done (a torn last
line is dropped) and only the rest is run: the bisections go on from their recorded
outcomes, and the result is the same as one uninterrupted campaign's.

A row is known by its grid values; what every row shares besides them is kept beside it
in ``campaign.json`` (:func:`setup_of`: the version, the robot, the scenarios, real time
or not), and a folder whose runs were made otherwise is refused rather than resumed.

A run that raises (a bug, a node without the robot's files) loses nothing either: no new
run starts, the runs under way finish and are written, and the campaign then stops with
the run's error on one line (it is run again on resuming).
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from shortcycle.campaign.executors import ERROR, VERSION, Executor
from shortcycle.campaign.run import METRICS, Task
from shortcycle.campaign.spec import Campaign, Point, cell, grid_cells
from shortcycle.exceptions import OutputError, ShortcycleError

if TYPE_CHECKING:
    from shortcycle.robot.description import RobotDescription

#: The file of the runs, in the output folder.
RUNS = "runs.csv"
#: The columns read back as numbers (empty where a run had none, e.g. no fall time).
NUMBERS = frozenset(
    {"point", "fall_time_s", "distance_m", "displacement_m", "zmp_rms_x_m", "zmp_rms_y_m"}
    | {"push_phase", "adjustments", "seed", "wall_s"}
)
#: What the runs of the folder share (:func:`setup_of`), beside them.
SETUP = "campaign.json"


class CampaignRunError(ShortcycleError, RuntimeError):
    """A run of the campaign raised; the other runs are in ``runs.csv``."""


def header(campaign: Campaign) -> list[str]:
    """The columns of ``runs.csv``."""
    bisect = [campaign.bisect.key] if campaign.bisect else []
    return ["point", *campaign.grid_keys, *bisect, *metrics(campaign)]


def metrics(campaign: Campaign) -> list[str]:
    """The metric columns (``seed`` is the grid's column where the grid has one)."""
    return [m for m in METRICS if m not in campaign.grid_keys]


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


def setup_of(campaign: Campaign) -> dict[str, Any]:
    """What every run of ``campaign`` depends on besides its grid values: shortcycle's
    version, the robot (its name or file, a digest of everything its file says and one of
    its URDF's bytes), real time or lock-step, and per scenario text of the grid ("" for the
    top-level one) a digest of its commands."""
    from shortcycle import __version__
    from shortcycle.robot.robot_file import load_robot

    robot = load_robot(campaign.robot)
    scenarios: dict[str, str] = {}
    names: dict[str, str] = {}
    for point in campaign.points:
        text = str(dict(point.values).get("scenario") or "")
        scenarios.setdefault(text, _digest((point.scenario.commands, point.scenario.duration)))
        names.setdefault(text, point.scenario.name)
    return {
        "version": __version__,
        "robot": campaign.robot,
        "robot_digest": _digest(robot),
        "urdf_digest": _urdf_digest(robot),
        "realtime": campaign.realtime,
        "scenarios": scenarios,
        "scenario_names": names,
    }


def _digest(value: Any) -> str:
    return hashlib.sha256(repr(value).encode()).hexdigest()[:16]


def _urdf_digest(robot: RobotDescription) -> str:
    """A digest of the URDF the robot file points to (a URDF edited between two runs of a
    campaign, its masses for instance, is another robot)."""
    return hashlib.sha256(Path(robot.urdf_path).read_bytes()).hexdigest()[:16]


def refuse_other_runs(out: Path, campaign: Campaign) -> None:
    """Refuse, naming ``--out``, before anything in ``out`` changes, a folder holding runs of
    another setup or a ``runs.csv`` that cannot be resumed (:func:`check_setup`,
    :func:`read_done`), or one where a file of the campaign would go is a folder."""
    for name in (RUNS, SETUP):
        try:
            folder = (out / name).is_dir()
        except OSError as exc:  # a name too long for the file system
            raise OutputError("--out", f"cannot use {out}: {exc.strerror or exc}") from None
        if folder:
            raise OutputError("--out", f"{out / name} is a folder; the campaign would write a file there")
    check_setup(out, setup_of(campaign))
    read_done(out / RUNS, header(campaign))


def check_setup(out: Path, setup: dict[str, Any]) -> None:
    """Refuse, naming ``--out``, a folder whose runs were made with another setup than
    ``setup`` (:func:`setup_of`); scenarios new to the grid are welcome.

    Raises:
        OutputError: naming what differs.
    """
    path = out / SETUP
    if not path.exists():
        runs = out / RUNS
        if runs.exists() and runs.stat().st_size and len(runs.read_bytes().splitlines()) > 1:
            raise OutputError(
                "--out",
                f"{runs} has runs but no {SETUP} beside it (what they were made with is unknown); "
                "give another --out or remove the runs",
            )
        return
    try:
        before = json.loads(path.read_text())
        if not isinstance(before, dict) or not isinstance(before.get("scenarios"), dict):
            raise ValueError("not a table of the setup")
        missing = [k for k in ("version", "robot", "robot_digest", "realtime") if k not in before]
        if missing:
            raise ValueError(f"no {missing[0]}")
    except (OSError, ValueError) as exc:
        problem = f"{path} cannot be read ({exc}); give another --out or remove its runs and {SETUP}"
        raise OutputError("--out", problem) from None
    what = {
        "version": "shortcycle",
        "robot": "robot",
        "robot_digest": "robot file",
        "urdf_digest": "URDF",  # compared where recorded (not by the campaigns before it was)
        "realtime": "realtime",
    }
    for key, name in what.items():
        if key not in before:  # the URDF's digest, by a campaign from before it was recorded
            continue
        if before[key] != setup[key]:
            raise OutputError(
                "--out",
                f"{out} holds runs made with another {name} ({before.get(key)!r}, now {setup[key]!r}); "
                "give another --out or remove it",
            )
    old, old_names = before["scenarios"], before.get("scenario_names", {})
    for text, digest in setup["scenarios"].items():
        if text in old and old[text] != digest:
            label = f"scenario {text!r}" if text else "top-level scenario"
            was, now = old_names.get(text), setup["scenario_names"][text]
            change = f"{was!r}, now {now!r}" if was not in (None, now) else "as it was before"
            raise OutputError(
                "--out", f"{out} holds runs of the {label} {change}; give another --out or remove it"
            )


def write_setup(out: Path, setup: dict[str, Any]) -> None:
    """Record ``setup`` beside the runs (the scenarios of earlier grids kept)."""
    path = out / SETUP
    before = json.loads(path.read_text()) if path.exists() else {}
    merged = {key: {**before.get(key, {}), **setup[key]} for key in ("scenarios", "scenario_names")}
    path.write_text(json.dumps({**setup, **merged}, indent=2) + "\n")


def read_done(path: Path, columns: list[str]) -> list[dict[str, str]]:
    """The complete rows of an earlier ``runs.csv`` (a torn last line is cut off the file).

    Raises:
        OutputError: naming ``--out``, if the file has other columns (another campaign's),
            or a row's outcome is not what the campaign wrote.
    """
    if not path.exists():
        return []
    data = path.read_bytes()
    if data and b"\n" not in data:  # every runs.csv begins with its header line, written at once
        raise OutputError("--out", f"{path} is not a runs.csv (no header line); give another --out")
    if data and not data.endswith(b"\n"):  # killed while writing: drop the torn line
        data = data[: data.rfind(b"\n") + 1]
        os.truncate(path, len(data))  # the rows before it stay on disk meanwhile
    try:
        text = data.decode()
    except UnicodeDecodeError:
        raise OutputError("--out", f"{path} is not a runs.csv (not text); give another --out") from None
    reader = csv.DictReader(io.StringIO(text))
    if text and reader.fieldnames != columns:
        raise OutputError(
            "--out",
            f"{path} holds the runs of another campaign (its columns differ); "
            "give another --out or remove the file",
        )
    rows = list(reader)
    bisected = [c for c in columns if "." in c]  # the bisection's: push.impulse, perturb.KEY
    numbers = [c for c in columns if c in NUMBERS]
    for line, row in enumerate(rows, start=2):
        if row.get("fell") not in ("true", "false"):  # what decides a bisection
            raise OutputError(
                "--out", f"{path} line {line}: fell must be true or false, got {row.get('fell')!r}"
            )
        for key in bisected + numbers:
            value = row[key]
            if value == "" and key in numbers:  # none (no fall time); a bisection's never empty
                continue
            try:
                float(value)
            except ValueError:
                raise OutputError(
                    "--out", f"{path} line {line}: {key} must be a number, got {row[key]!r}"
                ) from None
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

    Raises:
        OutputError: ``out`` holds another campaign's runs, or runs made otherwise
            (:func:`check_setup`).
        CampaignRunError: a run raised (the others finished and were written first).
    """
    setup = setup_of(campaign)
    check_setup(out, setup)
    with _held(out):
        return _run_held(campaign, out, executor, progress, setup)


@contextlib.contextmanager
def _held(out: Path) -> Iterator[None]:
    """``out`` held by this campaign while it runs: a second one started into the same
    folder is refused (both ran every point, each row written twice). A POSIX record lock
    on the folder's :data:`LOCK` file: the system releases it when the process ends,
    however it ends, and the pool's worker processes, forked while it is held, do not hold
    it. Where the system has no such locks (Windows), nothing is held."""
    try:
        import fcntl
    except ImportError:  # not a POSIX system
        yield
        return
    with (out / LOCK).open("a") as handle:
        try:
            fcntl.lockf(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # held by another process
            busy = f"{out} is being written by another campaign now; give another folder"
            raise OutputError("--out", busy) from None
        yield


#: The file a running campaign holds locked in its folder.
LOCK = ".campaign.lock"


def _run_held(
    campaign: Campaign, out: Path, executor: Executor, progress: bool, setup: dict[str, Any]
) -> list[PointState]:
    """:func:`run_campaign` once ``out`` is held (``setup``: :func:`setup_of` the campaign)."""
    from tqdm import tqdm

    from shortcycle import __version__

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
        disable=None if progress else True,  # None: on a terminal only
        file=sys.stderr,
        bar_format="{l_bar}{bar}| {n}/{total} runs [{elapsed}<{remaining}]",
    )
    new_file = not path.exists() or path.stat().st_size == 0
    write_setup(out, setup)
    failure = None
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        if new_file:
            writer.writeheader()
            f.flush()
        running = 0
        try:
            while True:
                free = executor.capacity - running if failure is None else 0  # none after a failure
                for i, value in _due(states, campaign, free):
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
                if ERROR in result or result.get(VERSION) != __version__:
                    failure = failure or _failed(campaign, i, value, result, __version__)
                    continue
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
    if failure is not None:
        raise CampaignRunError(f"{failure}; the finished runs are in {path} (run again to resume)")
    return states


def _failed(campaign: Campaign, i: int, value: float | None, result: dict[str, Any], version: str) -> str:
    """What went wrong with the run of point ``i`` at ``value``, on one line."""
    values = ", ".join(f"{k} = {v!r}" for k, v in campaign.points[i].values)
    at = "" if value is None else f" at {campaign.bisect.key if campaign.bisect else ''} = {value:g}"
    what = result.get(ERROR) or f"its worker runs shortcycle {result.get(VERSION)}, this machine {version}"
    return f"the run of point {i} ({values}){at} failed: {what}"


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
