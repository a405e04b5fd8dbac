"""The tries of the foot placement adjustment (Sec. 7): a try is generated only when the
landing, as the region and the free-leg limits let it move, changes the ZMP; the expected
change is checked against the change the generation again really makes."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from shortcycle.generation import cycle as core
from shortcycle.generation import tries
from shortcycle.generation.adjustment import LandingShift, worst_error
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.setup import GeneratorSetup
from shortcycle.generation.state import CycleInputs, GeneratorState
from shortcycle.parameters import Parameters
from shortcycle.planning import submit_due
from shortcycle.preview.controller import PreviewController, simulate_preview
from shortcycle.scenarios import load_scenario


def worst(attempt: core.Attempt) -> float:
    """The size of the worst ZMP error the adjustment checks [m]."""
    errors = attempt.zmp_errors
    assert errors is not None
    return float(np.linalg.norm(worst_error(errors)))


def test_the_reference_response_is_the_change_of_the_preview_loop(table) -> None:
    """Against the plain numpy recursion run twice, on a reference and on it changed."""
    controller = PreviewController(table, 72, 160)
    rng = np.random.default_rng(3)
    zh = 0.8
    q0, u_prev = rng.normal(0.0, 0.05, (3, 2)), rng.normal(0.0, 0.5, 2)
    pref = rng.normal(0.0, 0.05, (controller.n_reference, 2))
    change = np.zeros_like(pref)
    change[37:] = (0.03, -0.02)  # a landing moved, from its touch-down on
    change[:72] -= rng.normal(0.0, 0.005, (72, 2))  # and a model error changed
    gains = controller.gains(zh)
    n = 6
    runs = [simulate_preview(gains, q0, u_prev, r, n - 1)[0] for r in (pref, pref + change)]
    c = np.array([1.0, 0.0, -gains.zh / gains.gravity])
    expected = np.einsum("i,kia->ka", c, runs[1] - runs[0])
    np.testing.assert_allclose(controller.reference_response(zh, change, n), expected, atol=1e-12)


@dataclass(frozen=True)
class FirstTry:
    """The first try of the adjustment in one cycle of a walk, planned whole."""

    setup: GeneratorSetup
    state: GeneratorState
    inputs: CycleInputs
    attempt: core.Attempt
    shift: LandingShift
    start: GeneratorState
    taken: core.Taken
    planned: core.Plan


def first_tries(table, name: str) -> Iterator[FirstTry]:
    """Walk the scenario ``name`` with the generator; at each cycle whose first generation
    asks for a landing shift, its first try (start state, commands taken, design)."""
    scenario = load_scenario(name)
    gen = PatternGenerator(table=table)
    pending = list(scenario.commands)
    for _ in range(round(scenario.duration / 0.02)):
        submit_due(gen, pending)
        setup, state, inputs = gen.setup, gen.state, gen.inputs()
        attempt = core.generate(setup, state, inputs)
        shift = tries.adjustment_shift(setup, attempt)
        if shift is not None:
            start = tries.retry_state(setup, state, attempt, shift)
            taken = core.take(setup, start, inputs)
            yield FirstTry(setup, state, inputs, attempt, shift, start, taken, core.plan(setup, taken))
        gen.cycle()


def test_a_skipped_try_would_not_have_moved_the_error_by_the_stall_limit(table) -> None:
    """On 0.25 s steps whose landings the free-leg limits hold back, every try the
    adjustment asks for is generated here anyway and compared with the expected change."""
    predicted, one_step, actual = [], [], []
    for one in first_tries(table, "quick-steps"):
        setup, state, attempt, start = one.setup, one.state, one.attempt, one.start
        after = tries.planned_move(setup, attempt, one.planned)
        assert after.size < 1.0  # the limits hold these landings back (the test's premise)
        predicted.append(tries.expected_change(setup, state, attempt, start, after.reference))
        moved = tries.landing_moved(setup, attempt, one.taken, one.shift)
        one_step.append(
            np.nan if moved is None else tries.expected_change(setup, state, attempt, start, moved.reference)
        )
        retry = core.generate(setup, start, one.inputs, one.planned)
        actual.append(worst(retry) - worst(attempt))
    predicted_, one_step_, actual_ = np.array(predicted), np.array(one_step), np.array(actual)
    assert len(actual_) > 50  # the ZMP error leaves ptor in most single supports of this walk
    skipped = np.abs(predicted_) < tries.STALLED
    assert skipped.sum() > 0.5 * len(actual_)  # the limits hold most of these landings
    # The premise of the skip: those tries would have changed the worst error by less than
    # STALLED (measured: 0.66 mm at most).
    assert np.all(np.abs(actual_[skipped]) < tries.STALLED)
    held = ~np.isnan(one_step_) & (np.abs(one_step_) < tries.STALLED)
    assert np.all(np.abs(actual_[held]) < tries.STALLED)
    # The linear response leaves out the multibody share of a barely moved swing (measured
    # 0.03 mm apart at the median).
    assert np.median(np.abs(predicted_ - actual_)) < 1e-4


def generations(table, name: str) -> tuple[list[int], list[str]]:
    """The generations of each cycle of the scenario ``name``, and the adjustment's messages."""
    scenario = load_scenario(name)
    gen = PatternGenerator(table=table)
    pending = list(scenario.commands)
    attempts = []
    for _ in range(round(scenario.duration / 0.02)):
        submit_due(gen, pending)
        gen.cycle()
        attempts.append(gen.attempts)
    return attempts, [e.message for e in gen.events if e.kind == "adjusted"]


