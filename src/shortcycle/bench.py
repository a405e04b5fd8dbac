"""``shortcycle bench``: per-section timing of the generation cycle (the paper's Table 1) over a scenario."""

from __future__ import annotations

import platform
import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from shortcycle.generation.cycle import SECTIONS
from shortcycle.generation.generator import PatternGenerator
from shortcycle.planning import submit_due
from shortcycle.preview.table import load_gain_table
from shortcycle.robot.description import RobotDescription
from shortcycle.robot.robot_file import JVRC1
from shortcycle.scenarios import Scenario, TimedCommand, load_scenario


def section_names(cycle_s: float, pattern_s: float) -> dict[str, str]:
    """What each section of Fig. 3 covers, for the printed table: the cycle s and the
    pattern s + tp2 it generates [s] (JVRC-1: 0.02 and 0.72 s)."""
    return {
        "a": "commands",
        "b": "reference design",
        "cd": "CoM start state (eqs. 9-11)",
        "e": f"preview control {pattern_s:g} s",
        "f": f"torso, IK, multibody ZMP {pattern_s:g} s",
        "g": "correction preview",
        "h": "corrected torso, IK",
        "i": f"multibody ZMP of the {1e3 * cycle_s:g} ms",
    }


def cpu_name() -> str:
    """The processor's model name, as the OS reports it."""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def run_bench(
    cycles: int = 600, warmup: int = 20, scenario: Scenario | str = "forward", robot: RobotDescription = JVRC1
) -> dict[str, Any]:
    """Time ``cycles`` cycles of ``scenario`` on ``robot``, walking it again from the start as
    needed (the first ``warmup`` cycles of each walk are not timed: caches fill there).

    ``robot`` walks with its gait parameters (:attr:`RobotDescription.gait`).

    Every generation of a cycle is counted: the sections are summed over the foot placement
    adjustment's tries and generations again, and ``attempts`` says how many generations
    there were (one dropped as unreliable too).

    On a fresh install the first run's ``max_ms`` holds numba's first compile of a kernel
    that the warm-up cycles did not reach (about 0.3 s; cached for every run after); the
    median and the p99 do not.

    Returns:
        ``{"scenario", "cycles", "cpu", "cycle_s", "pattern_s" (s and s + tp2 [s]),
        "sections": {name: {"median_ms", "p99_ms"}},
        "robot", "cycle": {"median_ms", "p99_ms", "max_ms"}, "try": {"median_ms", "p99_ms",
        "max_ms"} (the cycles split by their generations, the first and each again with the
        adjustment's tries that led to it: what one generation costs, tries given up and the
        checks counted with the generation before them),
        "attempts": {"total", "max", "mean"},
        "floor": {"rnea72_ms"}, "ratio": {"median", "p99"}}`` (the cycle over the floor).
    """
    table = load_gain_table(robot.parameters().preview)
    if isinstance(scenario, str):
        scenario = load_scenario(scenario)
    per_walk = max(1, round(scenario.duration / robot.parameters().gait.cycle))
    laps: dict[str, list[float]] = {s: [] for s in SECTIONS}
    totals: list[float] = []
    attempts: list[int] = []
    tries: list[float] = []
    gen = PatternGenerator(robot=robot, table=table)
    pending: list[TimedCommand] = []
    k = 0
    while len(totals) < cycles:
        if k % per_walk == 0:
            gen = PatternGenerator(robot=robot, table=table)
            pending = list(scenario.commands)
        submit_due(gen, pending)
        start = time.perf_counter()
        gen.cycle()
        elapsed = 1e3 * (time.perf_counter() - start)
        k += 1
        if (k - 1) % per_walk < warmup and per_walk > warmup:
            continue
        totals.append(elapsed)
        attempts.append(gen.attempts)
        tries.extend(gen.tries_ms)
        for name in SECTIONS:
            laps[name].append(gen.timings.get(name, 0.0))
    total, each = np.array(totals), np.array(tries)
    floor = rnea_floor_ms(gen)
    params = robot.parameters()
    return {
        "scenario": scenario.name,
        "robot": robot.name,
        "cycle_s": params.gait.cycle,
        "pattern_s": params.gait.cycle + params.preview.preview_correction,
        "cycles": len(totals),
        "cpu": cpu_name(),
        "sections": {
            name: {"median_ms": float(np.median(v)), "p99_ms": float(np.percentile(v, 99))}
            for name, v in laps.items()
        },
        "cycle": {
            "median_ms": float(np.median(total)),
            "p99_ms": float(np.percentile(total, 99)),
            "max_ms": float(total.max()),
        },
        "try": {
            "median_ms": float(np.median(each)),
            "p99_ms": float(np.percentile(each, 99)),
            "max_ms": float(each.max()),
        },
        "attempts": {
            "total": int(sum(attempts)),
            "max": int(max(attempts)),
            "mean": float(np.mean(attempts)),
        },
        "floor": {"rnea72_ms": floor},
        "ratio": {"median": float(np.median(total)) / floor, "p99": float(np.percentile(total, 99)) / floor},
    }


