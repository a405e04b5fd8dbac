"""The generator's state is a value: it pickles, restores bit-identically in another process,
and a cycle leaves the state it started from untouched."""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys
import textwrap
from dataclasses import fields

import numpy as np
import pytest

from shortcycle.events import EventKind
from shortcycle.exceptions import InputError, ShortcycleError
from shortcycle.footsteps.commands import PostureCommand, VelocityCommand
from shortcycle.footsteps.footstep import Pose2D, Side
from shortcycle.footsteps.landing_book import LandingBook
from shortcycle.footsteps.landings import report_once
from shortcycle.generation import cycle as core
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.state import CycleInputs

#: The sudden change of Sec. 8.1: walking back, then a command forwards mid-swing.
BACK, FORWARD = VelocityCommand(vx=-0.0625), VelocityCommand(vx=0.25)


def _segment_arrays(segments) -> dict[str, np.ndarray]:
    out = {}
    for i, segment in enumerate(segments):
        for f in fields(segment):
            value = getattr(segment, f.name)
            if isinstance(value, np.ndarray):
                out[f"{i}_{f.name}"] = value
    return out


def test_state_pickled_mid_walk_gives_bit_identical_segments_in_a_fresh_process(table, tmp_path) -> None:
    gen = PatternGenerator(table=table)
    gen.submit(BACK)
    while gen.t < 4.04 - 1e-9:
        gen.cycle()
    (tmp_path / "state.pkl").write_bytes(pickle.dumps(gen.state))
    gen.submit(FORWARD)  # the landing of the step in the air jumps: the adjustment retries
    here = [gen.cycle() for _ in range(8)]
    assert any(e.kind is EventKind.ADJUSTED for e in gen.events), "the check needs the retries exercised"
    script = textwrap.dedent(
        f"""
        import pickle, numpy as np
        from dataclasses import fields
        from shortcycle.footsteps.commands import VelocityCommand
        from shortcycle.generation.generator import PatternGenerator
        gen = PatternGenerator()
        gen.state = pickle.loads(open({str(tmp_path / "state.pkl")!r}, "rb").read())
        gen.submit(VelocityCommand(vx=0.25))
        out = {{}}
        for i in range(8):
            segment = gen.cycle()
            for f in fields(segment):
                value = getattr(segment, f.name)
                if isinstance(value, np.ndarray):
                    out[f"{{i}}_{{f.name}}"] = value
        np.savez({str(tmp_path / "there.npz")!r}, **out)
        """
    )
    subprocess.run([sys.executable, "-c", script], check=True, capture_output=True, timeout=300)
    there = np.load(tmp_path / "there.npz")
    mine = _segment_arrays(here)
    assert set(there.files) == set(mine)
    for name, value in mine.items():
        assert np.array_equal(value, there[name]), name


def test_a_cycle_leaves_its_start_state_untouched(table) -> None:
    gen = PatternGenerator(table=table)
    gen.submit(BACK)
    while gen.t < 4.04 - 1e-9:
        gen.cycle()
    start = gen.state
    before = pickle.dumps(start)
    inputs = CycleInputs((FORWARD,))
    first = core.cycle(gen.setup, start, inputs)
    second = core.cycle(gen.setup, start, inputs)
    assert pickle.dumps(start) == before  # nothing of the start changed, retries included
    assert first.attempts > 1
    for name, value in _segment_arrays([first.segment]).items():
        assert np.array_equal(value, _segment_arrays([second.segment])[name]), name


def test_state_arrays_are_read_only(table) -> None:
    gen = PatternGenerator(table=table)
    gen.submit(BACK)
    for _ in range(10):
        gen.cycle()
    state = gen.state
    assert state.stage is not None
    for array in (state.com.q, state.stage.q_previous, state.stage.torso.position, state.stage.plan.torso):
        with pytest.raises(ValueError):
            array[0] = 1.0


