"""Reference segments (Fig. 4 rules a-d) and the stop period."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from helpers import footsteps_source, forward_command, side_by_side
from shortcycle.footsteps.commands import FootstepCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.footsteps.step import Step
from shortcycle.generation.generator import PatternGenerator
from shortcycle.parameters import GaitParameters
from shortcycle.references.timeline import Rest, design_timeline, item_kind
from shortcycle.references.zmp import zmp_reference

GAIT = GaitParameters()
HORIZON = 2.32


def design(steps, committed=(), t_now=0.0, feet=None):
    return design_timeline(
        t_now,
        t_now + HORIZON,
        committed,
        feet or side_by_side(),
        footsteps_source(steps),
        GAIT.start_duration,
        GAIT.stop_duration,
        GAIT.swing_xy_start,
        GAIT.swing_xy_end,
    )


def many_steps(n: int) -> list[Footstep]:
    return list(forward_command(n).footsteps)


def walking(steps: list[Footstep], t_into_walk: float = 2.0):
    """Timeline designed ``t_into_walk`` after the walk started, with its first step committed."""
    first = design(steps)[0]
    t_now = first.t_begin + t_into_walk
    return design(steps[1:], committed=(first,), t_now=t_now), t_now


def test_rule_a_enough_steps_fill_the_horizon_with_steps() -> None:
    steps = many_steps(10)
    first = design(steps)[0]
    t_now = first.t_begin + 2.0  # walking, in the first step's single support
    items = design(steps[1:], committed=(first,), t_now=t_now)
    kinds = [item_kind(i) for i in items]
    assert set(kinds) == {"step"}
    assert items[-1].t_end >= t_now + HORIZON
    assert items[-2].t_end < t_now + HORIZON  # no more steps than needed
    for a, b in itertools.pairwise(items):
        assert b.t_begin == pytest.approx(a.t_end)


def test_rules_b_c_too_few_steps_append_stop_then_standing() -> None:
    steps = many_steps(10)
    first = design(steps)[0]
    t_now = first.t_begin + 2.0
    items = design(steps[1:2], committed=(first,), t_now=t_now)  # one more commanded step only
    assert [item_kind(i) for i in items] == ["step", "step", "stop", "stand"]
    stop, stand = items[2], items[3]
    assert stop.t_end - stop.t_begin == pytest.approx(GAIT.stop_duration)
    assert stand.t_end == math.inf
    no_steps = design([])
    assert [item_kind(i) for i in no_steps] == ["stand"]


def test_rule_d_stopping_step_gets_stop_period_and_standing_for_the_horizon() -> None:
    steps = many_steps(1)  # one step and the closing step
    first = design(steps)[0]
    second = design(steps[1:], committed=(first,), t_now=first.t_end - 0.02)[1]
    committed = (first, second)
    t_now = second.t_begin + 0.3  # inside the last (stopping) step
    items = design([], committed=committed, t_now=t_now)
    assert [item_kind(i) for i in items] == ["step", "step", "stop", "stand"]
    stand_start = items[3].t_begin
    assert items[3].t_end - stand_start >= 2.3  # standing lasts for ever, at least 2.3 s
    assert items[2].t_begin == pytest.approx(items[1].t_end)


def test_zmp_reference_rules() -> None:
    """Fixed at the support sole centre in single support, constant velocity in double support."""
    items, _ = walking(many_steps(10))
    step = items[1]
    assert isinstance(step, Step)
    t = np.linspace(step.t_lift, step.t_land, 30)
    zmp = zmp_reference(items, t)
    np.testing.assert_allclose(zmp, np.tile([step.support.x, step.support.y], (30, 1)), atol=1e-12)
    t_ds = np.linspace(step.t_land, step.t_end + 0.5 * 0.1, 11)  # across the middle of double support
    zmp_ds = zmp_reference(items, t_ds)
    velocity = np.diff(zmp_ds, axis=0) / np.diff(t_ds)[:, None]
    np.testing.assert_allclose(velocity, np.tile(velocity[0], (10, 1)), atol=1e-9)
    end = zmp_reference(items, np.array([items[2].t_land]))[0]
    np.testing.assert_allclose(end, [step.target.x, step.target.y], atol=1e-12)


def run_cycles(gen: PatternGenerator, n: int):
    return [gen.cycle() for _ in range(n)]


def test_stop_period_is_not_interrupted_by_a_new_step(table) -> None:
    gen = PatternGenerator(table=table)
    gen.submit(FootstepCommand(tuple(many_steps(1))))
    for _ in range(400):  # until the stop period has begun
        gen.cycle()
        if any(isinstance(i, Rest) and i.is_stop for i in gen.committed):
            break
    stop = next(i for i in gen.committed if isinstance(i, Rest) and i.is_stop)
    gen.submit(FootstepCommand((Footstep(Side.LEFT, Pose2D(0.3, 0.095), 0.8, 0.1),)))
    segments = run_cycles(gen, 60)
    times = np.concatenate([s.t for s in segments])
    lfoot_z = np.concatenate([s.feet[:, 0, 2] for s in segments])
    phases = [p for s in segments for p in s.phase]
    during_stop = (times >= gen.t - 60 * 0.02) & (times < stop.t_end)
    assert during_stop.any()
    assert all(p == "STAND" for p, d in zip(phases, during_stop, strict=True) if d)
    assert np.all(lfoot_z[during_stop] == 0.0)
    starts = [i for i in gen.last_references.items if isinstance(i, Step)]
    assert starts and starts[0].t_begin >= stop.t_end - 1e-9  # the new step waits for the stop's end


def test_standing_is_interrupted_by_a_new_step(table) -> None:
    gen = PatternGenerator(table=table)
    run_cycles(gen, 10)
    assert all(item_kind(i) == "stand" for i in gen.committed)
    t_cmd = gen.t
    gen.submit(FootstepCommand((Footstep(Side.LEFT, Pose2D(0.2, 0.095), 0.8, 0.1),)))
    gen.cycle()
    steps = [i for i in gen.committed if isinstance(i, Step)]
    assert steps and steps[0].t_begin == pytest.approx(t_cmd)
