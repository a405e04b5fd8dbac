"""The memos and fast paths of step (b): what they give is what designing and sampling anew
gives, bit for bit, whatever they hold (commands changing, adjustments, replans)."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator

import numpy as np
import pytest

from shortcycle.footsteps.commands import Command, FootstepCommand, StopCommand, VelocityCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.footsteps.landing_book import LandingBook
from shortcycle.footsteps.landings import LandingRules
from shortcycle.footsteps.memo import Memo
from shortcycle.footsteps.step import Step
from shortcycle.generation.design import Design, body_references, design, retire, take_commands
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.setup import GeneratorSetup
from shortcycle.generation.state import GeneratorState
from shortcycle.references.feet import _feet_item_by_item, feet_reference
from shortcycle.references.timeline import Item
from shortcycle.references.zmp import zmp_breakpoints, zmp_reference
from shortcycle.swing.cubic import Cubic, cubic_state, evaluate_cubic, hermite_cubic
from shortcycle.swing.trajectory import SwingPlan


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal arrays, signs of zeros included."""
    return a.shape == b.shape and np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))


def plan_values(plan: SwingPlan | None) -> tuple[object, ...]:
    if plan is None:
        return ()
    return (plan.cubic.t0, plan.cubic.t1, plan.cubic.c.tolist(), plan_values(plan.before))


def item_values(item: Item) -> tuple[object, ...]:
    """Everything an item holds, arrays as lists (items compare by value)."""
    if isinstance(item, Step):
        fields = {f.name: getattr(item, f.name) for f in dataclasses.fields(item) if f.name != "plan"}
        return (*fields.values(), plan_values(item.plan))
    return (item.t_begin, item.t_end, item.feet, item.is_stop)


def cold(setup: GeneratorSetup) -> GeneratorSetup:
    """The same setup with empty memos."""
    return dataclasses.replace(setup, rules=LandingRules.of(setup.params))


COMMANDS = {
    0: VelocityCommand(0.2),
    37: VelocityCommand(0.3, 0.05, 0.2),  # mid-swing: the step in progress is replanned
    60: VelocityCommand(0.3, 0.05, 0.2, step_duration=0.6),
    90: FootstepCommand(
        (
            Footstep(Side.LEFT, Pose2D(1.2, 0.3, 0.3), 0.8, 0.1),
            Footstep(Side.RIGHT, Pose2D(1.3, 0.1, 0.3), 0.8, 0.1),
        )
    ),
    130: VelocityCommand(-0.1),
    170: StopCommand(),
    # changes every 11 cycles fall in every phase of the steps, after te too (the step in
    # progress keeps its landing, the steps after it change)
    **{k: VelocityCommand(0.1 + 0.05 * (k % 3), 0.0, 0.1 * (k % 2)) for k in range(200, 330, 11)},
}


def designed_warm_and_cold(
    gen: PatternGenerator, script: dict[int, Command], cycles: int
) -> Iterator[Designed]:
    """``cycles`` cycles of ``gen``, ``script[k]`` submitted before cycle k; after each, that
    cycle's start (its commands taken) designed with ``gen``'s memos and with empty ones."""
    setup = gen.setup
    for k in range(cycles):
        if k in script:
            gen.submit(script[k])
        before, commands = gen.state, tuple(gen._queue)
        gen.cycle()
        fresh_setup = cold(setup)
        started = take_commands(fresh_setup, retire(fresh_setup, before, before.t), commands, lambda *_: None)
        fresh = design(fresh_setup, started)
        yield Designed(k, started, design(setup, started), fresh, fresh_setup)


@dataclasses.dataclass(frozen=True)
class Designed:
    """A cycle's start designed twice: ``warm`` with the generator's memos, ``fresh`` with
    empty ones (``fresh_setup``)."""

    k: int
    started: GeneratorState
    warm: Design
    fresh: Design
    fresh_setup: GeneratorSetup


def test_memoised_design_and_references_equal_fresh_ones_through_command_changes(table) -> None:
    gen = PatternGenerator(table=table, whole_body=False)
    setup = gen.setup
    for one in designed_warm_and_cold(gen, COMMANDS, 340):
        started, warm, fresh, fresh_setup = one.started, one.warm, one.fresh, one.fresh_setup
        references = gen.state.references
        assert references is not None
        for planned in (warm.references, references):
            assert [item_values(i) for i in planned.items] == [item_values(i) for i in fresh.references.items]
            assert same_bits(planned.zmp_ref, fresh.references.zmp_ref)
        assert warm.references.notes == fresh.references.notes
        assert warm.references.velocity_clamped == fresh.references.velocity_clamped
        assert warm.state.book == fresh.state.book
        body, feet = body_references(setup, started, references.t, references.items)
        body_fresh, feet_fresh = body_references(fresh_setup, started, references.t, fresh.references.items)
        for a, b in (
            (body.feet, body_fresh.feet),
            (body.rpy, body_fresh.rpy),
            (body.upper, body_fresh.upper),
        ):
            assert same_bits(a, b)
        assert same_bits(feet.velocity, feet_fresh.velocity)


def test_a_stop_again_with_another_closing_timing_designs_its_own_closing_step(table) -> None:
    """Stop, walk on with another step timing, stop again, all within a step whose landing is
    fixed: the steps ahead start from the same place and time both times, but the second
    stop closes on the timing of the newest command (0.8 s), the first on the walk's 0.5 s."""
    gen = PatternGenerator(table=table, whole_body=False)
    script: dict[int, Command] = {
        0: VelocityCommand(0.1, step_duration=0.5, double_support=0.1),
        103: StopCommand(),
        104: VelocityCommand(0.0625),
        105: StopCommand(),
    }
    closings = set()
    for one in designed_warm_and_cold(gen, script, 112):
        assert [item_values(i) for i in one.warm.references.items] == [
            item_values(i) for i in one.fresh.references.items
        ], one.k
        closings.add(one.started.upper.closing_timing)
    assert len(closings - {None}) == 2  # the two stops closed with two timings (the premise)


