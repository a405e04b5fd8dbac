"""Pushes while walking (``walk --push T:IMPULSE:DIRECTION_DEG[:DURATION_S]``): parsed with
their errors named, and applied when and where they say (sim.csv against the impulse over
the duration, in the direction given)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shortcycle.exceptions import InputError
from shortcycle.simulation.pushes import Push, parse_push, push_profile


def test_a_push_is_read_and_a_bad_one_refused() -> None:
    assert parse_push("3:20:90") == Push(3.0, 20.0, 90.0, 0.1)
    assert parse_push("0.5:8:-45:0.2") == Push(0.5, 8.0, -45.0, 0.2)
    for text in ("3:20", "3:20:90:0.1:7", "a:20:90", "3:nan:90", "-1:20:90", "3:2000:90", "3:20:90:0"):
        with pytest.raises(InputError) as info:
            parse_push(text)
        assert info.value.field == "--push", text


def test_pushes_add_up_while_they_last() -> None:
    profile = push_profile((Push(1.0, 10.0, 0.0), Push(1.05, 4.0, 90.0, 0.2)))
    assert not profile(0.99).any()
    np.testing.assert_allclose(profile(1.0), [100.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(profile(1.07), [100.0, 20.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(profile(1.2), [0.0, 20.0, 0.0], atol=1e-12)
    assert not profile(1.25).any()


def test_a_push_acts_in_as_many_periods_as_its_duration_has_whatever_the_clock_holds() -> None:
    """The closed loop asks the profile at the end of each 1 ms period, on the simulator's
    clock, which adds 1 ms at each step in floating point (MuJoCo: ``time += timestep``). At
    1.0, 4.9 and 9.8 s the push acted in 101, 99 and 101 periods (10.1, 9.9, 10.1 N s of 10);
    at every start now in 100 periods, and the first ends at its start."""
    dt, ends = 0.001, []
    clock = 0.0
    for _ in range(11_500):
        clock += dt  # the simulator's time at the end of a period
        ends.append(clock)
    for tenth in range(1, 110):
        start = tenth / 10
        profile = push_profile((Push(start, 10.0, 0.0),))
        acting = [t for t in ends if profile(t).any()]
        assert len(acting) == 100, (start, len(acting))
        assert abs(acting[0] - start) < 1e-9
        assert sum(profile(t)[0] for t in ends) * dt == pytest.approx(10.0)


def test_a_push_duration_must_be_whole_periods() -> None:
    with pytest.raises(InputError, match="whole number of ms"):
        parse_push("1:10:0:0.0015")  # acted for 2 periods: 13.3 N s of 10
    assert parse_push("1:10:0:0.002").duration == 0.002


@pytest.mark.slow
def test_a_walk_is_pushed_when_and_where_the_flag_says(tmp_path) -> None:
    import json

    from shortcycle.cli import main
    from shortcycle.generation.pattern import read_csv

    argv = ["walk", "forward", "--no-video", "--push", "3.0:10:90", "--out", str(tmp_path)]
    assert main(argv) == 0  # 10 N s sideways while walking forward: survived
    sim = read_csv(tmp_path / "sim.csv")
    force = np.column_stack([sim["push_fx"], sim["push_fy"], sim["push_fz"]])
    on = np.linalg.norm(force, axis=1) > 0
    t = sim["t"][on]
    # 0.1 s of 100 N towards +y, logged at the end of each period it acted in
    assert on.sum() == 100 and t.min() == pytest.approx(3.0, abs=1.5e-3) and t.max() < 3.102
    np.testing.assert_allclose(
        force[on], np.tile([100.0 * math.cos(math.pi / 2), 100.0, 0.0], (100, 1)), atol=1e-9
    )
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["pushes"] == [
        {
            "t": 3.0,
            "impulse": 10.0,
            "direction": 90.0,
            "duration": 0.1,
            "force_n": pytest.approx([0.0, 100.0, 0.0], abs=1e-9),
        }
    ]
    assert not summary["fell"]
