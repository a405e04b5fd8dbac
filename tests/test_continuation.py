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
from helpers import LateWorker, SyncWorker, forward_command, open_loop_walk
from shortcycle.closed_loop import WalkingController
from shortcycle.closed_loop import realtime as rt
from shortcycle.footsteps.footstep import Side
from shortcycle.footsteps.step import Step
from shortcycle.generation.generator import PatternGenerator
from shortcycle.parameters import LandingParameters
from shortcycle.planning import submit_due
from shortcycle.scenario_library import builtin_scenarios
from shortcycle.scenarios import Scenario, TimedCommand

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


def commitments(gen: PatternGenerator) -> tuple:
    """What the next cycles are bound to: the steps (side, times, target to 1 mm) and stop
    periods begun and not ended (a standing rest is designed anew from each cycle's start,
    its times are not), the number of footsteps still waiting and the stop request."""
    rows: list[tuple] = []
    for item in gen.state.committed:
        if item.t_end <= gen.t:
            continue
        if isinstance(item, Step):
            target = (round(item.target.x, 3), round(item.target.y, 3))
            rows.append(("step", item.swing_side, round(item.t_begin, 9), round(item.t_end, 9), target))
        elif item.is_stop:
            rows.append(("stop", round(item.t_begin, 9), round(item.t_end, 9)))
    return tuple(rows), len(gen.state.upper.pending), gen.state.upper.stopping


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
    assert not any(e.kind == "adjusted" for e in continued.events[len(gen.events) :])


def test_a_continued_cycle_reports_the_com_velocity_and_acceleration_of_its_plan(table) -> None:
    """A continued segment's CoM velocity and acceleration are the plan's (the closed loop takes
    the pattern's acceleration out of the accelerometer's reading to estimate the tilt): at
    every cycle of a step in place, those of a cycle generated from the same state instead,
    which plans the same motion again, to within what a central difference of 10 ms leaves
    of a cubic (jerk ~10 m/s³: T²/6 · 10 = 0.2 mm/s; the acceleration's difference is exact
    on a cubic) and what the new plan changes (the walk is steady: the model error and the
    start state move little from one cycle to the next; measured 0.7 mm/s and 0.04 m/s² at
    most): 5 mm/s, and 0.1 m/s², a tenth of the sway's 0.9 m/s² peak. The CoM sways at up
    to 0.25 m/s there: zeros fail."""
    scenario = builtin_scenarios()["in-place"]
    gen, pending = PatternGenerator(table=table), list(scenario.commands)
    velocity, acceleration = [], []
    while gen.t < 2.5:
        submit_due(gen, pending)
        if gen.t > 1.5:
            generated, continued = gen.fork().cycle(), gen.fork().continuation()
            velocity.append((generated.com_velocity, continued.com_velocity))
            acceleration.append((generated.com_acceleration, continued.com_acceleration))
        gen.cycle()
    for pairs, moving, bound in ((velocity, 0.1, 5e-3), (acceleration, 0.5, 0.1)):
        planned, played = np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
        assert np.abs(planned).max() > moving  # the bound below means something
        np.testing.assert_allclose(played, planned, rtol=0, atol=bound)


@pytest.mark.parametrize("depth", [1, 4, 40])
def test_continued_cycles_move_the_plan_on_by_their_samples(stepping, depth) -> None:
    """After ``depth`` continued cycles the stage's plan, seen from the new start, is the
    generated plan from ``depth`` cycles (n samples each) further on: torso and CoM rows
    held past its end, the jerk zero there; the next main pass starts after the plan's jerk
    of the sample before (the jerk a generated cycle would leave)."""
    gen, _, _ = stepping
    plan, n = gen.state.stage.plan, gen.setup.n_segment
    branch = gen.fork()
    for _ in range(depth):
        branch.continuation()
    moved = branch.state.stage.plan
    rows = plan.torso.shape[0]
    ahead = np.minimum(np.arange(rows) + depth * n, rows - 1)  # held past the end
    np.testing.assert_array_equal(moved.torso, plan.torso[ahead])
    np.testing.assert_array_equal(moved.com, plan.com[ahead])
    inside = np.arange(plan.jerk.shape[0]) + depth * n < plan.jerk.shape[0]
    np.testing.assert_array_equal(moved.jerk[inside], plan.jerk[depth * n :])
    assert not moved.jerk[~inside].any()
    before = depth * n - 1 + n  # the sample before the next start, in the generated plan
    expected = plan.jerk[before] if before < plan.jerk.shape[0] else np.zeros(2)
    np.testing.assert_array_equal(branch.state.com.u_prev, expected)