def test_an_adjustment_in_the_book_changes_the_steps_designed_ahead(table) -> None:
    gen = PatternGenerator(table=table, whole_body=False)
    gen.submit(VelocityCommand(0.2))
    for _ in range(50):
        gen.cycle()
    state, setup = gen.state, gen.setup
    before = design(setup, state)  # remembered
    ahead = next(i for i in before.references.items if isinstance(i, Step) and i not in state.committed)
    key = setup.key(ahead.t_begin)
    moved = dataclasses.replace(state, book=state.book.with_offset(key, (0.0, 0.01)))
    after, fresh = design(setup, moved), design(cold(setup), moved)
    assert [item_values(i) for i in after.references.items] == [
        item_values(i) for i in fresh.references.items
    ]
    shifted = next(i for i in after.references.items if isinstance(i, Step) and setup.key(i.t_begin) == key)
    assert shifted.target.y == pytest.approx(ahead.target.y + 0.01)


def test_feet_sampled_by_stretches_equal_the_item_by_item_sampling(table) -> None:
    gen = PatternGenerator(table=table, whole_body=False)
    rng = np.random.default_rng(3)
    replanned = 0
    for k in range(260):
        if k in COMMANDS:
            gen.submit(COMMANDS[k])
        gen.cycle()
        references = gen.state.references
        assert references is not None
        items = references.items
        replanned += any(isinstance(i, Step) and i.plan.before is not None for i in items)
        t = np.concatenate([references.t, gen.t + rng.uniform(-0.05, 0.8, 6), [gen.t]])  # unsorted
        fast = feet_reference(items, gen.state.feet, t, 0.05)
        slow = _feet_item_by_item(items, gen.state.feet, t, 0.05)
        assert same_bits(fast.pose, slow.pose) and same_bits(fast.velocity, slow.velocity)
    assert replanned > 0


def test_zmp_corners_remembered_are_those_of_the_items() -> None:
    feet = (Pose2D(0.0, 0.1), Pose2D(0.0, -0.1))
    a = Step.design(Side.LEFT, 0.0, 0.1, 0.6, 0.05, feet[1], feet[0], Pose2D(0.2, 0.1), 0.1, 0.9)
    b = Step.design(Side.LEFT, 0.0, 0.1, 0.6, 0.05, feet[1], feet[0], Pose2D(0.3, 0.1), 0.1, 0.9)
    t = np.linspace(0.0, 1.0, 11)
    for items in ((a,), (b,), (a,)):
        bt, bp = zmp_breakpoints(items)
        expected = np.column_stack([np.interp(t, bt, bp[:, 0]), np.interp(t, bt, bp[:, 1])])
        assert same_bits(zmp_reference(items, t), expected)


def test_landing_records_set_at_once_equal_one_after_the_other() -> None:
    book = LandingBook().with_commanded(3, Pose2D(0.1, 0.0)).with_commanded(5, Pose2D(0.2, 0.0))
    book = book.with_offset(5, (0.01, 0.0)).with_offset(7, (0.0, 0.02))
    commanded = ((5, Pose2D(0.3, 0.0)), (9, Pose2D(0.4, 0.0)))
    offsets = ((7, (0.0, 0.03)),)
    one_by_one = book
    for key, pose in commanded:
        one_by_one = one_by_one.with_commanded(key, pose)
    for key, offset in offsets:
        one_by_one = one_by_one.with_offset(key, offset)
    assert book.with_records(commanded, offsets) == one_by_one


def test_plain_float_cubics_equal_the_array_ones() -> None:
    rng = np.random.default_rng(5)
    for _ in range(200):
        t0 = float(rng.uniform(0.0, 5.0))
        t1 = t0 + float(rng.uniform(0.05, 1.0))
        p0, v0, p1 = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        delta, D = p1 - p0, t1 - t0  # the formula of hermite_cubic, in numpy
        c2 = (3.0 * delta - (2.0 * v0 + 0.0) * D) / D**2
        c3 = (-2.0 * delta + (v0 + 0.0) * D) / D**3
        cubic = hermite_cubic(t0, t1, p0, v0, p1)
        assert same_bits(cubic.c, np.stack([p0, v0, c2, c3]))
        for t in (t0 - 0.1, t0, float(rng.uniform(t0, t1)), t1, t1 + 0.1):
            position, velocity = cubic_state(cubic, t)
            assert same_bits(np.array(position), evaluate_cubic(cubic, np.array([t]), 0)[0])
            assert same_bits(np.array(velocity), evaluate_cubic(cubic, np.array([t]), 1)[0])
        late = t1 + np.array([0.3, 0.0, 0.1])  # all at or past the end: the held end
        tau = np.full((3, 1), D)
        assert same_bits(
            evaluate_cubic(cubic, late, 0),
            cubic.c[0] + tau * (cubic.c[1] + tau * (cubic.c[2] + tau * cubic.c[3])),
        )
    scalar = Cubic(0.0, 1.0, np.array([1.0, 2.0, 3.0, 4.0]))
    assert evaluate_cubic(scalar, np.array([2.0, 3.0]), 0).shape == (2, 1)


def test_a_full_memo_starts_afresh() -> None:
    memo: Memo[int, int] = Memo(size=3)
    for k in range(7):
        memo.put(k, k)
        assert len(memo) <= 3
        assert memo.get(k) == k
