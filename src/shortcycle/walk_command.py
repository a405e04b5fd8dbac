"""``shortcycle walk``: the closed loop (:mod:`shortcycle.closed_loop`) on JVRC-1 in MuJoCo,
with logs, plots and video."""

from __future__ import annotations

import math
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from shortcycle.closed_loop import PushProfile, WalkingController, WalkResult
from shortcycle.closed_loop.realtime import RealtimeOptions
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.pattern import write_csv
from shortcycle.output import finished, write_summary
from shortcycle.preview.table import GainTable, load_gain_table
from shortcycle.robot.description import RobotDescription
from shortcycle.robot.robot_file import JVRC1
from shortcycle.scenarios import Scenario
from shortcycle.simulation.perturbation import Perturbation

Array = NDArray[np.float64]


def simulate(
    scenario: Scenario,
    push: PushProfile | None = None,
    adjust: bool = True,
    k1: float = 1e-3,
    table: GainTable | None = None,
    progress: bool = False,
    visual_meshes: str | None = None,
    zmp_tolerance: float | None = None,
    tilt_term: bool = True,
    robot: RobotDescription = JVRC1,
    realtime: RealtimeOptions | None = None,
    stream_to: Path | None = None,
    perturbation: Perturbation | None = None,
    quicken: bool | None = None,
) -> tuple[WalkResult, PatternGenerator, Any]:
    """Run a scenario in closed loop on the simulated ``robot`` (with its gait parameters).

    Args:
        zmp_tolerance: ptor of the foot placement adjustment [m] (default: the generator's, 0.02).
        tilt_term: Let the adjustment see the IMU-measured tipping of the robot
            (:class:`WalkingController`); False for the paper's adjustment alone.
        realtime: Run in real time (:mod:`shortcycle.closed_loop.realtime`); None: lock-step.
        stream_to: Stream ``pattern.csv`` and ``sim.csv`` into this folder as the run goes
            (see :meth:`WalkingController.run`).
        perturbation: How the simulated world differs from the model
            (:mod:`shortcycle.simulation.perturbation`); None: it does not.
        quicken: The step timing adjustment on or off
            (:mod:`shortcycle.generation.step_timing`); None: the robot's (on by default).

    Returns:
        The result, the generator (for its events) and the backend.
    """
    controller = walk_controller(
        adjust, k1, table, visual_meshes, zmp_tolerance, tilt_term, robot, perturbation, quicken
    )
    return run_controller(controller, scenario, push, progress, realtime, stream_to)


def walk_controller(
    adjust: bool = True,
    k1: float = 1e-3,
    table: GainTable | None = None,
    visual_meshes: str | None = None,
    zmp_tolerance: float | None = None,
    tilt_term: bool = True,
    robot: RobotDescription = JVRC1,
    perturbation: Perturbation | None = None,
    quicken: bool | None = None,
) -> WalkingController:
    """The closed loop of :func:`simulate`: the generator with ``robot``'s parameters, the
    MuJoCo backend and the controller."""
    from dataclasses import replace

    from shortcycle.simulation.mujoco_backend import MujocoBackend

    base = robot.parameters()
    tolerance = base.landing.zmp_tolerance if zmp_tolerance is None else zmp_tolerance
    quick = base.landing.quicken if quicken is None else quicken
    landing = replace(base.landing, adjust=adjust, zmp_tolerance=tolerance, quicken=quick)
    params = replace(base, landing=landing)
    gen = PatternGenerator(params, robot, table=table or load_gain_table(params.preview))
    backend = MujocoBackend(
        robot, joint_names=gen.robot.joint_names, visual_meshes=visual_meshes, perturbation=perturbation
    )
    return WalkingController(gen, backend, k1=k1, tilt_term=tilt_term)


def run_controller(
    controller: WalkingController,
    scenario: Scenario,
    push: PushProfile | None = None,
    progress: bool = False,
    realtime: RealtimeOptions | None = None,
    stream_to: Path | None = None,
) -> tuple[WalkResult, PatternGenerator, Any]:
    """Run ``controller`` through ``scenario`` (with a progress bar if ``progress``)."""
    from tqdm import tqdm

    gen, backend = controller.gen, controller.backend
    bar = tqdm(
        total=round(scenario.duration, 2),
        unit="sim s",
        desc=scenario.name,
        disable=None if progress else True,  # None: on a terminal only
        file=sys.stderr,
        bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]",
    )
    last = [0.0]

    def advance(t: float) -> None:
        t = min(t, float(bar.total))
        bar.update(t - last[0])
        last[0] = t

    result = controller.run(scenario, push=push, progress=advance, realtime=realtime, stream_to=stream_to)
    bar.close()
    return result, gen, backend


