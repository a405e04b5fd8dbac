"""The benchmark runs and reports every section (timings are reported, not asserted)."""

from __future__ import annotations

import json
import re

import pytest

from shortcycle.cli import main
from shortcycle.generation.cycle import SECTIONS


def test_bench_json_has_every_section(capsys) -> None:
    assert main(["bench", "--cycles", "30", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["cycles"] == 30
    assert set(result["sections"]) == set(SECTIONS)
    # the spans of JVRC-1's robot file: cycle 0.02 s, correction preview 0.7 s
    assert result["cycle_s"] == pytest.approx(0.02) and result["pattern_s"] == pytest.approx(0.72)
    # the table names them from the result (another cycle, other spans)
    from shortcycle.bench import format_bench

    text = format_bench({**result, "cycle_s": 0.03, "pattern_s": 0.73})
    assert "preview control 0.73 s" in text and "multibody ZMP of the 30 ms" in text
    assert "0.72 s" not in text and "of the 20 ms" not in text
    one = format_bench({**result, "cycles": 1, "attempts": {**result["attempts"], "total": 1}})
    assert one.startswith("1 cycle of forward") and "\n1 generation (" in one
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
    # the cycles split by their tries: none longer than the longest cycle
    each = result["try"]
    assert 0.0 < each["median_ms"] <= each["p99_ms"] <= each["max_ms"] <= cycle["max_ms"]


def test_the_cycle_is_split_by_its_generations_each_with_its_whole_work(table, monkeypatch) -> None:
    """On the quick side steps (cycles that try several landings), on a clock that only moves
    by 2 ms in each take, design, start state and generation: a cycle's generations add up to
    the cycle's whole time (no such step runs outside one), each generation again holds at
    least its tries' start state and commands taken, its design and its generation (8 ms),
    the first at least its take, design and generation (6 ms). The clock is the test's own, so the machine's
    load cannot move these sums."""
    import types

    import shortcycle.generation.attempt as attempt
    import shortcycle.generation.cycle as core
    from shortcycle.generation.generator import PatternGenerator
    from shortcycle.planning import submit_due
    from shortcycle.scenario_library import builtin_scenarios

    now = [0.0]  # the test's clock [s]
    monkeypatch.setattr(
        core, "time", types.SimpleNamespace(perf_counter=lambda: now[0], monotonic=lambda: now[0])
    )

    def slowed(f):
        def slow(*args, **kwargs):
            now[0] += 0.002
            return f(*args, **kwargs)

        return slow

    for module, names in ((core, ("take", "plan", "generate", "retry_state")), (attempt, ("take", "plan"))):
        for name in names:  # the first generation takes and plans in its own module
            monkeypatch.setattr(module, name, slowed(getattr(module, name)))
    scenario = builtin_scenarios()["quick-side"]
    gen, pending = PatternGenerator(table=table), list(scenario.commands)
    adjusting, several, seen = 0, 0, 0
    for _ in range(300):  # 6 s: the side steps adjust from the first ones on, some after several tries
        submit_due(gen, pending)
        start = now[0]
        gen.cycle()
        whole_ms = 1e3 * (now[0] - start)
        tries = gen.tries_ms
        assert len(tries) == gen.attempts  # none diverged here
        assert sum(tries) == pytest.approx(whole_ms, abs=1e-9)
        assert tries[0] >= 6.0 - 1e-9 and all(ms >= 8.0 - 1e-9 for ms in tries[1:])
        if gen.attempts == 2:  # one generation again: its tries, each a start state and a take
            (message,) = [e.message for e in gen.events[seen:] if e.kind == "adjusted"]
            tried = int(re.findall(r"\((\d+) (?:try|tries), 1 generated\)", message)[0])
            assert tries[1] >= 4.0 * tried + 4.0 - 1e-9  # and one design and the generation
            several += tried > 1
        seen = len(gen.events)
        adjusting += gen.attempts > 1
    assert adjusting > 0 and several > 0  # some generations again came after several tries
