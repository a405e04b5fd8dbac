"""A campaign file: the scenario, the robot, a grid of runs and an optional bisection.

A campaign is a TOML file (or a built-in name, :data:`BUILTIN_DIR`)::

    name = "side-push"          # optional: the file's stem
    description = "..."         # optional
    scenario = "in-place"       # built-in name or scenario file (relative to this file)
    robot = "jvrc1"             # built-in name or robot file (relative to this file)
    [grid]                      # the cartesian product of these lists
    push = ["5.88:8:90", "5.88:8:-90"]
    adjust = [true, false]
    [bisect]                    # optional: the largest value survived per grid point
    key = "push.impulse"
    low = 0.0
    high = 64.0
    tolerance = 0.5

Grid keys (every one optional; a key left out takes its default for every run):

* ``push``: pushes on the torso, ``"T:IMPULSE:DIRECTION_DEG[:DURATION_S]"``, several
  joined by ``;``, ``""`` for none (:mod:`shortcycle.simulation.pushes`);
* ``perturb``: ``"KEY=VALUE,..."``, ``""`` for the ideal world
  (:mod:`shortcycle.simulation.perturbation`);
* ``seed``: the perturbation's seed (an integer), beside the ``perturb`` text;
* ``adjust``, ``tilt``: foot placement adjustment, its IMU tipping term (default true);
* ``ptor``: the adjustment's ZMP tolerance [m] (default the robot's, 0.02);
* ``quicken``: the step timing adjustment (default the robot's, on;
  :mod:`shortcycle.generation.step_timing`);
* ``scenario``: overrides the top-level scenario for its runs.

``[[grid]]`` (an array of tables) is the union of several such products, in order,
for campaigns whose parts need different lists (the seeds of a random perturbation).

The bisection key is ``push.impulse`` (the impulse of every push of the point, whatever
its text says, [N s]) or ``perturb.KEY`` (one perturbation's value). ``high`` is
simulated first: survived, it is the answer; otherwise ``[low, high]`` is halved until
it is ``tolerance`` wide; ``low`` is taken as survived without being simulated (the
answer of a point whose every try fell is ``low``, with ``survived_any`` false).

Everything is checked when the file is read, before any run: every field, scenario,
robot, push and perturbation, with the field named in the error.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from shortcycle.exceptions import InputError
from shortcycle.parameters import MAX_IMPULSE, MAX_PTOR
from shortcycle.scenarios import Scenario
from shortcycle.simulation.perturbation import LIMITS, Perturbation, parse_perturbation, perturbation_values
from shortcycle.simulation.pushes import Push, after_the_end, parse_push
from shortcycle.tomlfile import read_toml

#: The built-in campaigns' folder.
BUILTIN_DIR = Path(__file__).resolve().parent.parent / "campaigns"
#: Grid keys, in the order of ``runs.csv``'s columns, and the TOML types they take.
GRID_KEYS: dict[str, tuple[type, ...]] = {
    "scenario": (str,),
    "push": (str,),
    "perturb": (str,),
    "seed": (int,),
    "adjust": (bool,),
    "tilt": (bool,),
    "ptor": (int, float),
    "quicken": (bool,),
}
#: A bisection's interval is narrow enough within this factor of its tolerance: halvings of
#: decimal bounds land on it only to rounding (0.3 to 0.7 by 0.1 would take one more).
WIDE_ENOUGH = 1.0 + 1e-9
#: The largest number of grid points a campaign may have.
MAX_POINTS = 100_000


class CampaignError(InputError):
    """A campaign (built-in name or TOML file) is malformed."""


@dataclass(frozen=True)
class Bisection:
    """Search of the largest value survived, between ``low`` and ``high``, to ``tolerance``.

    The search is a pure function of the outcomes found so far, so that a campaign
    resumed from its ``runs.csv`` goes on exactly where it stopped.
    """

    key: str
    low: float
    high: float
    tolerance: float

    def next_value(self, outcomes: Mapping[float, bool]) -> float | None:
        """The next value to simulate, given ``outcomes`` (value -> survived); None when done."""
        return self._search(outcomes)[1]

    def answer(self, outcomes: Mapping[float, bool]) -> float:
        """The largest value survived: the lower end of the final interval."""
        return self._search(outcomes)[0]

    def _search(self, outcomes: Mapping[float, bool]) -> tuple[float, float | None]:
        """The search replayed over ``outcomes``: (the largest value known survived, the
        next value to simulate or None when done)."""
        if self.high not in outcomes:
            return self.low, self.high
        if outcomes[self.high]:
            return self.high, None
        low, high = self.low, self.high
        while high - low > self.tolerance * WIDE_ENOUGH:
            mid = 0.5 * (low + high)
            if mid not in outcomes:
                return low, mid
            low, high = (mid, high) if outcomes[mid] else (low, mid)
        return low, None

    def most_runs(self) -> int:
        """Simulations of one point at most."""
        return 1 + max(0, math.ceil(math.log2((self.high - self.low) / (self.tolerance * WIDE_ENOUGH))))


@dataclass(frozen=True)
class Point:
    """One grid point: the values as written (``runs.csv``'s grid columns) and what they
    mean for the simulation.

    Attributes:
        values: Grid key -> the value as written in the campaign file.
        scenario: The scenario of its runs.
        pushes: Its pushes on the torso.
        perturbation: How its simulated world differs from the model.
        adjust, tilt: Foot placement adjustment and its tipping term on.
        ptor: ZMP tolerance of the adjustment [m] (None: the robot's).
        quicken: The step timing adjustment on or off (None: the robot's).
    """

    values: tuple[tuple[str, Any], ...]
    scenario: Scenario
    pushes: tuple[Push, ...]
    perturbation: Perturbation
    adjust: bool = True
    tilt: bool = True
    ptor: float | None = None
    quicken: bool | None = None

    def with_value(self, key: str | None, value: float | None) -> Point:
        """This point with the bisection's ``key`` set to ``value`` (unchanged if None)."""
        if key is None or value is None:
            return self
        if key == "push.impulse":
            return replace(self, pushes=tuple(replace(p, impulse=value) for p in self.pushes))
        name = key.removeprefix("perturb.")
        return replace(self, perturbation=replace(self.perturbation, **{name: value}))


@dataclass(frozen=True)
class Campaign:
    """A campaign as read and checked.

    Attributes:
        name: Its name (output files and plots).
        description: One line on what it measures.
        robot: The robot: a built-in name or an absolute robot file path (loaded again
            by every worker, so it must exist there).
        points: The grid points, in order.
        grid_keys: The grid keys given, in column order.
        bisect: The bisection, or None for one run per point.
        realtime: Run each simulation in real time with this generation worker
            ("process" or "thread", then one simulation at a time); None: lock-step.
    """

    name: str
    description: str
    robot: str
    points: tuple[Point, ...]
    grid_keys: tuple[str, ...]
    bisect: Bisection | None = None
    realtime: str | None = None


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


def grid_cells(point: Point) -> tuple[str, ...]:
    """The grid values of ``point`` as ``runs.csv`` writes them: its identity there."""
    return tuple(cell(v) for _, v in point.values)


def builtin_campaigns() -> dict[str, Path]:
    """The built-in campaigns by name."""
    return {p.stem: p for p in sorted(BUILTIN_DIR.glob("*.toml"))}


def load_campaign(spec: str, robot: str | None = None) -> Campaign:
    """A built-in campaign by name, or a campaign file by path; ``robot`` (a name or a
    file) overrides the file's robot.

    Raises:
        CampaignError: naming the field and what is wrong.
    """
    builtins = builtin_campaigns()
    path = builtins.get(spec, Path(spec))
    if not path.is_file():
        raise CampaignError(
            "campaign", f"{spec!r} is neither a built-in campaign ({', '.join(builtins)}) nor a file"
        )
    data = read_toml(path, CampaignError, "campaign")
    if robot is not None:
        data = {**data, "robot": robot}
    return parse_campaign(data, path.stem, path.parent, robot_given=robot is not None)


def parse_campaign(
    data: Mapping[str, Any], default_name: str, base: Path, robot_given: bool = False
) -> Campaign:
    """The campaign of the TOML table ``data``; relative files are read from ``base``."""
    from shortcycle.robot.robot_file import BUILTIN_ROBOTS, check_ready, load_robot
    from shortcycle.scenarios import load_scenario

    known = {"name", "description", "scenario", "robot", "grid", "bisect", "realtime"}
    for key in data:
        if key not in known:
            raise CampaignError(key, f"is not a campaign field (fields: {', '.join(sorted(known))})")
    name = _text(data, "name", default_name)
    if not name.strip() or "/" in name or "\\" in name or name in (".", ".."):
        # it names the default output folder, out/<name>
        raise CampaignError("name", f"must be a name, not empty nor a path, got {name!r}")
    robot_spec = _text(data, "robot", "jvrc1")
    if robot_spec not in BUILTIN_ROBOTS:
        robot_path = Path(robot_spec) if robot_given else base / robot_spec
        # a bare name that is no file is reported as written (not as the campaign's folder's)
        if robot_path.exists() or robot_spec.endswith(".toml") or "/" in robot_spec:
            robot_spec = str(robot_path.resolve())
    try:
        robot = load_robot(robot_spec)
        check_ready(robot)  # what a worker would find only when its run starts
    except InputError as exc:
        raise CampaignError(_within("robot", exc.field), exc.problem) from None
    gait = robot.parameters().gait

    scenarios: dict[str, Scenario] = {}

    def scenario_of(field: str, text: str) -> Scenario:
        if text not in scenarios:
            spec = text if not text.endswith(".toml") else str(base / text)
            try:
                scenarios[text] = load_scenario(spec, gait, robot)
            except InputError as exc:
                raise CampaignError(_within(field, exc.field), exc.problem) from None
        return scenarios[text]

    default_scenario = _text(data, "scenario", "")
    tables = data.get("grid", {})
    if isinstance(tables, Mapping):
        tables = [tables]
    if not isinstance(tables, list) or not all(isinstance(t, Mapping) for t in tables):
        raise CampaignError("grid", "must be a table of lists ([grid]) or an array of them ([[grid]])")
    bisect = _bisection(data.get("bisect"))
    if bisect is None and not any(tables):
        raise CampaignError("grid", "is missing or empty: give lists to run over, or a [bisect]")
    points: list[Point] = []
    keys: list[str] = []
    for i, table in enumerate(tables):
        field = "grid" if len(tables) == 1 else f"grid[{i}]"
        lists = _grid_lists(table, field)
        keys += [k for k in lists if k not in keys]
        if "scenario" not in lists and not default_scenario:
            raise CampaignError("scenario", "is missing (top level or in the grid)")
        for combo in itertools.product(*lists.values()):
            values = dict(zip(lists, combo, strict=True))
            points.append(_point(values, field, default_scenario, scenario_of, bisect))
            if len(points) > MAX_POINTS:
                raise CampaignError("grid", f"has more than {MAX_POINTS} points")
    order = [k for k in GRID_KEYS if k in keys]
    points = [replace(p, values=tuple((k, dict(p.values).get(k)) for k in order)) for p in points]
    seen: set[tuple[str, ...]] = set()
    for p in points:
        identity = grid_cells(p)  # "" and a key left out read back the same from runs.csv
        if identity in seen:
            raise CampaignError("grid", f"has the point {dict(zip(order, identity, strict=True))} twice")
        seen.add(identity)
    realtime = data.get("realtime", False)
    if not (isinstance(realtime, bool) or realtime in ("process", "thread")):  # 1 is not true here
        raise CampaignError("realtime", f'must be true, false, "process" or "thread", got {realtime!r}')
    return Campaign(
        name=name,
        description=_text(data, "description", ""),
        robot=robot_spec,
        points=tuple(points),
        grid_keys=tuple(order),
        bisect=bisect,
        realtime={False: None, True: "process"}.get(realtime, realtime),
    )


def _within(field: str, inner: str) -> str:
    """The field of an error found in what ``field`` names: ``inner`` if it names it already
    (``robot.servo``), else ``field: inner``."""
    return inner if inner == field or inner.startswith(field + ".") else f"{field}: {inner}"


def _text(data: Mapping[str, Any], key: str, default: str) -> str:
    value = data.get(key, default)
    if not isinstance(value, str):
        raise CampaignError(key, f"must be a string, got {value!r}")
    return value


def _grid_lists(table: Mapping[str, Any], field: str) -> dict[str, list[Any]]:
    """The lists of one grid table, checked for keys and types."""
    lists: dict[str, list[Any]] = {}
    for key, values in table.items():
        if key not in GRID_KEYS:
            raise CampaignError(f"{field}.{key}", f"is not a grid key (keys: {', '.join(GRID_KEYS)})")
        if not isinstance(values, list) or not values:
            raise CampaignError(f"{field}.{key}", f"must be a non-empty list, got {values!r}")
        types = GRID_KEYS[key]
        for j, value in enumerate(values):
            wrong_bool = isinstance(value, bool) and bool not in types
            if wrong_bool or not isinstance(value, types):
                kinds = " or ".join("true/false" if t is bool else t.__name__ for t in types)
                raise CampaignError(f"{field}.{key}[{j}]", f"must be {kinds}, got {value!r}")
            if key == "perturb":  # named here with its place in the list
                _perturbation({"perturb": value}, field, f"[{j}]")
            elif key == "push":
                _pushes(str(value), f"{field}.push[{j}]")
            elif key == "ptor" and isinstance(value, int | float):
                _ptor(float(value), f"{field}.ptor[{j}]")
        lists[key] = values
    return lists


def _point(values: dict[str, Any], field: str, default_scenario: str, scenario_of: Any, bisect: Any) -> Point:
    """The grid point of ``values`` (one combination), every value checked."""
    scenario = scenario_of(
        f"{field}.scenario" if "scenario" in values else "scenario",
        values.get("scenario", default_scenario),
    )
    pushes = _pushes(values.get("push", ""), f"{field}.push")
    late = after_the_end(pushes, scenario.name, scenario.duration)
    if late is not None:
        raise CampaignError(f"{field}.push", late)
    perturbation = _perturbation(values, field)
    ptor = values.get("ptor")  # checked with its list (_grid_lists)
    if bisect is not None and bisect.key == "push.impulse" and not pushes:
        raise CampaignError("bisect.key", "is push.impulse, but a grid point has no push")
    if bisect is not None and bisect.key.startswith("perturb."):
        name = bisect.key.removeprefix("perturb.")
        # the bisection would set it in every run, the grid's value unused (the text is valid:
        # the point's perturbation was read from it above)
        if name in perturbation_values(values.get("perturb")):
            raise CampaignError(f"{field}.perturb", f"sets {name}, which the bisection ({bisect.key}) sets")
    return Point(
        values=tuple(values.items()),
        scenario=scenario,
        pushes=pushes,
        perturbation=perturbation,
        adjust=values.get("adjust", True),
        tilt=values.get("tilt", True),
        ptor=None if ptor is None else float(ptor),
        quicken=values.get("quicken"),
    )


def _ptor(value: float, field: str) -> None:
    if not 0.0 < value <= MAX_PTOR:
        raise CampaignError(field, f"must be in (0, {MAX_PTOR:g}] m, got {value!r}")


def _pushes(text: str, field: str) -> tuple[Push, ...]:
    pushes = []
    parts = [p.strip() for p in text.split(";")]
    if len(parts) > 1 and not all(parts):
        raise CampaignError(field, f"has an empty push between or after ';': {text!r}")
    for part in filter(None, parts):
        try:
            pushes.append(parse_push(part))
        except InputError as exc:
            raise CampaignError(field, exc.problem) from None
    return tuple(pushes)


def _perturbation(values: Mapping[str, Any], field: str, index: str = "") -> Perturbation:
    text = values.get("perturb", "")
    try:
        perturbation = parse_perturbation(text) if text else Perturbation()
    except InputError as exc:
        key = exc.field.removeprefix("--perturb").strip()  # the perturbation's key, if named
        problem = f"{key}: {exc.problem}" if key else exc.problem
        raise CampaignError(f"{field}.perturb{index}", problem) from None
    if "seed" in values:
        if "seed=" in text.replace(" ", ""):
            raise CampaignError(f"{field}.seed", "is given twice: also in perturb")
        low, high = LIMITS["seed"]
        if not low <= values["seed"] <= high:  # the perturbation's own bounds, named here
            raise CampaignError(f"{field}.seed", f"must be in [{low:.0f}, {high:.0f}], got {values['seed']}")
        perturbation = replace(perturbation, seed=values["seed"])
    return perturbation


def _bisection(table: Any) -> Bisection | None:
    if table is None:
        return None
    if not isinstance(table, Mapping):
        raise CampaignError("bisect", "must be a table (key, low, high, tolerance)")
    for key in table:
        if key not in ("key", "low", "high", "tolerance"):
            raise CampaignError(f"bisect.{key}", "is not a field (key, low, high, tolerance)")
    key = table.get("key")
    perturb_keys = [k for k in LIMITS if k not in ("seed", "sensor_delay")]  # not whole numbers
    if key != "push.impulse" and not (isinstance(key, str) and key.removeprefix("perturb.") in perturb_keys):
        raise CampaignError(
            "bisect.key", f"must be push.impulse or perturb.KEY ({', '.join(perturb_keys)}), got {key!r}"
        )
    numbers = {}
    for name in ("low", "high", "tolerance"):
        value = table.get(name)
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise CampaignError(f"bisect.{name}", f"must be a number, got {value!r}")
        numbers[name] = float(value)
    low, high, tol = numbers["low"], numbers["high"], numbers["tolerance"]
    if not low < high:
        raise CampaignError("bisect.high", f"must be above low ({low:g}), got {high:g}")
    if not 0.0 < tol <= high - low:
        raise CampaignError("bisect.tolerance", f"must be in (0, high - low], got {tol:g}")
    if (high - low) / tol > 2**20:
        raise CampaignError("bisect.tolerance", "asks for more than 20 halvings")
    lo, hi = (0.0, MAX_IMPULSE) if key == "push.impulse" else LIMITS[key.removeprefix("perturb.")]
    unit = " N s" if key == "push.impulse" else ""
    for name, value in (("low", low), ("high", high)):
        if not lo <= value <= hi:
            raise CampaignError(f"bisect.{name}", f"{key} must stay in [{lo:g}, {hi:g}]{unit}, got {value:g}")
    return Bisection(key, low, high, tol)
