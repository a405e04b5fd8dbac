"""Sudden change of the walking command (paper Sec. 8.1, Figs. 9 and 10).

Pattern generation only (no physics, no sensor feedback): the robot walks with
steps of 0.05 m backwards; at t = 4.05 s, early in a single support, the
command becomes steps of 0.2 m forwards (step timing as in ``forward``). The
landing of the step in progress jumps by 0.25 m. Without foot placement
adjustment (``--no-adjust``, Fig. 9) the generated multibody ZMP leaves the
target; with it (Fig. 10) the landing follows the new command less closely
and the ZMP error stays within ptor = 0.02 m.
"""

from __future__ import annotations

from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from shortcycle.footsteps.commands import VelocityCommand
from shortcycle.footsteps.step import Step
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.pattern import Pattern, write_csv
from shortcycle.output import write_summary
from shortcycle.planning import error_figures
from shortcycle.preview.table import GainTable, load_gain_table
from shortcycle.robot.description import RobotDescription
from shortcycle.robot.robot_file import JVRC1

Array = NDArray[np.float64]

#: When the command changes [s]; the first cycle that starts from then on takes it (4.06 s:
#: cycles start every 20 ms), and the figure marks that cycle's start.
CHANGE_TIME = 4.05
#: Length of the experiment [s].
DURATION = 9.0


def run_sudden_change(
    adjust: bool = True, table: GainTable | None = None, robot: RobotDescription = JVRC1
) -> dict[str, Any]:
    """Run the experiment on ``robot``; returns the pattern columns (with the landings) and figures."""
    base = robot.parameters()
    params = replace(base, landing=replace(base.landing, adjust=adjust))
    T = base.gait.step_duration
    gen = PatternGenerator(params, robot, table=table or load_gain_table(params.preview))
    gen.submit(VelocityCommand(vx=-0.05 / T))
    pattern = Pattern(gen.robot.joint_names)
    commanded, target = [], []
    taken = None  # the start of the cycle that took the change [s]
    while gen.t < DURATION - 1e-9:
        if taken is None and gen.t >= CHANGE_TIME - 1e-9:
            gen.submit(VelocityCommand(vx=0.2 / T))
            taken = gen.t
        segment = gen.cycle()
        pattern.append(segment)
        swing = _swinging(gen)
        for _ in range(len(segment)):
            if swing is None:
                commanded.append((np.nan, np.nan))
                target.append((np.nan, np.nan))
            else:
                wanted = gen.commanded_landing(swing)
                commanded.append((wanted.x, wanted.y))
                target.append((swing.target.x, swing.target.y))
    columns = pattern.columns()
    landing_cmd, landing_adj = np.array(commanded), np.array(target)
    columns["landing_cmd_x"], columns["landing_cmd_y"] = landing_cmd[:, 0], landing_cmd[:, 1]
    columns["landing_adj_x"], columns["landing_adj_y"] = landing_adj[:, 0], landing_adj[:, 1]
    t = pattern.stack("t")
    after = t > CHANGE_TIME
    zmp_gen, zmp_ref = pattern.stack("zmp_gen"), pattern.stack("zmp_ref")
    summary = {
        "experiment": "sudden-change",
        "adjust": adjust,
        "change_time_s": CHANGE_TIME,
        "change_taken_s": taken,
        "zmp_error_after_change_m": error_figures(zmp_gen[after], zmp_ref[after]),
        "zmp_error_before_change_m": error_figures(zmp_gen[~after], zmp_ref[~after]),
        "adjustments": sum(1 for e in gen.events if e.kind == "adjusted"),
        "events": [asdict(e) for e in gen.events],
    }
    return {"columns": columns, "summary": summary}


def _swinging(gen: PatternGenerator) -> Step | None:
    steps = [i for i in gen.committed if isinstance(i, Step)]
    return steps[-1] if steps else None


def write_sudden_change(out: Path, adjust: bool = True, robot: RobotDescription = JVRC1) -> dict[str, Any]:
    """Run the experiment and write ``pattern.csv``, ``summary.json`` and ``sudden_change.png``."""
    from shortcycle.plotting import plot_sudden_change

    result = run_sudden_change(adjust, robot=robot)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "pattern.csv", result["columns"])
    write_summary(result["summary"], out)
    title = "Sudden change of command, " + (
        "with foot placement adjustment (Fig. 10)" if adjust else "without adjustment (Fig. 9)"
    )
    plot_sudden_change(
        result["columns"], out / "sudden_change.png", result["summary"]["change_taken_s"], title
    )
    return dict(result["summary"])