def test_tries_held_by_the_limits_are_not_generated(table) -> None:
    """quick-steps asked for about 0.27 tries per cycle before the skip, each one a whole
    generation that left the landing where it was."""
    attempts, messages = generations(table, "quick-steps")
    assert np.mean(attempts) < 1.05
    # Its one adjustment is held by the limits after its first try: the second, predicted to
    # leave the landing and the error where the first put them, is not taken (taking it
    # wound the landing's offset up from 82 to 141 mm, all of it held back).
    assert messages and all(m.endswith("(1 try, 1 generated)") for m in messages), messages


def test_a_generation_again_whose_legs_leave_their_reach_is_not_taken(table, monkeypatch) -> None:
    """The cycles of ``quick-side`` that generate again, with every generation after the first
    made to report a leg out of reach (as the IK reports it): the first generation stands,
    bit for bit; where the first one's legs were out of reach too, the second is taken as
    before."""
    import dataclasses

    real = core.generate
    checked = 0
    for setup, state, inputs, free in _generating_again(table, 2):
        checked += 1
        for first_clamped in (False, True):
            calls: list[core.Attempt] = []

            def clamping(*args, _first=first_clamped, _calls=calls, **kwargs):
                result = real(*args, **kwargs)
                if _calls or _first:
                    result = dataclasses.replace(
                        result, state=dataclasses.replace(result.state, leg_clamped=True)
                    )
                _calls.append(result)
                return result

            monkeypatch.setattr(core, "generate", clamping)
            out = core.cycle(setup, state, inputs)
            monkeypatch.setattr(core, "generate", real)
            if first_clamped:
                assert out.attempts == free.attempts
                np.testing.assert_array_equal(out.segment.zmp_gen, free.segment.zmp_gen)
            else:
                assert out.attempts == len(calls) == 2  # one generated again, dropped (it ran: counted)
                np.testing.assert_array_equal(out.segment.zmp_gen, calls[0].segment.zmp_gen)
                assert not any(e.kind == "adjusted" for e in out.state.events)
    assert checked == 2


def _generating_again(
    table, count: int
) -> Iterator[tuple[GeneratorSetup, GeneratorState, CycleInputs, core.CycleResult]]:
    """The first ``count`` cycles of ``quick-side`` whose adjustment generates again: their
    setup, start state, inputs and the cycle as it runs (the walk goes on between them)."""
    scenario = load_scenario("quick-side")
    gen = PatternGenerator(table=table)
    pending = list(scenario.commands)
    found = 0
    for _ in range(round(scenario.duration / 0.02)):
        submit_due(gen, pending)
        setup, state, inputs = gen.setup, gen.state, gen.inputs()
        free = core.cycle(setup, state, inputs)
        if free.attempts > 1:
            found += 1
            yield setup, state, inputs, free
            if found == count:
                return
        gen.cycle()


def test_no_try_starts_that_would_end_past_the_deadline(table) -> None:
    """The cycles of ``quick-side`` whose adjustment tries again: with a deadline already
    past, only the first generation is made and the event says why; with one far ahead,
    the cycle is bit for bit the one without a deadline."""
    import dataclasses
    import time

    checked = 0
    for setup, state, inputs, free in _generating_again(table, 3):
        checked += 1
        past = core.cycle(setup, state, dataclasses.replace(inputs, deadline=time.monotonic() - 1.0))
        assert past.attempts == 1
        cut = [e.message for e in past.state.events if e.kind == "tries-cut"]
        assert len(cut) == 1 and cut[0].endswith("the deadline left no time to generate again")
        assert not any(e.kind == "adjusted" for e in past.state.events)  # no landing moved
        ahead = core.cycle(setup, state, dataclasses.replace(inputs, deadline=time.monotonic() + 60.0))
        assert ahead.attempts == free.attempts
        for name in ("joints", "base_pose", "zmp_gen", "feet"):
            np.testing.assert_array_equal(getattr(ahead.segment, name), getattr(free.segment, name))
    assert checked == 3  # three of the walk's cycles tried again, each checked


