"""Command line: ``shortcycle walk | plan | experiment | campaign | gains | bench | robot | drive``.

Every flag, the scenario, the environment (``MUJOCO_GL``, ``DISPLAY`` for
``--view``) and the output folder are checked before any long computation; a
bad one is refused with one line on stderr naming it.

Exit status:

* 0: done (``experiment push-sweep`` and ``campaign`` too: their falls are what they
  measure);
* 1: the robot fell (``walk``, ``experiment stepping``, ``experiment push``);
* 2: bad input (a flag, the scenario, the environment, the output folder),
  refused before the run; argparse's own usage errors too;
* 3: the run failed otherwise (a failed generation, a file that could not be
  written half-way);
* 130: interrupted (Ctrl-C);
* 141: stdout was closed early (``| head``): the rest of the output is
  dropped quietly, as a program killed by SIGPIPE would report (128 + 13).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from shortcycle import cli_parser
from shortcycle.cli_checks import (
    EXIT_BROKEN_PIPE,
    EXIT_FAILED,
    EXIT_FELL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    MAX_BENCH_CYCLES,
    PLAN_OUTPUTS,
    WALK_OUTPUTS,
    check_mujoco_environment,
    check_zh,
    perturbation_of,
    preview_samples,
    realtime_of,
)
from shortcycle.cli_experiment import experiment_command
from shortcycle.cli_robot import robot_command, robot_of
from shortcycle.exceptions import GainTableRangeError, InputError, ShortcycleError
from shortcycle.output import (
    counted,
    out_folder,
    prepare_output,
    print_wrote,
    streamed_run,
    video_written,
)

if TYPE_CHECKING:
    from shortcycle.parameters import Parameters
    from shortcycle.robot.description import RobotDescription


# -- commands -------------------------------------------------------------------------------


def _cmd_gains(args: argparse.Namespace) -> int:
    from shortcycle.parameters import PreviewParameters
    from shortcycle.preview.table import load_gain_table

    params = PreviewParameters()
    check_zh(args.zh, params.zh_min, params.zh_max, params.zh_step)
    n = (
        params.n_main
        if args.preview is None
        else preview_samples(args.preview, params.dt, params.preview_main)
    )
    table = load_gain_table(params, progress=not args.json)
    gains = table.lookup(args.zh, n)
    if args.json:
        fields = {"zh": gains.zh, "dt": gains.dt, "r1": gains.r1, "r2": gains.r2}
        print(json.dumps({**fields, "Gx": gains.Gx.tolist(), "Gp": gains.Gp.tolist()}))
        return EXIT_OK
    print(
        f"Preview gains for zh = {gains.zh:.3f} m (T = {gains.dt} s, R1 = {gains.r1:g}, R2 = {gains.r2:g}, "
        f"g = {gains.gravity} m/s², N = {gains.n_preview})"
    )
    print("  Gx (ZMP error, Δq, Δq̇, Δq̈):")
    print("    " + "  ".join(f"{v:.6g}" for v in gains.Gx))
    print("  Gp(j), j = 1..N:")
    with np.printoptions(precision=5, linewidth=100):
        for start in range(0, gains.n_preview, 8):
            chunk = "  ".join(f"{v:11.5g}" for v in gains.Gp[start : start + 8])
            print(f"    {start + 1:4d}: {chunk}")
    return EXIT_OK


def _cmd_plan(args: argparse.Namespace) -> int:
    from shortcycle.scenario_library import builtin_scenarios
    from shortcycle.scenarios import load_scenario

    if args.list:
        _refuse_with_list(args)
        for name, scenario in builtin_scenarios().items():
            print(f"{name:15s} {scenario.description}")
        return EXIT_OK
    robot = robot_of(args.robot)
    params = robot.parameters()
    scenario = load_scenario(args.scenario or "forward", params.gait, robot)
    out = prepare_output(out_folder(args.out, "out/plan"), PLAN_OUTPUTS)
    summary = _run_plan(scenario, robot, params, whole_body=not args.cart_table, out=out)
    if "multibody_zmp_error_m" in summary:
        err, raw = summary["multibody_zmp_error_m"], summary["uncorrected_multibody_zmp_error_m"]
        zmp = (
            f"multibody ZMP error max {1e3 * err['max_x']:.1f} / {1e3 * err['max_y']:.1f} mm (x / y), "
            f"RMS {1e3 * err['rms_x']:.1f} / {1e3 * err['rms_y']:.1f} mm; "
            f"uncorrected RMS {1e3 * raw['rms_x']:.1f} / {1e3 * raw['rms_y']:.1f} mm"
        )
    else:
        err = summary["zmp_cart_error_m"]
        zmp = f"cart-table ZMP error max {1e3 * err['max_x']:.1f} / {1e3 * err['max_y']:.1f} mm (x / y)"
    print(
        f"{scenario.name}: {counted(summary['cycles'], 'cycle')}, {counted(summary['steps'], 'step')}, "
        f"{summary['distance_m']:.2f} m; "
        f"{zmp}; generation median {summary['generation_ms']['median']:.3f} ms"
    )
    print_wrote(out, PLAN_OUTPUTS)
    return EXIT_OK


def _refuse_with_list(args: argparse.Namespace) -> None:
    """``plan --list`` takes no scenario, --out or --cart-table."""
    given_flags = (
        (args.scenario, "scenario"),
        (args.out, "--out"),
        (args.cart_table, "--cart-table"),
        (args.robot, "--robot"),
    )
    for given, flag in given_flags:
        if given:
            raise InputError(flag, "does not go with --list, which only lists the built-in scenarios")


def _run_plan(
    scenario: Any, robot: RobotDescription, params: Parameters, whole_body: bool, out: Path
) -> dict[str, Any]:
    """Generate ``scenario`` (and, with the whole body, its uncorrected twin) and write it."""
    from dataclasses import replace

    from shortcycle.events import unprinted
    from shortcycle.generation.generator import PatternGenerator
    from shortcycle.planning import run_plan, write_plan
    from shortcycle.preview.table import load_gain_table

    table = load_gain_table(params.preview)
    generator = PatternGenerator(params, robot, table=table, whole_body=whole_body)
    run = run_plan(scenario, progress=True, generator=generator)
    uncorrected = None
    if whole_body:
        plain = replace(params, landing=replace(params.landing, adjust=False))
        twin = PatternGenerator(plain, robot, table=table, correction=False)
        with unprinted():  # the comparison's events are not the plan's
            uncorrected = run_plan(scenario, generator=twin)
    return write_plan(run, out, uncorrected)


def _cmd_walk(args: argparse.Namespace) -> int:
    from shortcycle.scenarios import load_scenario

    if args.view:
        for given, flag in (
            (args.out, "--out"),
            (args.no_video, "--no-video"),
            (args.realtime, "--realtime"),
            (args.worker, "--worker"),
        ):
            if given:
                raise InputError(flag, "does not go with --view, which replays the run and writes no files")
    check_mujoco_environment(view=args.view, video=not args.no_video)
    robot = robot_of(args.robot, meshes=args.view or not args.no_video)
    scenario = load_scenario(args.scenario, robot.parameters().gait, robot)
    realtime = realtime_of(args)
    perturbation = perturbation_of(args)
    from shortcycle.simulation.pushes import after_the_end, parse_push, push_profile

    pushes = tuple(parse_push(text) for text in args.push or ())
    late = after_the_end(pushes, scenario.name, scenario.duration)
    if late is not None:
        raise InputError("--push", late)
    if args.view:  # the run as walk would make it, with its pushes and its world
        return _view(scenario, robot, perturbation, push_profile(pushes) if pushes else None)
    skipped = {"walk.mp4"} if args.no_video else set()
    if realtime is None:
        skipped.add("realtime.png")
    writes = tuple(name for name in WALK_OUTPUTS if name not in skipped)
    out = prepare_output(out_folder(args.out, "out/walk"), writes)
    return _walk(
        scenario,
        out,
        writes,
        video=not args.no_video,
        robot=robot,
        realtime=realtime,
        perturbation=perturbation,
        pushes=pushes,
    )


def _walk(
    scenario: Any,
    out: Path,
    writes: tuple[str, ...],
    video: bool,
    robot: RobotDescription | None = None,
    realtime: Any = None,
    perturbation: Any = None,
    pushes: tuple[Any, ...] = (),
) -> int:
    """Simulate ``scenario``, write its files ``writes`` in ``out`` and report; EXIT_FELL if
    it fell."""
    from shortcycle.robot.robot_file import JVRC1
    from shortcycle.simulation.pushes import push_profile
    from shortcycle.walk_command import simulate, write_walk

    with streamed_run(out, writes):
        result, gen, backend = simulate(
            scenario,
            progress=True,
            robot=robot or JVRC1,
            realtime=realtime,
            stream_to=out,
            perturbation=perturbation,
            push=push_profile(pushes) if pushes else None,
        )
    extra = {"pushes": [{**vars(p), "force_n": p.force.tolist()} for p in pushes]}
    summary = write_walk(result, gen, backend, scenario, out, video=video, extra=extra)
    written = video_written(summary, "walk.mp4", out, video)
    zmp = summary["zmp_tracking_m"]
    outcome = f"FELL at {summary['fall_time_s']:.2f} s" if summary["fell"] else "no fall"
    misses = counted(summary["deadline_misses"], "deadline miss")
    print(
        f"{scenario.name}: {outcome}, "
        f"{summary['displacement_m']:.2f} m from the start ({summary['distance_walked_m']:.2f} m of pelvis "
        "path), ZMP tracking RMS "
        f"{1e3 * (zmp['rms_x'] or 0):.1f} / {1e3 * (zmp['rms_y'] or 0):.1f} mm, "
        + (
            _realtime_line(summary["realtime"])
            if summary.get("realtime")
            else f"{summary['real_time_factor']:.1f}x real time, {misses}"
        )
    )
    skipped = set() if written else {"walk.mp4"}
    if realtime is None:
        skipped.add("realtime.png")
    print_wrote(out, [n for n in WALK_OUTPUTS if n not in skipped])
    if summary.get("stop_reason"):
        print(f"shortcycle: error: the run stopped early: {summary['stop_reason']}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_FELL if summary["fell"] else EXIT_OK


def _realtime_line(figures: dict[str, Any]) -> str:
    """The real-time figures of a run, in one line."""
    period, latency = figures["loop_period_ms"], figures["command_latency_ms"]["median"]
    command = "" if latency is None else f", command latency median {latency:.0f} ms"
    return (
        f"in real time (wall / simulated {figures.get('wall_over_simulated', 0.0):.3f}): control period p99 "
        f"{period['p99']:.2f} ms, {figures['late_generations']} of {figures['cycles']} generations late"
        f"{command}"
    )


def _view(scenario: Any, robot: RobotDescription, perturbation: Any = None, push: Any = None) -> int:
    import mujoco.viewer

    from shortcycle.simulation.environment import keep_log_off_disk
    from shortcycle.walk_command import simulate

    print("shortcycle: simulating, then replaying in the viewer", file=sys.stderr)
    result, gen, backend = simulate(
        scenario, progress=True, robot=robot, perturbation=perturbation, push=push
    )
    keep_log_off_disk()
    with mujoco.viewer.launch_passive(backend.model, backend.data) as viewer:
        names = gen.robot.joint_names
        for base, joints in zip(result.log.base, result.log.joints, strict=True):
            backend.data.qpos[:7] = base
            for i, name in enumerate(names):
                backend.data.qpos[backend.model.joint(name).qposadr[0]] = joints[i]
            mujoco.mj_kinematics(backend.model, backend.data)
            viewer.sync()
            if not viewer.is_running():
                break
    return EXIT_OK


def _cmd_bench(args: argparse.Namespace) -> int:
    from shortcycle.bench import format_bench, run_bench
    from shortcycle.scenarios import load_scenario

    if not 1 <= args.cycles <= MAX_BENCH_CYCLES:
        raise InputError("--cycles", f"must be in [1, {MAX_BENCH_CYCLES}], got {args.cycles}")
    robot = robot_of(args.robot)
    params = robot.parameters()
    result = run_bench(args.cycles, scenario=load_scenario(args.scenario, params.gait, robot), robot=robot)
    print(json.dumps(result, indent=2) if args.json else format_bench(result))
    return EXIT_OK


def _cmd_drive(args: argparse.Namespace) -> int:
    from shortcycle.cli_drive import drive_command

    check_mujoco_environment(view=False)
    return drive_command(args)


def _cmd_campaign(args: argparse.Namespace) -> int:
    from shortcycle.cli_campaign import campaign_command

    check_mujoco_environment(view=False)
    return campaign_command(args)


# -- parser and entry point -----------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``shortcycle`` command."""
    return cli_parser.build_parser(
        {
            "gains": _cmd_gains,
            "plan": _cmd_plan,
            "walk": _cmd_walk,
            "experiment": experiment_command,
            "bench": _cmd_bench,
            "robot": robot_command,
            "drive": _cmd_drive,
            "campaign": _cmd_campaign,
        }
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``shortcycle`` command; returns the exit status (see the module doc)."""
    if not os.environ.get("MUJOCO_GL", "").strip():  # unset or empty: offscreen rendering
        os.environ["MUJOCO_GL"] = "egl"  # (before anything imports mujoco)
    logging.basicConfig(level=logging.WARNING, format="shortcycle: %(message)s")
    try:
        status = _run(argv)
        sys.stdout.flush()
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt:
        print("shortcycle: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return status


def _run(argv: Sequence[str] | None) -> int:
    """Parse and run one command; errors become one line on stderr and an exit status."""
    try:
        args, extra = build_parser().parse_known_args(
            _values_joined(sys.argv[1:] if argv is None else list(argv))
        )
        if extra:  # as parse_args, but with the usage of the command given
            args.command_parser.error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as exc:  # argparse: --help, --version, usage errors (already printed)
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    try:
        return int(args.func(args))
    except BrokenPipeError:
        raise
    except (InputError, GainTableRangeError) as exc:
        return _report(exc, EXIT_USAGE)
    except (ShortcycleError, OSError) as exc:
        return _report(exc, EXIT_FAILED)


#: Flags whose value may begin with a minus sign (a time, a direction).
_SIGNED_VALUES = ("--push",)


def _values_joined(argv: list[str]) -> list[str]:
    """``--push -1:10:90`` as ``--push=-1:10:90``: argparse takes a word beginning with ``-``
    for a flag, and would answer with its usage instead of the value's own message."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        word = argv[i]
        following = argv[i + 1] if i + 1 < len(argv) else None
        if (
            word in _SIGNED_VALUES
            and following is not None
            and following[:1] == "-"
            and (following[1:2].isdigit() or following[1:2] == ".")
        ):
            out.append(f"{word}={following}")
            i += 2
            continue
        out.append(word)
        i += 1
    return out


def _report(exc: Exception, status: int) -> int:
    print(f"shortcycle: error: {exc}", file=sys.stderr)
    return status


def _silence_stdout() -> None:
    """Point stdout at the null device, so that the interpreter's last flush of the output
    nobody reads any more cannot fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout without a file descriptor (io.UnsupportedOperation)
        sys.stdout = open(os.devnull, "w")


if __name__ == "__main__":
    sys.exit(main())
