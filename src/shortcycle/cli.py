"""Command line: ``shortcycle gains | plan``."""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from shortcycle.exceptions import GainTableRangeError, InputError, ShortcycleError


def _cmd_gains(args: argparse.Namespace) -> int:
    from shortcycle.parameters import PreviewParameters
    from shortcycle.preview.table import load_gain_table

    params = PreviewParameters()
    n = params.n_main if args.preview is None else round(args.preview / params.dt)
    if not 0 < n <= params.n_main:
        raise InputError("--preview", f"must be in (0, {params.preview_main}] s")
    table = load_gain_table(params, progress=not args.json)
    gains = table.lookup(args.zh, n)
    if args.json:
        print(
            json.dumps(
                {
                    "zh": gains.zh,
                    "dt": gains.dt,
                    "r1": gains.r1,
                    "r2": gains.r2,
                    "Gx": gains.Gx.tolist(),
                    "Gp": gains.Gp.tolist(),
                }
            )
        )
        return 0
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
    return 0


def _cmd_plan(args: argparse.Namespace) -> int:
    from shortcycle.planning import run_plan, write_plan
    from shortcycle.scenarios import builtin_scenarios, load_scenario

    if args.list:
        for name, scenario in builtin_scenarios().items():
            print(f"{name:15s} {scenario.description}")
        return 0
    from shortcycle.generation.generator import PatternGenerator
    from shortcycle.preview.table import load_gain_table

    scenario = load_scenario(args.scenario)
    table = load_gain_table()
    whole_body = not args.cart_table
    run = run_plan(scenario, progress=True, generator=PatternGenerator(table=table, whole_body=whole_body))
    uncorrected = None
    if whole_body:
        from dataclasses import replace

        from shortcycle.parameters import Parameters

        plain = Parameters()
        plain = replace(plain, landing=replace(plain.landing, adjust=False))
        uncorrected = run_plan(scenario, generator=PatternGenerator(plain, table=table, correction=False))
    summary = write_plan(run, Path(args.out), uncorrected)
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
        f"{scenario.name}: {summary['cycles']} cycles, {summary['steps']} steps, "
        f"{summary['distance_m']:.2f} m; "
        f"{zmp}; generation median {summary['generation_ms']['median']:.3f} ms"
    )
    print(f"wrote {args.out}/pattern.csv, summary.json, pattern.png")
    return 0


def _cmd_experiment(args: argparse.Namespace) -> int:
    from shortcycle.experiments.sudden_change import write_sudden_change

    out = Path(args.out)
    if args.ptor is not None and not (math.isfinite(args.ptor) and args.ptor > 0.0):
        raise InputError("--ptor", f"must be a positive number of metres, got {args.ptor}")
    if args.name == "stepping":
        from shortcycle.experiments.stepping import run_stepping

        summary = run_stepping(out)
        zmp = summary["zmp_tracking_m"]
        print(
            f"stepping: {'FELL' if summary['fell'] else 'no fall'}, ZMP tracking RMS "
            f"{1e3 * zmp['rms_x']:.1f} / {1e3 * zmp['rms_y']:.1f} mm (x / y)"
        )
        print(
            f"wrote {out}/pattern.csv, sim.csv, summary.json, fig5_zmp_torso.png, fig6_torso_correction.png"
        )
        return 1 if summary["fell"] else 0
    if args.name == "push":
        from shortcycle.experiments.push import DEFAULT_IMPULSE, run_push

        impulse = DEFAULT_IMPULSE if args.impulse is None else args.impulse
        if not impulse >= 0.0:
            raise InputError("--impulse", f"must be a non-negative number of N s, got {impulse}")
        summary = run_push(
            out,
            impulse=impulse,
            adjust=not args.no_adjust,
            ptor=args.ptor,
            tilt_term=not args.no_tilt,
            video=args.video,
        )
        outcome = f"FELL at {summary['fall_time_s']:.2f} s" if summary["fell"] else "survived"
        print(
            f"push of {impulse:g} N s backwards ({'without' if args.no_adjust else 'with'} adjustment): "
            f"{outcome}, {summary['adjustments']} adjustments"
        )
        print(
            f"wrote {out}/pattern.csv, sim.csv, summary.json, push.png" + (", push.mp4" if args.video else "")
        )
        return 0
    if args.name == "push-sweep":
        from shortcycle.experiments.push import run_sweep

        summary = run_sweep(out, ptor=args.ptor, tilt_term=not args.no_tilt)
        print((out / "sweep.md").read_text(), end="")
        print(f"wrote {out}/summary.json, sweep.md, sweep.png")
        return 0
    summary = write_sudden_change(out, adjust=not args.no_adjust)
    err = summary["zmp_error_after_change_m"]
    print(
        f"sudden-change ({'without' if args.no_adjust else 'with'} adjustment): "
        "ZMP error after the change "
        f"max {1e3 * err['max_x']:.1f} mm in x, {summary['adjustments']} adjustments"
    )
    print(f"wrote {out}/pattern.csv, summary.json, sudden_change.png")
    return 0


