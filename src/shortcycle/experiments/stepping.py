"""Stepping in place with sensor feedback (paper Figs. 5 and 6), on JVRC-1 in MuJoCo.

Fig. 5: reference ZMP (from the generator), measured ZMP and the lateral torso
position. Fig. 6: generated and executed torso and their difference, the
feedback correction ΔXh, which returns close to zero every 20 ms when a new
pattern, generated from the corrected state, connects.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from shortcycle.closed_loop.realtime import RealtimeOptions
from shortcycle.output import write_summary
from shortcycle.robot.description import RobotDescription
from shortcycle.robot.robot_file import JVRC1
from shortcycle.scenario_library import builtin_scenarios
from shortcycle.simulation.perturbation import Perturbation
from shortcycle.walk_command import simulate, write_logs


def run_stepping(
    out: Path,
    robot: RobotDescription = JVRC1,
    realtime: RealtimeOptions | None = None,
    perturbation: Perturbation | None = None,
) -> dict[str, Any]:
    """Run the experiment on ``robot`` and write ``pattern.csv``, ``sim.csv``,
    ``summary.json``, ``fig5_zmp_torso.png`` and ``fig6_torso_correction.png``."""
    from shortcycle.plotting import plot_stepping

    scenario = builtin_scenarios(robot.parameters().gait)["in-place"]
    result, gen, backend = simulate(
        scenario, progress=True, robot=robot, realtime=realtime, perturbation=perturbation
    )
    pattern, sim, summary = write_logs(result, gen, backend, scenario, out)
    corr = np.array(result.log.correction)
    t = np.array(result.log.t)
    # ms into the cycle, 0 for 20 (a time on a cycle's boundary rounds to 0 or to 20 by floating point)
    phase = np.round(np.mod(t, 0.02) / 0.001).astype(int) % 20
    summary["correction_by_ms_into_cycle_m"] = [
        float(np.abs(corr[phase == k]).mean()) if np.any(phase == k) else None for k in range(20)
    ]
    write_summary(summary, out)
    plot_stepping(pattern, sim, out)
    return summary
