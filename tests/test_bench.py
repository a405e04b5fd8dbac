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