def walk_summary(
    result: WalkResult, gen: PatternGenerator, backend: Any, scenario: Scenario
) -> dict[str, Any]:
    """Figures of a closed-loop run for ``summary.json`` (from the log's figures, which cover
    the whole run, streamed or not)."""
    figures = result.log.figures
    whole = figures.summary()
    gen_ms = np.array(result.generation_ms)
    return {
        "scenario": {
            "name": scenario.name,
            "description": scenario.description,
            "duration_s": scenario.duration,
        },
        "robot": gen.robot.name,
        "fell": result.fell,
        "fall_time_s": result.fall_time,
        "distance_walked_m": whole["distance_walked_m"],
        "displacement_m": whole["displacement_m"],
        "simulated_s": result.sim_time,
        "wall_s": result.wall_time,
        "real_time_factor": result.sim_time / result.wall_time if result.wall_time > 0 else math.inf,
        "step_wall_us": 1e6 * result.wall_time / max(1, figures.rows),
        "mj_step_us": backend.bare_step_us() if hasattr(backend, "bare_step_us") else None,
        "deadline_misses": result.deadline_misses,
        "failed_generations": result.failed_generations,
        "failure_reasons": result.failures,
        "stop_reason": result.stop_reason,
        "generation_ms": {
            "median": float(np.median(gen_ms)) if gen_ms.size else None,
            "p99": float(np.percentile(gen_ms, 99)) if gen_ms.size else None,
            "max": float(gen_ms.max()) if gen_ms.size else None,
        },
        "zmp_tracking_m": whole["zmp_tracking_m"],
        "torso_correction_m": whole["torso_correction_m"],
        "realtime": _realtime_summary(result),
        "perturbation": backend.perturbation.changed() if hasattr(backend, "perturbation") else {},
        "mujoco_warnings": backend.warning_counts(),
        "torque_limits": backend.torque_limit_report() if hasattr(backend, "torque_limit_report") else None,
        "events": [asdict(e) for e in gen.events],
    }


def _realtime_summary(result: WalkResult) -> dict[str, Any] | None:
    """The real-time figures for ``summary.json`` (without the per-period lists), or None for
    a lock-step run."""
    if result.realtime is None:
        return None
    figures = {k: v for k, v in result.realtime.items() if not isinstance(v, list)}
    if result.sim_time:  # the paced periods only: before the clock starts nothing is paced
        figures["wall_over_simulated"] = figures.get("paced_s", result.wall_time) / result.sim_time
    return figures


def write_logs(
    result: WalkResult, gen: PatternGenerator, backend: Any, scenario: Scenario, out: Path
) -> tuple[dict[str, Array | list[str]], dict[str, Array | list[str]], dict[str, Any]]:
    """Write ``pattern.csv`` and ``sim.csv`` into ``out`` (a run streamed into ``out`` has
    written them already; their columns are then the samples their streams kept, every k-th
    row for at most :data:`~shortcycle.generation.pattern.SAMPLE_ROWS`); return their
    columns and the summary."""
    out.mkdir(parents=True, exist_ok=True)
    pattern_stream, log_stream = result.pattern.stream, result.log.stream
    if pattern_stream is not None and log_stream is not None:
        return pattern_stream.sample, log_stream.sample, walk_summary(result, gen, backend, scenario)
    pattern = result.pattern.columns()
    sim = result.log.columns(gen.robot.joint_names)
    write_csv(out / "pattern.csv", pattern)
    write_csv(out / "sim.csv", sim)
    return pattern, sim, walk_summary(result, gen, backend, scenario)


def write_walk(
    result: WalkResult,
    gen: PatternGenerator,
    backend: Any,
    scenario: Scenario,
    out: Path,
    video: bool,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Write ``pattern.csv``, ``sim.csv``, ``summary.json`` (with ``extra`` fields), the
    plots and (if asked and possible) ``walk.mp4`` into ``out``."""
    from shortcycle.plotting import plot_walk

    pattern, sim_columns, summary = write_logs(result, gen, backend, scenario, out)
    summary.update(extra or {})
    summary["video"] = None
    write_summary(summary, out)  # first: a Ctrl-C during the figures or the video keeps it
    plot_walk(pattern, sim_columns, out)
    if result.realtime is not None:
        from shortcycle.plotting import plot_realtime

        plot_realtime(result.realtime, out / "realtime.png")
    if video:
        summary["video"] = write_video(result, gen, out, sim=sim_columns, pattern=pattern)
        write_summary(summary, out)
    return summary


def write_video(
    result: WalkResult,
    gen: PatternGenerator,
    out: Path,
    name: str = "walk.mp4",
    sim: dict[str, Array | list[str]] | None = None,
    pattern: dict[str, Array | list[str]] | None = None,
) -> str:
    """Render the simulated run offscreen into ``out / name`` (from ``sim``, the columns of
    ``sim.csv``, if given, else from the run's log), with the overlays of
    :mod:`shortcycle.simulation.overlays` when ``pattern`` and ``sim`` are given; says why
    where no renderer works."""
    from shortcycle.simulation.scene import build_scene, see_through_feet
    from shortcycle.simulation.video import render_video, renderer_available

    ok, why = renderer_available()
    if not ok:
        print(f"shortcycle: no video: {why}; everything else is written", file=sys.stderr)
        return f"not written: {why}"
    model = build_scene(gen.robot, visual_meshes=gen.robot.meshes_root)
    see_through_feet(model)  # the ZMP and CoM markers are under the soles
    if sim is None:
        t, base, joints = np.array(result.log.t), np.array(result.log.base), np.array(result.log.joints)
    else:
        t = np.asarray(sim["t"])
        base = np.column_stack([sim[f"base_{a}"] for a in ("x", "y", "z", "qw", "qx", "qy", "qz")])
        joints = np.column_stack([sim[f"q_{name}"] for name in gen.robot.joint_names])
    qpos = np.zeros((t.shape[0], model.nq))
    qpos[:, :7] = base
    for i, joint in enumerate(gen.robot.joint_names):
        qpos[:, model.joint(joint).qposadr[0]] = joints[:, i]
    overlay = None
    if sim is not None and pattern is not None:
        from shortcycle.simulation.overlays import overlay_markers

        half = gen.robot.sole_half_size
        p_cols: Any = pattern
        s_cols: Any = sim

        def overlay(time_s: float) -> list[Any]:
            return overlay_markers(p_cols, s_cols, time_s, half)

    with finished(out / name) as part:  # an interrupted video leaves no broken file
        frames = render_video(model, qpos, t, part, overlay=overlay)
    return f"{name}, {frames} frames"