def _cmd_walk(args: argparse.Namespace) -> int:
    from shortcycle.scenarios import load_scenario
    from shortcycle.walk import simulate, write_walk

    scenario = load_scenario(args.scenario)
    if args.view:
        return _view(scenario)
    result, gen, backend = simulate(scenario, progress=True)
    summary = write_walk(result, gen, backend, scenario, Path(args.out), video=not args.no_video)
    zmp = summary["zmp_tracking_m"]
    outcome = f"FELL at {summary['fall_time_s']:.2f} s" if summary["fell"] else "no fall"
    print(
        f"{scenario.name}: {outcome}, "
        f"{summary['distance_walked_m']:.2f} m walked, ZMP tracking RMS "
        f"{1e3 * (zmp['rms_x'] or 0):.1f} / {1e3 * (zmp['rms_y'] or 0):.1f} mm, "
        f"{summary['real_time_factor']:.1f}x real time, {summary['deadline_misses']} deadline misses"
    )
    print(
        f"wrote {args.out}/pattern.csv, sim.csv, summary.json, zmp.png, torso.png, feet.png"
        + (", walk.mp4" if (summary.get("video") or "").startswith("walk.mp4") else "")
    )
    return 1 if summary["fell"] else 0


def _view(scenario: object) -> int:
    import os

    if not os.environ.get("DISPLAY") and sys.platform.startswith("linux"):
        print(
            "shortcycle: --view needs a display (DISPLAY is not set); run without --view for the files",
            file=sys.stderr,
        )
        return 2
    import mujoco.viewer

    from shortcycle.walk import simulate

    print("shortcycle: simulating, then replaying in the viewer", file=sys.stderr)
    result, gen, backend = simulate(scenario, progress=True)  # type: ignore[arg-type]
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
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from shortcycle.bench import format_bench, run_bench

    if args.cycles < 1:
        raise InputError("--cycles", "must be at least 1")
    result = run_bench(args.cycles)
    print(json.dumps(result, indent=2) if args.json else format_bench(result))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``shortcycle`` command."""
    parser = argparse.ArgumentParser(prog="shortcycle", description="Short-cycle walking pattern generation.")
    sub = parser.add_subparsers(dest="command", required=True)

    gains = sub.add_parser("gains", help="print the preview gains for one CoM height")
    gains.add_argument("--zh", type=float, required=True, help="CoM height above the ZMP plane [m]")
    gains.add_argument("--preview", type=float, default=None, help="preview length [s] (default 1.6)")
    gains.add_argument("--json", action="store_true", help="print JSON")
    gains.set_defaults(func=_cmd_gains)

    plan = sub.add_parser("plan", help="run the generator alone (no physics) through a scenario")
    plan.add_argument(
        "scenario", nargs="?", default="forward", help="built-in name or TOML file (default: forward)"
    )
    plan.add_argument("--out", default="out/plan", help="output directory (default: out/plan)")
    plan.add_argument("--list", action="store_true", help="list the built-in scenarios")
    plan.add_argument(
        "--cart-table", action="store_true", help="cart-table model only (no whole-body correction)"
    )
    plan.set_defaults(func=_cmd_plan)

    walk = sub.add_parser("walk", help="walk JVRC-1 in MuJoCo in closed loop (the main job)")
    walk.add_argument(
        "scenario", nargs="?", default="walk-tour", help="built-in name or TOML file (default: walk-tour)"
    )
    walk.add_argument("--out", default="out/walk", help="output directory (default: out/walk)")
    walk.add_argument("--no-video", action="store_true", help="do not render walk.mp4")
    walk.add_argument("--view", action="store_true", help="replay in MuJoCo's viewer (needs a display)")
    walk.set_defaults(func=_cmd_walk)

    experiment = sub.add_parser("experiment", help="run an experiment of the paper")
    experiment.add_argument(
        "name", choices=["sudden-change", "stepping", "push", "push-sweep"], help="which experiment"
    )
    experiment.add_argument("--impulse", type=float, default=None, help="push impulse [N s] (push)")
    experiment.add_argument(
        "--ptor",
        type=float,
        default=None,
        help="ZMP tolerance of the foot placement adjustment [m] (default 0.02)",
    )
    experiment.add_argument("--no-adjust", action="store_true", help="without foot placement adjustment")
    experiment.add_argument(
        "--no-tilt",
        action="store_true",
        help="push, push-sweep: adjust from the generated ZMP error only, as in the paper "
        "(without the IMU-measured tipping)",
    )
    experiment.add_argument("--video", action="store_true", help="push: also render push.mp4 (offscreen)")
    experiment.add_argument("--out", default="out/experiment", help="output directory")
    experiment.set_defaults(func=_cmd_experiment)

    bench = sub.add_parser("bench", help="time the sections of the generation cycle (Table 1)")
    bench.add_argument("--cycles", type=int, default=600, help="cycles to time (default 600)")
    bench.add_argument("--json", action="store_true", help="print JSON")
    bench.set_defaults(func=_cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``shortcycle`` command."""
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; must precede importing mujoco
    logging.basicConfig(level=logging.WARNING, format="shortcycle: %(message)s")
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (InputError, GainTableRangeError) as exc:
        print(f"shortcycle: error: {exc}", file=sys.stderr)
        return 2
    except ShortcycleError as exc:
        print(f"shortcycle: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
