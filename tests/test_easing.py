"""An eased velocity change (footsteps/shaping.py): it reaches the step in the air only as
far as the ZMP tolerance allows, the rest goes to the next step, and the foot placement
adjustment is left for what it is for."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from shortcycle.exceptions import CommandError, ScenarioError
from shortcycle.footsteps.commands import VelocityCommand, validate_velocity
from shortcycle.footsteps.footstep import Pose2D
from shortcycle.footsteps.shaping import landing_reach, towards
from shortcycle.footsteps.step import Step
from shortcycle.generation.design import touchdown_response
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.whole_body_stage import LOOK_AHEAD
from shortcycle.preview.controller import simulate_preview
from shortcycle.scenarios import parse_scenario

finite = st.floats(-1.0, 1.0)


@given(finite, finite, finite, finite, st.floats(0.0, 2.0))
def test_towards_moves_at_most_the_reach_along_the_way(x0, y0, x1, y1, reach) -> None:
    before, requested = Pose2D(x0, y0, 0.1), Pose2D(x1, y1, 0.4)
    moved = towards(before, requested, reach)
    distance = math.hypot(x1 - x0, y1 - y0)
    assert math.hypot(moved.x - x0, moved.y - y0) <= min(reach, distance) + 1e-12
    if distance <= reach:
        assert moved == requested
    else:  # on the segment, at the reach
        assert math.hypot(moved.x - x0, moved.y - y0) == pytest.approx(reach)
        cross = (moved.x - x0) * (y1 - y0) - (moved.y - y0) * (x1 - x0)
        assert abs(cross) < 1e-9
    assert moved.yaw == 0.4  # the yaw is the free-leg limits'


def test_the_reach_is_what_the_tolerance_leaves_over_the_response() -> None:
    assert landing_reach(0.1, 0.02, 0.005) == pytest.approx(0.15)
    assert landing_reach(0.1, 0.02, 0.03) == 0.0  # the error already fills ptor
    assert landing_reach(0.0, 0.02, 0.0) == math.inf  # a touch-down beyond the preview


def test_the_touchdown_response_is_that_of_the_preview_loop(table) -> None:
    """Against the plain numpy recursion run on a reference and on it moved by 1 m from
    the touch-down on, from the same start."""
    gen = PatternGenerator(table=table)
    setup, zh = gen.setup, 0.8
    m, N = setup.n_segment + LOOK_AHEAD, setup.main.n_preview
    gains = setup.main.gains(zh)
    c = np.array([1.0, 0.0, -gains.zh / gains.gravity])
    rng = np.random.default_rng(5)
    q0, u_prev = rng.normal(0.0, 0.05, (3, 1)), rng.normal(0.0, 0.5, 1)
    pref = rng.normal(0.0, 0.05, (N + m - 1, 1))
    for lead in (0.02, 0.1, 0.3, 0.8):
        l = round(lead / setup.params.preview.dt)
        moved = pref.copy()
        moved[l:] += 1.0
        runs = [simulate_preview(gains, q0, u_prev, r, m - 1)[0] for r in (pref, moved)]
        change = np.einsum("i,kia->ka", c, runs[1] - runs[0])[:, 0] - (moved - pref)[:m, 0]
        assert touchdown_response(setup, zh, lead) == pytest.approx(float(np.max(np.abs(change))), abs=1e-12)
    assert touchdown_response(setup, zh, 2.0) == 0.0  # beyond the preview


def _walk(table, eased: bool) -> tuple[PatternGenerator, list[dict[int, Pose2D]], list[float]]:
    """The sudden change of Figs. 9/10 (0.05 m steps backwards, then 0.2 m forwards in a
    single support) with the command eased or not: the landings of every step per cycle and
    the worst ZMP error."""
    gen = PatternGenerator(table=table)
    T = gen.params.gait.step_duration
    gen.submit(VelocityCommand(vx=-0.05 / T, eased=eased))
    landings, errors = [], []
    while gen.t < 7.0 - 1e-9:
        if abs(gen.t - 4.06) < 1e-9:
            gen.submit(VelocityCommand(vx=0.2 / T, eased=eased))
        segment = gen.cycle()
        assert segment.zmp_gen is not None
        errors.append(float(np.max(np.linalg.norm(segment.zmp_gen - segment.zmp_ref, axis=1))))
        items = () if gen.last_references is None else gen.last_references.items
        landings.append({round(s.t_begin / 0.01): s.target for s in items if isinstance(s, Step)})
    return gen, landings, errors


def test_an_eased_sudden_change_stays_within_ptor_without_the_adjustment(table) -> None:
    """Not eased, the change throws the landing in the air at once and the adjustment
    pulls it back (Fig. 10); eased, the landing moves as far as ptor allows and the rest goes
    to the next step, which takes the new 0.2 m stride from where this one lands."""
    plain, _, _ = _walk(table, eased=False)
    gen, landings, errors = _walk(table, eased=True)
    ptor = gen.params.landing.zmp_tolerance
    assert sum(e.kind == "adjusted" for e in plain.events) >= 1
    assert sum(e.kind == "adjusted" for e in gen.events) == 0
    assert max(errors) < ptor + 1e-3  # 1 mm for what the cart-table response leaves out
    # the step in the air when the command changed: left in place by at least half the change
    k = round(4.06 / 0.02)
    key = next(key for key, pose in landings[k].items() if key * 0.01 < 4.06 < key * 0.01 + 0.8)
    last = [c for c in landings if key in c][-1]  # its landing when it touched down
    before, after = landings[k - 1][key], last[key]
    assert 0.0 <= after.x - before.x < 0.5 * 0.25
    # the next step of the other foot strides 0.2 m ahead of it
    later = min(k2 for k2 in last if k2 > key)
    assert last[later].x - after.x == pytest.approx(0.2, abs=1e-6)


def test_eased_is_a_boolean_in_commands_and_scenario_files() -> None:
    with pytest.raises(CommandError, match="eased"):
        validate_velocity(VelocityCommand(0.1, eased="yes"))  # type: ignore[arg-type]
    scenario = parse_scenario({"command": [{"t": 0.0, "type": "velocity", "vx": 0.1, "eased": True}]}, "test")
    command = scenario.commands[0].command
    assert isinstance(command, VelocityCommand) and command.eased
    with pytest.raises(ScenarioError, match=r"command\[0\]\.eased"):
        parse_scenario({"command": [{"t": 0.0, "type": "velocity", "eased": 1}]}, "test")