def test_the_errors_of_a_small_move_are_predicted_as_generated(table) -> None:
    """The premise of trying moves below PREDICTED_MOVE on predicted errors: on the quick
    side steps (landings moved by the adjustment every step), the worst error predicted for
    each such try against the worst error of that try generated."""
    apart = []
    for one in first_tries(table, "quick-side"):
        setup, attempt, start = one.setup, one.attempt, one.start
        whole = tries.planned_move(setup, attempt, one.planned)
        moved = tries.landing_moved(setup, attempt, one.taken, one.shift)
        if moved is None or moved.size >= 1.0:  # as the adjustment places it
            moved = whole
        if whole.size < tries.PREDICTED_MOVE:
            predicted = tries.predicted_errors(setup, one.state, attempt, start, moved.reference)
            assert predicted is not None
            retry = core.generate(setup, start, one.inputs, one.planned)
            apart.append(abs(float(np.linalg.norm(worst_error(predicted))) - worst(retry)))
    apart_ = np.array(apart)
    assert len(apart_) > 50  # the side steps adjust in most single supports
    # Finer than STALLED at the median, or the stall judged on predictions would be noise
    # (measured 0.4 mm); within half of ptor at worst, so that a try still moves the error
    # the way the generation would (measured 5.7 mm; the next cycle starts from the
    # generated error anyway).
    ptor = Parameters().landing.zmp_tolerance
    assert np.median(apart_) < tries.STALLED
    assert apart_.max() < 0.5 * ptor


def test_small_moves_are_generated_once_larger_ones_each(table, monkeypatch) -> None:
    """The quick side steps, whose tries move landings by 0.3 to 140 mm: with every move
    tried on predicted errors, no cycle generates more than twice, although some cycles try
    several landings; with every move generated, some cycle generates three times or more."""
    monkeypatch.setattr(core, "PREDICTED_MOVE", float("inf"))
    attempts, messages = generations(table, "quick-side")
    assert max(attempts) == 2
    assert any("tries, 1 generated" in m for m in messages)
    monkeypatch.setattr(core, "PREDICTED_MOVE", 0.0)
    attempts, messages = generations(table, "quick-side")
    assert max(attempts) >= 3 and not any("tries, 1 generated" in m for m in messages)


def test_the_next_landing_moves_for_its_own_touch_down(table) -> None:
    """The quick side steps' first step began at 0 s (its stance of 1.6 s, lift-off at
    1.6 s) and lands at 1.81 s; at 1.78 s its landing is fixed (after te) and the
    adjustment moves the next one, which touches down at 2.06 s. Eqs. (16)-(18): the shift,
    put on the reference from that touch-down on, moves the ZMP of the next sample by the
    dP of eq. (20), here checked by the recursion of eq. (8) run on the shifted reference.
    (The touch-down was taken one step's duration after the step in progress ends, at
    3.64 s, past the preview: the shifts asked were 2 to 13 m, clamped to the region.)"""
    from shortcycle.footsteps.step import Step
    from shortcycle.generation.adjustment import zmp_change

    scenario = load_scenario("quick-side")
    gen = PatternGenerator(table=table)
    pending = list(scenario.commands)
    while gen.t < 1.78 - 1e-9:
        submit_due(gen, pending)
        gen.cycle()
    setup, state = gen.setup, gen.state
    attempt = core.generate(setup, state, gen.inputs())
    shift = tries.adjustment_shift(setup, attempt)
    assert shift is not None and attempt.zmp_errors is not None
    references = attempt.state.references
    assert references is not None
    moved = next(i for i in references.items if isinstance(i, Step) and abs(i.t_begin - shift.t_begin) < 1e-9)
    assert abs(moved.t_land - 2.06) < 1e-9  # the next step, not the one in the air
    p = setup.params
    l = round((moved.t_land - state.t) / p.preview.dt)
    gains = setup.main.gains(attempt.state.com_height)
    assert l < gains.n_preview  # within the preview: a gain that answers
    change = np.zeros((1 + gains.n_preview, 2))
    change[l:] = shift.shift
    q, _ = simulate_preview(gains, np.zeros((3, 2)), np.zeros(2), change, 1)
    c = np.array([1.0, 0.0, -gains.zh / gains.gravity])
    wanted = zmp_change(worst_error(attempt.zmp_errors), p.landing.zmp_tolerance)
    np.testing.assert_allclose(c @ q[1], wanted, rtol=1e-9, atol=1e-12)
    assert float(np.linalg.norm(shift.shift)) < 0.1  # a move the landing region can make


def test_every_generation_that_ran_is_counted_one_dropped_as_unreliable_too(table, monkeypatch) -> None:
    """A generation again dropped as unreliable had run (its time is in the cycle's
    ``tries_ms``) but was not counted in ``attempts``, which ``bench`` reports as the
    generations of a cycle. Every generation again dropped here: counted still."""
    monkeypatch.setattr(core, "_unreliable", lambda kept, retry: True)
    gen, pending = PatternGenerator(table=table), list(load_scenario("quick-side").commands)
    dropped = 0
    while gen.t < 3.0:
        submit_due(gen, pending)
        gen.cycle()
        assert gen.attempts == len(gen.tries_ms)  # one time span per generation run
        dropped += gen.attempts - 1
    assert dropped > 0  # the side steps' adjustment generated again (and dropped it)
