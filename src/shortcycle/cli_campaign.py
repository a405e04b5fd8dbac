"""The ``shortcycle campaign`` command: many closed-loop runs over a grid, on a process pool
or a Ray cluster, resumable (:mod:`shortcycle.campaign`)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from shortcycle.cli_checks import CAMPAIGN_OUTPUTS
from shortcycle.cli_parser import ROBOT_HELP
from shortcycle.cli_robot import check_starts
from shortcycle.exceptions import InputError
from shortcycle.output import counted, out_folder, prepare_output, print_wrote

#: What ``campaign`` writes (``map.png`` only for pushes bisected on their impulse).
#: The most workers accepted.
MAX_WORKERS = 4096


def add_campaign(sub: Any, handler: object) -> None:
    """The ``campaign`` subcommand's flags."""
    campaign = sub.add_parser(
        "campaign", help="many runs over a grid of pushes, perturbations, settings (pool or Ray; resumable)"
    )
    campaign.add_argument("campaign", nargs="?", default=None, help="built-in name or campaign TOML file")
    campaign.add_argument("--out", default=None, help="output directory (default: out/<campaign name>)")
    campaign.add_argument(
        "--workers", type=int, default=None, help="runs at a time (default: one per core; on Ray, its CPUs)"
    )
    campaign.add_argument(
        "--ray",
        default=None,
        metavar="ADDRESS|local",
        help="run on Ray: 'local' starts an instance on this machine, HOST:PORT (or auto) joins a "
        'running cluster (needs pip install "shortcycle[cluster]")',
    )
    campaign.add_argument("--robot", default=None, help=ROBOT_HELP + "; overrides the campaign's")
    campaign.add_argument("--list", action="store_true", help="list the built-in campaigns")
    campaign.set_defaults(func=handler)


def campaign_command(args: argparse.Namespace) -> int:
    """``campaign NAME|FILE [--out DIR] [--workers N] [--ray ADDRESS|local] [--robot R]``."""
    from shortcycle.campaign.spec import builtin_campaigns, load_campaign

    if args.list:
        if args.campaign is not None:
            raise InputError("--list", "takes no campaign")
        for value, flag in (
            (args.out, "--out"),
            (args.workers, "--workers"),
            (args.ray, "--ray"),
            (args.robot, "--robot"),
        ):
            if value is not None:
                raise InputError(flag, "does not go with --list, which only lists the built-in campaigns")
        builtins = builtin_campaigns()
        width = max(map(len, builtins))
        for name, path in builtins.items():
            print(f"{name:<{width}}  {load_campaign(str(path)).description}")
        return 0
    if args.campaign is None:
        raise InputError(
            "campaign", "give a campaign: a built-in name (shortcycle campaign --list) or a file"
        )
    most = MAX_WORKERS if args.ray is not None else (os.cpu_count() or 1)  # a pool: this machine's cores
    if args.workers is not None and not 1 <= args.workers <= most:
        where = "" if args.ray is not None else " (this machine's cores; --ray takes a cluster's)"
        raise InputError("--workers", f"must be from 1 to {most}{where}, got {args.workers}")
    if args.ray is not None:
        from shortcycle.campaign.executors import check_ray_address, import_ray

        import_ray()
        check_ray_address(args.ray.strip())
    campaign = load_campaign(args.campaign, robot=args.robot)
    default = campaign.name if args.robot is None else f"{campaign.name}-{Path(args.robot).stem}"
    out = out_folder(args.out, Path("out") / default)
    from shortcycle.campaign.report import has_map
    from shortcycle.campaign.runner import refuse_other_runs

    refuse_other_runs(out, campaign)  # before the gain table, which check_starts may compute
    from shortcycle.robot.robot_file import load_robot

    check_starts(load_robot(campaign.robot), "robot")  # before the pool's first run finds it
    writes = [n for n in CAMPAIGN_OUTPUTS if n != "map.png" or has_map(campaign)]
    prepare_output(out, writes)
    from shortcycle.campaign.runner import CampaignRunError

    try:
        summary = run_campaign_command(campaign, out, args.workers, args.ray)
    except CampaignRunError as exc:
        print(f"shortcycle: error: {exc}", file=sys.stderr)
        return 1  # a run failed; the others are kept (exit 2 is for bad input)
    print((out / "table.md").read_text(), end="")
    print(
        f"{counted(summary['runs'], 'run')} of {counted(summary['points'], 'point')} "
        f"({summary['points_done']} done), {summary['machine_hours']:.3g} machine-hours, "
        f"{summary['wall_s']:.0f} s on {counted(summary['workers'], 'worker')} ({summary['executor']})"
    )
    print_wrote(out, [n for n in CAMPAIGN_OUTPUTS if (out / n).exists()])
    return 0


def run_campaign_command(campaign: Any, out: Path, workers: int | None, ray: str | None) -> dict[str, Any]:
    """Run ``campaign`` into ``out`` and write its report; return the summary."""
    from shortcycle.campaign.launch import launch
    from shortcycle.campaign.report import summarise

    done = launch(campaign, out, workers, ray)
    return summarise(campaign, done.states, out, done.executor, done.workers, done.wall_s)