#: RNEA calls of one cycle's multibody ZMP over s + tp2 (72 samples): the cycle's floor.
FLOOR_CALLS = 72


def rnea_floor_ms(gen: PatternGenerator, repetitions: int = 7) -> float:
    """Wall time of :data:`FLOOR_CALLS` calls of pinocchio's RNEA from Python on the robot's
    model at the generator's last configuration [ms], best of ``repetitions``: the part of a
    cycle no implementation in Python can avoid, timed in the same run as the cycle."""
    model = gen.robot_model.model
    data = model.createData()
    q = gen.last_configuration
    assert q is not None
    rng = np.random.default_rng(0)
    v, a = rng.normal(0.0, 0.1, model.nv), rng.normal(0.0, 1.0, model.nv)
    best = float("inf")
    for _ in range(repetitions):
        start = time.perf_counter()
        for _ in range(FLOOR_CALLS):
            pin.rnea(model, data, q, v, a)
        best = min(best, time.perf_counter() - start)
    return 1e3 * best


def _count(n: int, noun: str) -> str:
    """``n`` and ``noun``, plural unless n is 1."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


def format_bench(result: dict[str, Any]) -> str:
    """The benchmark as a table."""
    a = result["attempts"]
    lines = [
        f"{_count(result['cycles'], 'cycle')} of {result['scenario']} on {result['robot']}, {result['cpu']}",
        f"{_count(a['total'], 'generation')} ({a['mean']:.2f} per cycle, at most {a['max']}: "
        "foot placement adjustments included)",
        "",
    ]
    lines.append(f"{'section':8s} {'':34s} {'median ms':>10s} {'p99 ms':>8s}")
    names = section_names(result["cycle_s"], result["pattern_s"])
    for name, figures in result["sections"].items():
        lines.append(
            f"({name}){'':{6 - len(name)}s} {names[name]:34s} "
            f"{figures['median_ms']:10.3f} {figures['p99_ms']:8.3f}"
        )
    c, r = result["cycle"], result["ratio"]
    lines.append(
        f"{'cycle':8s} {'whole cycle':34s} {c['median_ms']:10.3f} {c['p99_ms']:8.3f}   max {c['max_ms']:.3f}"
    )
    e = result["try"]
    one = "one generation (with its tries)"
    lines.append(f"{'':8s} {one:34s} {e['median_ms']:10.3f} {e['p99_ms']:8.3f}   max {e['max_ms']:.3f}")
    floor = f"{FLOOR_CALLS} RNEA calls (best of 7)"
    lines.append(
        f"{'floor':8s} {floor:34s} {result['floor']['rnea72_ms']:10.3f}"
        f"             cycle / floor: median {r['median']:.2f}x, p99 {r['p99']:.2f}x"
    )
    return "\n".join(lines)
