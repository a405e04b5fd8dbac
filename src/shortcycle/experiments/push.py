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

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from shortcycle import scenario_library
from shortcycle.closed_loop.realtime import RealtimeOptions
from shortcycle.output import write_summary
from shortcycle.preview.table import GainTable
from shortcycle.robot.description import RobotDescription
from shortcycle.robot.robot_file import JVRC1, load_robot
from shortcycle.scenarios import Scenario
from shortcycle.simulation.perturbation import Perturbation
from shortcycle.simulation.pushes import acting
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


def stepping_scenario(duration: float = DURATION, robot: RobotDescription = JVRC1) -> Scenario:
    """Stepping in place for the whole run, with ``robot``'s gait (the ``stepping`` scenario)."""
    return scenario_library.stepping_scenario(robot.parameters().gait, duration)


def push_profile(impulse: float, direction: Array):
    """Force [N] of a push of ``impulse`` [N s] over PUSH_DURATION from PUSH_TIME."""
    force = impulse / PUSH_DURATION * direction

    def profile(t: float) -> Array:
        return force if acting(t, PUSH_TIME, PUSH_DURATION) else np.zeros(3)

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
    summary["video"] = None
    write_summary(summary, out)  # first: a Ctrl-C during the video keeps it
    if video:
        summary["video"] = write_video(result, gen, out, "push.mp4", sim=sim, pattern=pattern)
        write_summary(summary, out)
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


#: The sweep's directions in the world [deg] (0 = +x, the robot's front), as
#: ``campaigns/push-sweep.toml`` has them.
SWEEP_DIRECTIONS_DEG = {"backward": 180.0, "forward": 0.0, "sideways": 90.0}


def sweep_campaign(
    robot: str = "jvrc1",
    ptor: float | None = None,
    tilt_term: bool = True,
    perturbation: Perturbation | None = None,
    realtime: RealtimeOptions | None = None,
) -> Any:
    """The built-in campaign ``push-sweep`` on ``robot`` with the sweep's options."""
    from shortcycle.campaign.spec import builtin_campaigns, parse_campaign
    from shortcycle.tomlfile import read_toml

    path = builtin_campaigns()["push-sweep"]
    data = read_toml(path)
    data["robot"] = robot
    grid = data["grid"]
    grid["tilt"] = [tilt_term]
    if ptor is not None:
        grid["ptor"] = [ptor]
    if perturbation is not None and perturbation.changed():
        grid["perturb"] = [",".join(f"{k}={v!r}" for k, v in perturbation.changed().items())]
    if realtime is not None:
        data["realtime"] = realtime.worker
    return parse_campaign(data, "push-sweep", path.parent, robot_given=True)


def run_sweep(
    out: Path,
    ptor: float | None = None,
    tilt_term: bool = True,
    jobs: int | None = None,
    robot: str = "jvrc1",
    realtime: RealtimeOptions | None = None,
    perturbation: Perturbation | None = None,
) -> dict[str, Any]:
    """The largest impulses survived with and without adjustment, as a table and a plot,
    for ``robot`` (a built-in name or a robot file): the campaign ``push-sweep``
    (:func:`sweep_campaign`), on ``jobs`` processes (default: one per core), with its
    ``runs.csv`` in ``out``; resumed from it if an earlier sweep was interrupted.
    """
    from shortcycle.campaign.launch import launch
    from shortcycle.campaign.report import point_result
    from shortcycle.plotting import plot_sweep

    campaign = sweep_campaign(robot, ptor, tilt_term, perturbation, realtime)
    out.mkdir(parents=True, exist_ok=True)
    done = launch(campaign, out, jobs)
    names = {f"{PUSH_TIME:g}:0:{deg:g}": name for name, deg in SWEEP_DIRECTIONS_DEG.items()}
    found = {}
    for state in done.states:
        result = point_result(campaign, state)
        found[(names[result["push"]], result["adjust"])] = result["largest_survived"]
    rows: dict[str, dict[str, float]] = {}
    for name in SWEEP_DIRECTIONS_DEG:
        with_adj, without = found[(name, True)], found[(name, False)]
        rows[name] = {
            "with_adjustment_Ns": with_adj,
            "without_adjustment_Ns": without,
            "ratio": with_adj / without if without > 0.0 else float("inf"),
        }
    assert campaign.bisect is not None
    summary = {
        "robot": load_robot(robot).name,
        "push_time_s": PUSH_TIME,
        "push_duration_s": PUSH_DURATION,
        "resolution_Ns": campaign.bisect.tolerance,
        "ptor_m": 0.02 if ptor is None else ptor,
        "tilt_term": tilt_term,
        "realtime": realtime is not None,
        "perturbation": {} if perturbation is None else perturbation.changed(),
        "largest_survived": rows,
        "runs": sum(len(s.rows) for s in done.states),
        "wall_s": done.wall_s,
        "machine_hours": sum(float(r["wall_s"]) for s in done.states for r in s.rows) / 3600.0,
    }
    write_summary(summary, out)
    lines = ["| direction | with adjustment [N s] | without [N s] | ratio |", "| --- | --- | --- | --- |"]
    lines += [
        f"| {k} | {v['with_adjustment_Ns']:.1f} | {v['without_adjustment_Ns']:.1f} | {v['ratio']:.2f} |"
        for k, v in rows.items()
    ]
    (out / "sweep.md").write_text("\n".join(lines) + "\n")
    plot_sweep(rows, out / "sweep.png")
    return summary
