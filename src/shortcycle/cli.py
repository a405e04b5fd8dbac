"""Command line: ``shortcycle walk | plan | experiment | gains | bench``.

Every flag, the scenario, the environment (``MUJOCO_GL``, ``DISPLAY`` for
``--view``) and the output folder are checked before any long computation; a
bad one is refused with one line on stderr naming it.

Exit status:

* 0: done (``experiment push-sweep`` too: its falls are what it measures);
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
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from shortcycle import __version__
from shortcycle.exceptions import GainTableRangeError, InputError, ShortcycleError
from shortcycle.output import prepare_output, remove_stale

EXIT_OK = 0
EXIT_FELL = 1
EXIT_USAGE = 2
EXIT_FAILED = 3
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141

#: Files each command may write in its output folder.
PLAN_OUTPUTS = ("pattern.csv", "summary.json", "pattern.png")
WALK_OUTPUTS = ("pattern.csv", "sim.csv", "summary.json", "zmp.png", "torso.png", "feet.png", "walk.mp4")
EXPERIMENT_OUTPUTS = {
    "sudden-change": ("pattern.csv", "summary.json", "sudden_change.png"),
    "stepping": ("pattern.csv", "sim.csv", "summary.json", "fig5_zmp_torso.png", "fig6_torso_correction.png"),
    "push": ("pattern.csv", "sim.csv", "summary.json", "push.png", "push.mp4"),
    "push-sweep": ("summary.json", "sweep.md", "sweep.png"),
}
#: Optional flags of ``experiment`` (argparse destinations) that each experiment reads.
EXPERIMENT_FLAGS = {
    "sudden-change": ("no_adjust",),
    "stepping": (),
    "push": ("impulse", "ptor", "no_adjust", "no_tilt", "video"),
    "push-sweep": ("ptor", "no_tilt"),
}
#: Largest push impulse accepted [N s] (1000 N s would throw the 62.4 kg robot at 16 m/s).
MAX_IMPULSE = 1000.0
#: Largest ZMP tolerance ptor accepted [m] (beyond it the adjustment never acts; see --no-adjust).
MAX_PTOR = 1.0
#: Largest number of cycles ``bench`` times (about 5 minutes at 3 ms a cycle).
MAX_BENCH_CYCLES = 100_000
#: Relative tolerance of "a whole number of samples".
_WHOLE_TOLERANCE = 1e-6


# -- checks of numeric flags ----------------------------------------------------------------


def check_finite(flag: str, value: float, unit: str) -> float:
    """``value`` if it is a finite number; InputError naming ``flag`` otherwise."""
    if not math.isfinite(value):
        raise InputError(flag, f"must be a finite number [{unit}], got {value}")
    return value


def check_range(flag: str, value: float, low: float, high: float, unit: str, low_open: bool = False) -> float:
    """``value`` if it is finite and in [low, high] (``(low, high]`` if ``low_open``) [unit]."""
    check_finite(flag, value, unit)
    if value < low or value > high or (low_open and value == low):
        bracket = "(" if low_open else "["
        raise InputError(flag, f"must be in {bracket}{low:g}, {high:g}] {unit}, got {value:g} {unit}")
    return value


def preview_samples(value: float, dt: float, longest: float) -> int:
    """The number of samples of a ``--preview`` of ``value`` [s]: a whole number of samples of
    ``dt`` [s], from one sample to ``longest`` [s]."""
    check_finite("--preview", value, "s")
    count = value / dt
    n = round(count)
    whole = abs(count - n) <= _WHOLE_TOLERANCE * max(1.0, count)
    if not (whole and 1 <= n <= round(longest / dt)):
        raise InputError(
            "--preview",
            f"must be a whole number of samples of {dt:g} s, from one sample ({dt:g} s) to {longest:g} s, "
            f"got {value:g} s",
        )
    return n


def check_zh(value: float, zh_min: float, zh_max: float, step: float) -> float:
    """``--zh`` [m] if the gain table holds it (within half a grid step of its ends)."""
    check_finite("--zh", value, "m")
    if not zh_min - 0.5 * step <= value <= zh_max + 0.5 * step:
        raise InputError("--zh", f"{value:g} m is outside the gain table [{zh_min:g}, {zh_max:g}] m")
    return value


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
    from shortcycle.scenarios import builtin_scenarios, load_scenario

    if args.list:
        _refuse_with_list(args)
        for name, scenario in builtin_scenarios().items():
            print(f"{name:15s} {scenario.description}")
        return EXIT_OK
    scenario = load_scenario(args.scenario or "forward")
    out = prepare_output(Path(args.out or "out/plan"), PLAN_OUTPUTS, PLAN_OUTPUTS)
    summary = _run_plan(scenario, whole_body=not args.cart_table, out=out)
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
    _print_wrote(out, PLAN_OUTPUTS)
    return EXIT_OK


def _refuse_with_list(args: argparse.Namespace) -> None:
    """``plan --list`` takes no scenario, --out or --cart-table."""
    for given, flag in ((args.scenario, "scenario"), (args.out, "--out"), (args.cart_table, "--cart-table")):
        if given:
            raise InputError(flag, "does not go with --list, which only lists the built-in scenarios")


def _run_plan(scenario: Any, whole_body: bool, out: Path) -> dict[str, Any]:
    """Generate ``scenario`` (and, with the whole body, its uncorrected twin) and write it."""
    from dataclasses import replace

    from shortcycle.generation.generator import PatternGenerator
    from shortcycle.parameters import Parameters
    from shortcycle.planning import run_plan, write_plan
    from shortcycle.preview.table import load_gain_table

    table = load_gain_table()
    run = run_plan(scenario, progress=True, generator=PatternGenerator(table=table, whole_body=whole_body))
    uncorrected = None
    if whole_body:
        plain = Parameters()
        plain = replace(plain, landing=replace(plain.landing, adjust=False))
        uncorrected = run_plan(scenario, generator=PatternGenerator(plain, table=table, correction=False))
    return write_plan(run, out, uncorrected)


def experiment_out(args: argparse.Namespace) -> Path:
    """The output folder of an experiment: ``--out``, or ``out/<experiment name>``."""
    return Path(args.out) if args.out is not None else Path("out") / args.name


def check_experiment_flags(args: argparse.Namespace) -> None:
    """Refuse flags the experiment does not read, and out-of-range numbers."""
    allowed = EXPERIMENT_FLAGS[args.name]
    for flag in ("impulse", "ptor", "no_adjust", "no_tilt", "video"):
        value = getattr(args, flag)
        if value not in (None, False) and flag not in allowed:
            users = [name for name, flags in EXPERIMENT_FLAGS.items() if flag in flags]
            raise InputError(
                "--" + flag.replace("_", "-"),
                f"does not apply to experiment {args.name} (only to {' and '.join(users)})",
            )
    if args.impulse is not None:
        check_range("--impulse", args.impulse, 0.0, MAX_IMPULSE, "N s")
    if args.ptor is not None:
        check_range("--ptor", args.ptor, 0.0, MAX_PTOR, "m", low_open=True)


def _cmd_experiment(args: argparse.Namespace) -> int:
    check_experiment_flags(args)
    if args.name != "sudden-change":
        _check_mujoco_environment(view=False)
    outputs = EXPERIMENT_OUTPUTS[args.name]
    writes = tuple(name for name in outputs if name != "push.mp4" or args.video)
    out = prepare_output(experiment_out(args), writes, outputs)
    run = {
        "sudden-change": _sudden_change,
        "stepping": _stepping,
        "push": _push,
        "push-sweep": _push_sweep,
    }[args.name]
    return run(args, out)


def _sudden_change(args: argparse.Namespace, out: Path) -> int:
    from shortcycle.experiments.sudden_change import write_sudden_change

    summary = write_sudden_change(out, adjust=not args.no_adjust)
    err = summary["zmp_error_after_change_m"]
    print(
        f"sudden-change ({'without' if args.no_adjust else 'with'} adjustment): "
        "ZMP error after the change "
        f"max {1e3 * err['max_x']:.1f} mm in x, {summary['adjustments']} adjustments"
    )
    _print_wrote(out, EXPERIMENT_OUTPUTS["sudden-change"])
    return EXIT_OK


def _stepping(args: argparse.Namespace, out: Path) -> int:
    from shortcycle.experiments.stepping import run_stepping

    summary = run_stepping(out)
    zmp = summary["zmp_tracking_m"]
    print(
        f"stepping: {'FELL' if summary['fell'] else 'no fall'}, ZMP tracking RMS "
        f"{1e3 * zmp['rms_x']:.1f} / {1e3 * zmp['rms_y']:.1f} mm (x / y)"
    )
    _print_wrote(out, EXPERIMENT_OUTPUTS["stepping"])
    return EXIT_FELL if summary["fell"] else EXIT_OK


def _push(args: argparse.Namespace, out: Path) -> int:
    from shortcycle.experiments.push import DEFAULT_IMPULSE, run_push

    impulse = DEFAULT_IMPULSE if args.impulse is None else args.impulse
    summary = run_push(
        out,
        impulse=impulse,
        adjust=not args.no_adjust,
        ptor=args.ptor,
        tilt_term=not args.no_tilt,
        video=args.video,
    )
    video = _video_written(summary, "push.mp4", out)
    outcome = f"FELL at {summary['fall_time_s']:.2f} s" if summary["fell"] else "survived"
    print(
        f"push of {impulse:g} N s backwards ({'without' if args.no_adjust else 'with'} adjustment): "
        f"{outcome}, {summary['adjustments']} adjustments"
    )
    _print_wrote(out, [n for n in EXPERIMENT_OUTPUTS["push"] if n != "push.mp4" or video])
    return EXIT_FELL if summary["fell"] else EXIT_OK


def _push_sweep(args: argparse.Namespace, out: Path) -> int:
    from shortcycle.experiments.push import run_sweep

    run_sweep(out, ptor=args.ptor, tilt_term=not args.no_tilt)
    print((out / "sweep.md").read_text(), end="")
    _print_wrote(out, EXPERIMENT_OUTPUTS["push-sweep"])
    return EXIT_OK


def _cmd_walk(args: argparse.Namespace) -> int:
    from shortcycle.scenarios import load_scenario

    if args.view:
        for given, flag in ((args.out, "--out"), (args.no_video, "--no-video")):
            if given:
                raise InputError(flag, "does not go with --view, which replays the run and writes no files")
    _check_mujoco_environment(view=args.view)
    scenario = load_scenario(args.scenario)
    if args.view:
        return _view(scenario)
    writes = tuple(name for name in WALK_OUTPUTS if name != "walk.mp4" or not args.no_video)
    out = prepare_output(Path(args.out or "out/walk"), writes, WALK_OUTPUTS)
    return _walk(scenario, out, video=not args.no_video)


def _walk(scenario: Any, out: Path, video: bool) -> int:
    """Simulate ``scenario``, write its files in ``out`` and report; EXIT_FELL if it fell."""
    from shortcycle.walk_command import simulate, write_walk

    result, gen, backend = simulate(scenario, progress=True)
    summary = write_walk(result, gen, backend, scenario, out, video=video)
    written = _video_written(summary, "walk.mp4", out)
    zmp = summary["zmp_tracking_m"]
    outcome = f"FELL at {summary['fall_time_s']:.2f} s" if summary["fell"] else "no fall"
    print(
        f"{scenario.name}: {outcome}, "
        f"{summary['distance_walked_m']:.2f} m walked, ZMP tracking RMS "
        f"{1e3 * (zmp['rms_x'] or 0):.1f} / {1e3 * (zmp['rms_y'] or 0):.1f} mm, "
        f"{summary['real_time_factor']:.1f}x real time, {summary['deadline_misses']} deadline misses"
    )
    _print_wrote(out, [n for n in WALK_OUTPUTS if n != "walk.mp4" or written])
    return EXIT_FELL if summary["fell"] else EXIT_OK


def _video_written(summary: dict[str, Any], name: str, out: Path) -> bool:
    """Whether the run wrote the video ``name``; if it did not, an older one is removed."""
    written = str(summary.get("video") or "").startswith(name)
    if not written:
        remove_stale(out, [name])
    return written


def _check_mujoco_environment(view: bool) -> None:
    """MUJOCO_GL (and, for the viewer, the display) before anything imports MuJoCo."""
    from shortcycle.simulation.environment import check_display, check_mujoco_gl

    check_mujoco_gl()
    if view:
        check_display()


def _view(scenario: Any) -> int:
    import mujoco.viewer

    from shortcycle.simulation.environment import keep_log_off_disk
    from shortcycle.walk_command import simulate

    print("shortcycle: simulating, then replaying in the viewer", file=sys.stderr)
    result, gen, backend = simulate(scenario, progress=True)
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

    if not 1 <= args.cycles <= MAX_BENCH_CYCLES:
        raise InputError("--cycles", f"must be in [1, {MAX_BENCH_CYCLES}], got {args.cycles}")
    result = run_bench(args.cycles)
    print(json.dumps(result, indent=2) if args.json else format_bench(result))
    return EXIT_OK


def _print_wrote(out: Path, names: Sequence[str]) -> None:
    print(f"wrote {out}/{names[0]}" + "".join(f", {name}" for name in names[1:]))


# -- parser and entry point -----------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``shortcycle`` command."""
    parser = argparse.ArgumentParser(prog="shortcycle", description="Short-cycle walking pattern generation.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_gains(sub)
    _add_plan(sub)
    _add_walk(sub)
    _add_experiment(sub)
    _add_bench(sub)
    return parser


def _add_gains(sub: Any) -> None:
    gains = sub.add_parser("gains", help="print the preview gains for one CoM height")
    gains.add_argument("--zh", type=float, required=True, help="CoM height above the ZMP plane [m]")
    gains.add_argument(
        "--preview",
        type=float,
        default=None,
        help="preview length [s], whole samples of 0.01 s (default 1.6)",
    )
    gains.add_argument("--json", action="store_true", help="print JSON")
    gains.set_defaults(func=_cmd_gains)


def _add_plan(sub: Any) -> None:
    plan = sub.add_parser("plan", help="run the generator alone (no physics) through a scenario")
    plan.add_argument(
        "scenario", nargs="?", default=None, help="built-in name or TOML file (default: forward)"
    )
    plan.add_argument("--out", default=None, help="output directory (default: out/plan)")
    plan.add_argument("--list", action="store_true", help="list the built-in scenarios")
    plan.add_argument(
        "--cart-table", action="store_true", help="cart-table model only (no whole-body correction)"
    )
    plan.set_defaults(func=_cmd_plan)


def _add_walk(sub: Any) -> None:
    walk = sub.add_parser("walk", help="walk JVRC-1 in MuJoCo in closed loop (the main job)")
    walk.add_argument(
        "scenario", nargs="?", default="walk-tour", help="built-in name or TOML file (default: walk-tour)"
    )
    walk.add_argument("--out", default=None, help="output directory (default: out/walk)")
    walk.add_argument("--no-video", action="store_true", help="do not render walk.mp4")
    walk.add_argument(
        "--view", action="store_true", help="replay in MuJoCo's viewer (needs a display; writes no files)"
    )
    walk.set_defaults(func=_cmd_walk)


def _add_experiment(sub: Any) -> None:
    experiment = sub.add_parser("experiment", help="run an experiment of the paper")
    experiment.add_argument("name", choices=list(EXPERIMENT_OUTPUTS), help="which experiment")
    experiment.add_argument(
        "--impulse", type=float, default=None, help=f"push: impulse [N s], 0 to {MAX_IMPULSE:g} (default 24)"
    )
    experiment.add_argument(
        "--ptor",
        type=float,
        default=None,
        help="push, push-sweep: ZMP tolerance of the foot placement adjustment [m] (default 0.02)",
    )
    experiment.add_argument(
        "--no-adjust", action="store_true", help="sudden-change, push: without foot placement adjustment"
    )
    experiment.add_argument(
        "--no-tilt",
        action="store_true",
        help="push, push-sweep: adjust from the generated ZMP error only, as in the paper "
        "(without the IMU-measured tipping)",
    )
    experiment.add_argument("--video", action="store_true", help="push: also render push.mp4 (offscreen)")
    experiment.add_argument("--out", default=None, help="output directory (default: out/<name>)")
    experiment.set_defaults(func=_cmd_experiment)


def _add_bench(sub: Any) -> None:
    bench = sub.add_parser("bench", help="time the sections of the generation cycle (Table 1)")
    bench.add_argument(
        "--cycles", type=int, default=600, help=f"cycles to time, 1 to {MAX_BENCH_CYCLES} (default 600)"
    )
    bench.add_argument("--json", action="store_true", help="print JSON")
    bench.set_defaults(func=_cmd_bench)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``shortcycle`` command; returns the exit status (see the module doc)."""
    os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; must precede importing mujoco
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
        args = build_parser().parse_args(argv)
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