def test_a_submitted_command_cannot_change_afterwards(table) -> None:
    gen, twin = PatternGenerator(table=table), PatternGenerator(table=table)
    joints = {"WAIST_Y": 0.3}
    gen.submit(PostureCommand(joints=joints))
    twin.submit(PostureCommand(joints={"WAIST_Y": 0.3}))
    joints["WAIST_Y"] = -0.3  # after submit: must not reach the pattern
    for _ in range(60):
        a, b = gen.cycle(), twin.cycle()
    np.testing.assert_array_equal(a.upper_joints, b.upper_joints)


@pytest.mark.parametrize(
    "delta", [np.array([0.01]), np.array([0.01, 0.0, 0.0]), np.array([np.nan, 0.0]), "ab", np.zeros((2, 1))]
)
def test_torso_correction_must_be_two_finite_numbers(table, delta) -> None:
    gen = PatternGenerator(table=table)
    before = gen.state
    with pytest.raises(InputError, match="delta_xy"):
        gen.apply_torso_correction(delta)
    assert gen.state is before


def test_non_finite_initial_feet_are_refused(table) -> None:
    feet = {Side.LEFT: Pose2D(0.0, 0.095), Side.RIGHT: Pose2D(float("nan"), -0.095)}
    with pytest.raises(InputError, match=r"feet\[right\]"):
        PatternGenerator(table=table, feet=feet)


def test_com_deviation_must_have_its_shape(table) -> None:
    gen = PatternGenerator(table=table)
    with pytest.raises(InputError, match="com_deviation"):
        gen.cycle(np.zeros(2))


def test_an_event_reported_in_a_discarded_attempt_is_reported_again() -> None:
    seen: list[str] = []
    book = LandingBook()
    kept = report_once(book, 7, EventKind.CLAMPED, "clamped once", lambda kind, m: seen.append(m))
    # the attempt that reported it is discarded: its book is dropped, the start's book is used again
    report_once(book, 7, EventKind.CLAMPED, "clamped once", lambda kind, m: seen.append(m))
    report_once(kept, 7, EventKind.CLAMPED, "clamped once", lambda kind, m: seen.append(m))
    assert seen == ["clamped once", "clamped once"]


def test_every_error_of_the_package_is_a_shortcycle_error(table) -> None:
    gen = PatternGenerator(table=table, whole_body=False)
    with pytest.raises(ShortcycleError):
        gen.apply_torso_correction(np.zeros(2))
    with pytest.raises(ShortcycleError):
        gen.continuation()
    with pytest.raises(ShortcycleError):
        PatternGenerator(table=table, start_method="forward")


def test_fork_is_independent(table) -> None:
    gen = PatternGenerator(table=table)
    gen.submit(BACK)
    for _ in range(30):
        gen.cycle()
    other = gen.fork()
    other.submit(copy.deepcopy(FORWARD))
    for _ in range(20):
        other.cycle()
    assert gen.t == pytest.approx(0.6) and other.t == pytest.approx(1.0)


def test_state_arrays_stay_read_only_after_a_round_trip_through_pickle(table) -> None:
    gen = PatternGenerator(table=table)
    gen.submit(BACK)
    for _ in range(10):
        gen.cycle()
    state = pickle.loads(pickle.dumps(gen.state))
    assert state.stage is not None
    for array in (state.com.q, state.stage.q_previous, state.stage.torso.velocity, state.references.zmp_ref):
        with pytest.raises(ValueError):
            array[0] = 1.0


def test_a_posture_command_with_a_read_only_mapping_is_accepted(table) -> None:
    from types import MappingProxyType

    gen = PatternGenerator(table=table)
    gen.submit(PostureCommand(joints=MappingProxyType({"WAIST_Y": 0.2})))
    for _ in range(60):
        segment = gen.cycle()
    index = gen.robot.upper_body_joints.index("WAIST_Y")
    assert segment.upper_joints[-1, index] > 0.1  # on its way to 0.2 within the transition


def test_a_state_of_another_kind_of_generator_is_refused(table) -> None:
    cart_table = PatternGenerator(table=table, whole_body=False)
    with pytest.raises(InputError, match="state"):
        PatternGenerator(table=table).state = cart_table.state
