"""The benchmark runs and reports every section (timings are reported, not asserted)."""

from __future__ import annotations

import json

import pytest

from shortcycle.cli import main
from shortcycle.generation.cycle import SECTIONS


def test_bench_json_has_every_section(capsys) -> None:
    assert main(["bench", "--cycles", "30", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["cycles"] == 30
    assert set(result["sections"]) == set(SECTIONS)
    for figures in result["sections"].values():
        assert 0.0 <= figures["median_ms"] <= figures["p99_ms"]
    cycle = result["cycle"]
    assert cycle["median_ms"] <= cycle["p99_ms"] <= cycle["max_ms"]
    # the sections account for the cycle
    assert sum(f["median_ms"] for f in result["sections"].values()) <= 2.0 * cycle["median_ms"] + 0.1
    assert isinstance(result["cpu"], str) and result["cpu"]
    # the floor is measured in the same run, and the ratios are the cycle's figures over it
    floor = result["floor"]["rnea72_ms"]
    assert floor > 0.0
    assert result["ratio"]["median"] == pytest.approx(cycle["median_ms"] / floor)
    assert result["ratio"]["p99"] == pytest.approx(cycle["p99_ms"] / floor)
    assert result["attempts"]["total"] >= result["cycles"]
    # each generation of a cycle on its own: no longer than the cycles that hold them
    each = result["generation"]
    assert 0.0 < each["median_ms"] <= each["p99_ms"] <= each["max_ms"] <= cycle["max_ms"]


def test_each_generation_of_an_adjusting_cycle_is_timed_within_the_cycle(table) -> None:
    """On the quick side steps (cycles that try several landings): one wall time per
    generation, each positive, together within the cycle's own wall time."""
    import time

    from shortcycle.generation.generator import PatternGenerator
    from shortcycle.planning import submit_due
    from shortcycle.scenarios import builtin_scenarios

    scenario = builtin_scenarios()["quick-side"]
    gen, pending = PatternGenerator(table=table), list(scenario.commands)
    adjusting = 0
    for _ in range(150):  # 3 s: the side steps adjust from the first ones on
        submit_due(gen, pending)
        start = time.perf_counter()
        gen.cycle()
        wall_ms = 1e3 * (time.perf_counter() - start)
        assert len(gen.generation_ms) == gen.attempts  # none diverged here
        assert all(ms > 0.0 for ms in gen.generation_ms)
        assert sum(gen.generation_ms) <= wall_ms
        adjusting += gen.attempts > 1
    assert adjusting > 0