@pytest.mark.parametrize("name", ["forward", "quick-steps"])
def test_continued_cycles_bind_the_walk_as_generated_cycles_do(table, name) -> None:
    """From every cycle of a footstep walk and of a velocity walk with its stop, 1, 3 and 10
    cycles continued (60 from every tenth: 1.2 s) leave the steps, the stop periods, the
    footsteps waiting and the stop request as that many generated cycles do; a run of
    cycles in which a command arrives is skipped (a continuation leaves it queued). Some
    runs cross the end of quick-steps' stop period, where a continuation leaves nothing
    committed (choosing "after the last committed item" re-fixed the old stop and step there,
    and the stop request was lost)."""
    scenario = builtin_scenarios()[name]
    gen, pending = PatternGenerator(table=table), list(scenario.commands)
    arrivals = [c.t for c in scenario.commands]
    submit_due(gen, pending)
    gen.cycle()
    cycles = round(scenario.duration / gen.params.gait.cycle) - 1
    generated, branches = [], []
    for _ in range(cycles):
        generated.append(commitments(gen))
        branches.append(gen.fork())
        submit_due(gen, pending)
        gen.cycle()
    generated.append(commitments(gen))
    compared = 0
    for depth, stride in ((1, 1), (3, 1), (10, 1), (60, 10)):
        for k in range(0, len(branches) - depth, stride):
            start, t0 = branches[k], branches[k].t
            if any(t0 - 1e-9 <= t < t0 + depth * gen.params.gait.cycle - 1e-9 for t in arrivals):
                continue
            branch = start.fork()
            for _ in range(depth):
                branch.continuation()
            assert commitments(branch) == generated[k + depth], f"from t = {t0:.2f} s, {depth} continued"
            compared += 1
    assert compared > 2.5 * cycles  # most runs have no command in them


@pytest.mark.parametrize("depth", [1, 2, 3])
def test_the_cycle_after_continued_cycles_stays_within_the_adjustment_bound(stepping, depth) -> None:
    """Every start of a continuation run over one step of the in-place walk (through the
    step's beginning, its swing and its landing)."""
    gen, pending, t_begin = stepping
    base, worst = gen.fork(), []
    todo = list(pending)
    while base.t < t_begin + base.params.gait.step_duration:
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
    land within 3 cm of where they were commanded. Measured: 42 and 24 mm (31 and 24 when every
    try of the adjustment was generated: seed 1 meets a landing the free-leg limits hold at
    3.0 s), 2.1 cm; with the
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
    command = forward_command(2)
    walk = Scenario("fake-walk", "two steps", (TimedCommand(0.0, command),), DURATION)
    controller = WalkingController(gen, backend, follow_floor=False, tilt_term=False)
    result = controller.run(walk, realtime=rt.RealtimeOptions(pace=False))
    assert not result.fell and result.realtime is not None
    assert result.realtime["late_generations"] > 0.7 * CYCLES
    errors = [float(m) for e in gen.events for m in re.findall(r"ZMP error ([0-9.]+) mm", e.message)]
    assert max(errors, default=0.0) <= 50.0
    soles = backend.sole_positions()[:, :2]
    landed = {f.side: (f.pose.x, f.pose.y) for f in command.footsteps}  # the last of each foot
    np.testing.assert_allclose(soles, [landed[Side.LEFT], landed[Side.RIGHT]], rtol=0, atol=0.03)


@pytest.mark.slow
def test_in_mujoco_the_robot_steps_on_with_four_generations_in_five_late(monkeypatch, tmp_path) -> None:
    """``walk in-place --realtime`` in MuJoCo, 80 % of the generations late (seeded, the
    clock not pacing: the machine's load plays no part): no fall, every late one counted.
    Before the continuation fixed the steps begun in it and moved its plan on, this run fell
    (at 8.4 s), and 4 of 9 did at 70 to 90 % late (3 seeds each)."""
    import json

    from shortcycle.cli import main

    rng = random.Random(1)
    hold = tuple(k for k in range(1, 600) if rng.random() < 0.8)
    monkeypatch.setattr(rt, "start_worker", lambda kind, planner: LateWorker(planner, hold))

    class Unpaced(rt.WallClock):
        def __init__(self, dt: float, pace: bool = True) -> None:
            super().__init__(dt, pace=False)

    monkeypatch.setattr(rt, "WallClock", Unpaced)
    assert main(["walk", "in-place", "--realtime", "--no-video", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    cycles = summary["realtime"]["cycles"]
    assert not summary["fell"] and cycles == round(summary["scenario"]["duration_s"] / 0.02)
    assert summary["realtime"]["late_generations"] == sum(1 for k in hold if k <= cycles)
