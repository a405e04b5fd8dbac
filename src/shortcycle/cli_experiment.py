"""``shortcycle experiment NAME``: the paper's experiments (sudden change, stepping, push,
push sweep), their flags checked before any run."""

from __future__ import annotations

import argparse
from pathlib import Path

from shortcycle.cli_checks import (
    EXIT_FELL,
    EXIT_OK,
    EXPERIMENT_FLAGS,
    EXPERIMENT_OUTPUTS,
    check_mujoco_environment,
    check_range,
    perturbation_of,
    realtime_of,
)
from shortcycle.cli_robot import robot_of
from shortcycle.exceptions import InputError
from shortcycle.output import counted, out_folder, prepare_output, print_wrote, video_written
from shortcycle.parameters import MAX_IMPULSE, MAX_PTOR
from shortcycle.robot.description import RobotDescription


def experiment_out(args: argparse.Namespace) -> Path:
    """The output folder of an experiment: ``--out``, or ``out/<experiment name>``."""
    return out_folder(args.out, Path("out") / args.name)


def check_experiment_flags(args: argparse.Namespace) -> None:
    """Refuse flags the experiment does not read, and out-of-range numbers."""
    allowed = EXPERIMENT_FLAGS[args.name]
    for flag in ("impulse", "ptor", "no_adjust", "no_tilt", "video", "realtime", "worker", "perturb"):
        value = getattr(args, flag)
        if value not in (None, False) and flag not in allowed:
            if flag in ("realtime", "worker", "perturb"):
                raise InputError(
                    "--" + flag,
                    f"does not apply to experiment {args.name}: it runs the "
                    "generator alone, without a control loop or a simulated world",
                )
            users = [name for name, flags in EXPERIMENT_FLAGS.items() if flag in flags]
            raise InputError(
                "--" + flag.replace("_", "-"),
                f"does not apply to experiment {args.name} (only to {' and '.join(users)})",
            )
    if getattr(args, "no_adjust", False) and args.no_tilt:  # the tilt term is the adjustment's
        tilt = "does not apply with --no-adjust: it sets the foot placement adjustment"
        raise InputError("--no-tilt", tilt)
    if args.impulse is not None:
        check_range("--impulse", args.impulse, 0.0, MAX_IMPULSE, "N s")
    if args.ptor is not None:
        check_range("--ptor", args.ptor, 0.0, MAX_PTOR, "m", low_open=True)
    perturbation_of(args)  # refused now if malformed


def experiment_command(args: argparse.Namespace) -> int:
    check_experiment_flags(args)
    if args.name != "sudden-change":
        check_mujoco_environment(view=False, video=bool(getattr(args, "video", False)))
    outputs = EXPERIMENT_OUTPUTS[args.name]
    writes = tuple(name for name in outputs if name != "push.mp4" or args.video)
    robot = robot_of(args.robot, meshes=args.name == "push" and bool(args.video))  # before --out changes
    if args.name == "push-sweep":
        _check_sweep_folder(args, experiment_out(args))
    out = prepare_output(experiment_out(args), writes)
    run = {
        "sudden-change": _sudden_change,
        "stepping": _stepping,
        "push": _push,
        "push-sweep": _push_sweep,
    }[args.name]
    return run(args, out, robot)


def _sudden_change(args: argparse.Namespace, out: Path, robot: RobotDescription) -> int:
    from shortcycle.experiments.sudden_change import write_sudden_change

    summary = write_sudden_change(out, adjust=not args.no_adjust, robot=robot)
    err = summary["zmp_error_after_change_m"]
    print(
        f"sudden-change ({'without' if args.no_adjust else 'with'} adjustment): "
        "ZMP error after the change "
        f"max {1e3 * err['max_x']:.1f} mm in x, {counted(summary['adjustments'], 'adjustment')}"
    )
    print_wrote(out, EXPERIMENT_OUTPUTS["sudden-change"])
    return EXIT_OK


def _stepping(args: argparse.Namespace, out: Path, robot: RobotDescription) -> int:
    from shortcycle.experiments.stepping import run_stepping

    summary = run_stepping(out, robot, realtime=realtime_of(args), perturbation=perturbation_of(args))
    zmp = summary["zmp_tracking_m"]
    print(
        f"stepping: {'FELL' if summary['fell'] else 'no fall'}, ZMP tracking RMS "
        f"{1e3 * zmp['rms_x']:.1f} / {1e3 * zmp['rms_y']:.1f} mm (x / y)"
    )
    print_wrote(out, EXPERIMENT_OUTPUTS["stepping"])
    return EXIT_FELL if summary["fell"] else EXIT_OK


def _push(args: argparse.Namespace, out: Path, robot: RobotDescription) -> int:
    from shortcycle.experiments.push import run_push

    impulse = robot.push_impulse if args.impulse is None else args.impulse + 0.0  # -0 is 0
    summary = run_push(
        out,
        impulse=impulse,
        adjust=not args.no_adjust,
        ptor=args.ptor,
        tilt_term=not args.no_tilt,
        video=args.video,
        robot=robot,
        realtime=realtime_of(args),
        perturbation=perturbation_of(args),
    )
    video = video_written(summary, "push.mp4", out, bool(args.video))
    outcome = f"FELL at {summary['fall_time_s']:.2f} s" if summary["fell"] else "survived"
    print(
        f"push of {impulse:g} N s backwards ({'without' if args.no_adjust else 'with'} adjustment): "
        f"{outcome}, {counted(summary['adjustments'], 'adjustment')}"
    )
    print_wrote(out, [n for n in EXPERIMENT_OUTPUTS["push"] if n != "push.mp4" or video])
    return EXIT_FELL if summary["fell"] else EXIT_OK


def _check_sweep_folder(args: argparse.Namespace, out: Path) -> None:
    """Refuse now, before anything in ``out`` changes, a folder holding another setup's runs
    (as ``campaign`` does: the sweep is its built-in campaign)."""
    from shortcycle.campaign.runner import refuse_other_runs
    from shortcycle.experiments.push import sweep_campaign

    campaign = sweep_campaign(
        args.robot or "jvrc1", args.ptor, not args.no_tilt, perturbation_of(args), realtime_of(args)
    )
    refuse_other_runs(out, campaign)


def _push_sweep(args: argparse.Namespace, out: Path, robot: RobotDescription) -> int:
    from shortcycle.experiments.push import run_sweep

    realtime = realtime_of(args)
    run_sweep(
        out,
        ptor=args.ptor,
        tilt_term=not args.no_tilt,
        robot=args.robot or "jvrc1",
        realtime=realtime,
        jobs=1 if realtime is not None else None,  # one run at a time: each paces a loop and a generator
        perturbation=perturbation_of(args),
    )
    print((out / "sweep.md").read_text(), end="")
    print_wrote(out, EXPERIMENT_OUTPUTS["push-sweep"])
    return EXIT_OK
