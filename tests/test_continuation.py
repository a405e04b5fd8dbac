"""The continuation (a late or failed generation: the previous plan goes on) leaves the
generator where a generated cycle would: a step that begins while the plan is continued is
fixed, not designed a second time, and the cycle after a run of continued cycles starts
from the plan as it stands then.

Each check compares two ways of reaching the same time: generating every cycle, and
continuing some of them. On the in-place walk, a step designed anew after its beginning
was continued put a 100 mm multibody ZMP error into the next cycle (and landings tens of
metres away into the adjustment); the real-time loop beside a busy machine fell of it.
"""

from __future__ import annotations

import random
import re

import numpy as np
import pytest

from fake_backend import KinematicBackend
from helpers import SyncWorker, forward_command, open_loop_walk
from shortcycle.closed_loop import WalkingController
from shortcycle.closed_loop import realtime as rt
from shortcycle.footsteps.step import Step
from shortcycle.generation.generator import PatternGenerator
from shortcycle.parameters import LandingParameters
from shortcycle.planning import submit_due
from shortcycle.scenarios import Scenario, TimedCommand, builtin_scenarios

#: The adjustment's bound on the ZMP error, ptor of eq. (20) [m]: the plan continued for a
#: few cycles must leave the next generation within it (measured at most 10.4 mm on the
#: in-place walk, 19.2 mm on walk-tour's fastest steps; the bug gave 100 to 140 mm).
PTOR = LandingParameters().zmp_tolerance


def worst_error(segment) -> float:
    """Largest multibody ZMP error of a generated segment [m]."""
    return float(np.abs(segment.zmp_gen - segment.zmp_ref).max())


def timeline(gen: PatternGenerator) -> list[tuple]:
    """The committed items not ended: kind, times, and the steps' side and target."""
    rows = []
    for item in gen.state.committed:
        if item.t_end <= gen.t:
            continue  # ended: the next cycle retires it (a continuation already has)
        row: tuple = (type(item).__name__, round(item.t_begin, 9), round(item.t_end, 9))
        if isinstance(item, Step):
            row += (item.swing_side, round(item.target.x, 9), round(item.target.y, 9))
        rows.append(row)
    return rows


@pytest.fixture(scope="module")
def stepping(table):
    """The in-place walk generated up to the first cycle in which a step begins: the
    generator there, the commands still to send, and that step's beginning [s]."""
    scenario = builtin_scenarios()["in-place"]
    gen, pending = PatternGenerator(table=table), list(scenario.commands)
    submit_due(gen, pending)
    gen.cycle()
    while True:
        submit_due(gen, pending)
        t0, t1 = gen.t, gen.t + gen.params.gait.cycle
        begins = [
            i.t_begin for i in gen.state.references.items if isinstance(i, Step) and t0 <= i.t_begin < t1
        ]
        if begins and gen.t > 1.0:  # past the walk's start
            return gen, pending, begins[0]
        gen.cycle()


def test_a_step_that_begins_in_a_continued_cycle_is_fixed_as_a_generated_cycle_fixes_it(stepping) -> None:
    gen, pending, _ = stepping
    generated, continued = gen.fork(), gen.fork()
    generated.cycle()
    continued.continuation()
    assert timeline(continued) == timeline(generated)
    assert continued.state.upper.pending == generated.state.upper.pending  # its footstep is taken
    for g in (generated, continued):
        submit_due(g, list(pending))
    after_generated, after_continued = generated.cycle(), continued.cycle()
    # the next design has the same steps, and its pattern stays within the adjustment's bound
    steps = [
        [(s.swing_side, round(s.t_begin, 9), round(s.target.x, 9), round(s.target.y, 9)) for s in items]
        for items in (
            [i for i in g.state.references.items if isinstance(i, Step)] for g in (generated, continued)
        )
    ]
    assert steps[0] == steps[1]
    assert worst_error(after_generated) <= PTOR
    assert worst_error(after_continued) <= PTOR
    assert not any(e.kind == "adjusted" for e in continued.events)


@pytest.mark.parametrize("depth", [1, 2, 3])
def test_the_cycle_after_continued_cycles_stays_within_the_adjustment_bound(stepping, depth) -> None:
    """Every start of a continuation run over one step of the in-place walk (through the
    step's beginning, its swing and its landing)."""
    gen, pending, t_begin = stepping
    base, worst = gen.fork(), []
    todo = list(pending)
    while base.t < t_begin + 0.8:
        branch = base.fork()
        for _ in range(depth):
            branch.continuation()
        submit_due(branch, list(todo))
        worst.append(worst_error(branch.cycle()))
        submit_due(base, todo)
        base.cycle()
    assert max(worst) <= PTOR


DURATION = 5.0  # the fake walk of test_realtime.py: start, two steps, the closing step [s]
CYCLES = round(DURATION / 0.02)


@pytest.fixture(scope="module")
def open_loop(table):
    return open_loop_walk(table, CYCLES)


@pytest.mark.parametrize("seed", [1, 3])
def test_in_real_time_four_late_generations_in_five_leave_the_walk_as_planned(
    monkeypatch, table, open_loop, seed
) -> None:
    """The real-time loop on the perfect fake (test_realtime.py), 80 % of the results held
    back past their tu (seeded): no adjustment sees a ZMP error beyond 50 mm, and the feet
    land within 3 cm of where they were commanded. Measured: 31 and 24 mm, 2.1 cm; with the
    begun step designed anew the errors were 300 and 1560 mm, a foot 18 and 20 cm short.
    The tilt term is off: the fake's accelerometer (its base's second difference, spikes of
    3 g) misleads the attitude estimate it reads by some millimetres."""

    def zmp(t, soles, loaded):
        return np.array([np.interp(t - 0.001, open_loop["t"], open_loop["zmp"][:, i]) for i in range(2)])

    backend = KinematicBackend(zmp=zmp)
    rng = random.Random(seed)
    hold = tuple(k for k in range(1, CYCLES + 1) if rng.random() < 0.8)
    monkeypatch.setattr(rt, "start_worker", lambda kind, planner: SyncWorker(planner, hold))
    gen = PatternGenerator(table=table)
    walk = Scenario("fake-walk", "two steps", (TimedCommand(0.0, forward_command(2)),), DURATION)
    controller = WalkingController(gen, backend, follow_floor=False, tilt_term=False)
    result = controller.run(walk, realtime=rt.RealtimeOptions(pace=False))
    assert not result.fell and result.realtime is not None
    assert result.realtime["late_generations"] > 0.7 * CYCLES
    errors = [float(m) for e in gen.events for m in re.findall(r"ZMP error ([0-9.]+) mm", e.message)]
    assert max(errors, default=0.0) <= 50.0
    soles = backend.sole_positions()[:, :2]
    np.testing.assert_allclose(soles, [(0.4, 0.095), (0.4, -0.095)], rtol=0, atol=0.03)
