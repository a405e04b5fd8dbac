"""Run the generator alone (no physics) through a scenario: ``shortcycle plan``."""

from __future__ import annotations

import itertools
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from shortcycle.events import GeneratorEvent
from shortcycle.exceptions import CommandError
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.pattern import Pattern, write_csv
from shortcycle.output import write_summary
from shortcycle.parameters import Parameters
from shortcycle.robot.description import RobotDescription
from shortcycle.robot.robot_file import JVRC1
from shortcycle.scenarios import Scenario, TimedCommand

Array = NDArray[np.float64]


@dataclass
class PlanRun:
    """Result of running a scenario through the generator.

    Attributes:
        scenario: The scenario.
        params: Generator parameters.
        pattern: The executed pattern.
        cycle_ms: Wall time of each generation cycle [ms].
        events: What the generator reported (refused commands, clamps).
        robot: The robot's name.
    """

    scenario: Scenario
    params: Parameters
    pattern: Pattern
    cycle_ms: Array
    events: list[GeneratorEvent]
    robot: str = "JVRC-1"


def run_plan(
    scenario: Scenario,
    params: Parameters | None = None,
    robot: RobotDescription = JVRC1,
    progress: bool = False,
    generator: PatternGenerator | None = None,
) -> PlanRun:
    """Run ``scenario``: send each command at its time and generate until its end."""
    gen = generator or PatternGenerator(params, robot)
    params = gen.params
    pattern = Pattern(gen.robot.joint_names)
    n_cycles = round(scenario.duration / params.gait.cycle)
    pending = list(scenario.commands)
    cycle_ms = np.empty(n_cycles)
    hidden = None if progress else True  # None: hidden unless on a terminal
    for k in tqdm(range(n_cycles), desc=scenario.name, unit="cycle", disable=hidden):
        submit_due(gen, pending)
        start = time.perf_counter()
        segment = gen.cycle()
        cycle_ms[k] = 1e3 * (time.perf_counter() - start)
        pattern.append(segment)
    return PlanRun(scenario, params, pattern, cycle_ms, list(gen.events), gen.robot.name)


def submit_due(gen: PatternGenerator, pending: list[TimedCommand]) -> None:
    """Send ``gen`` the commands of ``pending`` (in time order) due by its time, removing them;
    a malformed one is refused and reported in ``gen.events``, the last good one stays in force."""
    while pending and pending[0].t <= gen.t + 1e-9:
        try:
            gen.submit(pending.pop(0).command)
        except CommandError:
            pass  # refused and reported in the generator's events


def error_figures(zmp: Array, reference: Array) -> dict[str, float]:
    """Max and RMS per axis and max norm of a ZMP error [m]."""
    error = zmp - reference
    return {
        "max_x": float(np.abs(error[:, 0]).max()),
        "max_y": float(np.abs(error[:, 1]).max()),
        "rms_x": float(np.sqrt(np.mean(error[:, 0] ** 2))),
        "rms_y": float(np.sqrt(np.mean(error[:, 1] ** 2))),
        "max_norm": float(np.linalg.norm(error, axis=1).max()),
    }


def plan_summary(run: PlanRun, uncorrected: PlanRun | None = None) -> dict[str, Any]:
    """Figures that describe a run, for ``summary.json``.

    With a whole-body pattern: the error of the generated multibody ZMP (Fig. 3 (i))
    and, when ``uncorrected`` is given (the same scenario without the multibody
    correction), that pattern's error beside it.
    """
    pattern = run.pattern
    com = pattern.stack("com")
    phases = [p for s in pattern.segments for p in s.phase]
    n_single = sum(1 for a, b in itertools.pairwise(phases) if a != b and b in ("LS", "RS"))
    summary: dict[str, Any] = {
        "robot": run.robot,
        "scenario": {
            "name": run.scenario.name,
            "description": run.scenario.description,
            "duration_s": run.scenario.duration,
            "commands": len(run.scenario.commands),
        },
        "parameters": asdict(run.params),
        "samples": len(pattern),
        "cycles": len(pattern.segments),
        "steps": n_single,
        "distance_m": float(np.linalg.norm(com[-1, :2] - com[0, :2])),
        "com_final_m": com[-1].tolist(),
        "zmp_cart_error_m": error_figures(pattern.stack("zmp_cart"), pattern.stack("zmp_ref")),
        "generation_ms": {
            "median": float(np.median(run.cycle_ms)),
            "p99": float(np.percentile(run.cycle_ms, 99)),
            "max": float(run.cycle_ms.max()),
        },
        "events": [asdict(e) for e in run.events],
    }
    if pattern.segments and pattern.segments[0].zmp_gen is not None:
        zmp_ref = pattern.stack("zmp_ref")
        summary["multibody_zmp_error_m"] = error_figures(pattern.stack("zmp_gen"), zmp_ref)
        if uncorrected is not None:
            summary["uncorrected_multibody_zmp_error_m"] = error_figures(
                uncorrected.pattern.stack("zmp_gen"), uncorrected.pattern.stack("zmp_ref")
            )
        summary["zmp_cart_error_m"]["note"] = (
            "the main pass previews the cart-table model corrected by the multibody model error, "
            "so its cart-table ZMP departs from the reference on purpose"
        )
    return summary


def write_plan(run: PlanRun, out: Path, uncorrected: PlanRun | None = None) -> dict[str, Any]:
    """Write ``pattern.csv``, ``summary.json`` and ``pattern.png`` into ``out``."""
    from shortcycle.plotting import plot_pattern

    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "pattern.csv", run.pattern.columns())
    summary = plan_summary(run, uncorrected)
    write_summary(summary, out)
    plot_pattern(
        run.pattern.columns(), out / "pattern.png", title=f"{run.scenario.name}: {run.scenario.description}"
    )
    return summary
