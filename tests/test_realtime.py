"""Real-time mode (closed_loop/realtime.py) on the fake robot of fake_backend.py.

Most tests replace the worker by one that serves each request at once, in the loop's
thread (``SyncWorker``), so that what arrives by ``tu`` is decided by the test, not by the
machine's load: the logic of the real-time loop is then checked exactly. On the perfect
fake the real-time loop must reproduce the open-loop pattern (the generator alone), as
the lock-step loop does (test_closed_loop_fast.py): the end of each cycle is played
towards the cycle's own continuation instead of the next generation's first sample, and
nothing may show of it. A result held back past ``tu`` must be dropped and the
continuation played. A command's latency is the wait for the next ``ts`` plus one cycle.
One test runs the real process worker, paced by the wall clock.
"""

from __future__ import annotations

import logging
import os

import numpy as np
import pytest

from fake_backend import KinematicBackend
from helpers import SyncWorker, forward_command, open_loop_walk
from shortcycle.closed_loop import WalkingController
from shortcycle.closed_loop import realtime as rt
from shortcycle.closed_loop import worker as wk
from shortcycle.footsteps.commands import VelocityCommand
from shortcycle.generation.generator import PatternGenerator
from shortcycle.scenarios import Scenario, TimedCommand

DURATION = 5.0  # start (1.6 s), two steps of 0.8 s, the closing step, standing [s]
CYCLES = round(DURATION / 0.02)
#: Agreement with the open-loop pattern on the perfect fake [m]: test_closed_loop_fast.py
#: measures 2e-12 m between the patterns; a 1 ms misalignment gives 2e-4 m.
SAME_PATTERN = 1e-6


@pytest.fixture(scope="module")
def open_loop(table):
    return open_loop_walk(table, CYCLES)


def perfect_robot(open_loop) -> KinematicBackend:
    """The fake measuring the open-loop ZMP, one period late as an observation is."""

    def zmp(t, soles, loaded):
        return np.array([np.interp(t - 0.001, open_loop["t"], open_loop["zmp"][:, i]) for i in range(2)])

    return KinematicBackend(zmp=zmp)


def scenario(*extra: TimedCommand) -> Scenario:
    commands = (TimedCommand(0.0, forward_command(2)), *extra)
    return Scenario("fake-walk", "two steps", tuple(sorted(commands, key=lambda c: c.t)), DURATION)


def run_sync(monkeypatch, table, backend, walk, hold=(), pace=False, follow_floor=True, worker=SyncWorker):
    monkeypatch.setattr(rt, "start_worker", lambda kind, planner: worker(planner, hold))
    gen = PatternGenerator(table=table)
    controller = WalkingController(gen, backend, follow_floor=follow_floor)
    result = controller.run(walk, realtime=rt.RealtimeOptions(pace=pace))
    return gen, result


def test_in_real_time_a_perfect_robot_walks_the_open_loop_pattern(monkeypatch, table, open_loop) -> None:
    backend = perfect_robot(open_loop)
    # the floor taken as level, as in test_closed_loop_fast.py's perfect robot (the fake's
    # accelerometer is not a physical one)
    gen, result = run_sync(monkeypatch, table, backend, scenario(), follow_floor=False)
    figures = result.realtime
    assert figures is not None and figures["late_generations"] == 0 and figures["cycles"] == CYCLES
    assert not result.fell and result.sim_time == pytest.approx(DURATION, abs=1e-9)
    assert not any(e.kind in ("adjusted", "continued") for e in gen.events)
    # each cycle's compute time: the first, made before the clock, and every request's
    assert len(result.generation_ms) == 1 + CYCLES and min(result.generation_ms) > 0.0
    np.testing.assert_allclose(result.pattern.stack("joints"), open_loop["joints"], rtol=0, atol=SAME_PATTERN)
    # what was played: the base the commanded legs carried, at every sample, where the
    # lock-step loop puts it (test_closed_loop_fast.py), so the cycles' ends joined up
    base = np.array(result.log.base)
    mid = 20 * np.arange(CYCLES) + 10
    np.testing.assert_allclose(base[mid, :3], open_loop["base"][1::2, :3], rtol=0, atol=1e-4)
    assert np.abs(np.array(result.log.correction)).max() <= SAME_PATTERN


def test_a_late_generation_is_dropped_and_the_continuation_plays(monkeypatch, table, open_loop) -> None:
    """The result of request 96 (the cycle from t = 1.92 s, mid-swing) comes after its tu."""
    backend = perfect_robot(open_loop)
    gen, result = run_sync(monkeypatch, table, backend, scenario(), hold=(96,))
    assert result.realtime is not None and result.realtime["late_generations"] == 1
    assert result.deadline_misses == 1 and not result.fell
    continued = [e.t for e in gen.events if e.kind == "continued"]
    assert continued == pytest.approx([1.92])
    t = result.pattern.stack("t")
    late = np.isclose(t, 1.92) | np.isclose(t, 1.93)
    zmp_gen, zmp_ref = result.pattern.stack("zmp_gen"), result.pattern.stack("zmp_ref")
    # the continuation does not recompute the multibody ZMP: the reference stands in for it,
    # which no generated cycle of this walk matches exactly
    np.testing.assert_array_equal(zmp_gen[late], zmp_ref[late])
    assert np.abs(zmp_gen[~late] - zmp_ref[~late]).max(axis=1).min() > 0.0
    # the plan went on: the feet landed where commanded, as in the lock-step loop's test of
    # continued cycles (test_closed_loop_fast.py), within the fake's 1e-4 m (KINEMATIC there)
    soles = backend.sole_positions()[:, :2]
    np.testing.assert_allclose(soles, [(0.4, 0.095), (0.4, -0.095)], rtol=0, atol=1e-4)
    base = np.array(result.log.base)
    assert np.abs(np.diff(base[:, :3], axis=0)).max() <= 4e-4  # no jump (0.37 mm per ms open loop)


def test_the_first_cycle_made_before_the_clock_starts_is_not_held_to_the_deadline(
    monkeypatch, table, open_loop
) -> None:
    """Nothing plays while the first cycle is generated: 0.3 s there is no deadline miss
    (on a busy machine it was counted, one more miss than continued cycles), and it is not
    paced time: ``wall_over_simulated`` is the paced periods' (a first run that loaded the
    compiled kernels there reported 1.45 for a loop that kept 1 ms periods)."""
    import time

    from shortcycle.walk_command import _realtime_summary

    original = PatternGenerator.cycle
    calls = []
    slow = 0.3  # [s]: 6 % of the walk's 5 s

    def slow_first(self, com_deviation=None):
        calls.append(self.t)
        if len(calls) == 1:
            time.sleep(slow)
        return original(self, com_deviation)

    monkeypatch.setattr(PatternGenerator, "cycle", slow_first)
    _, result = run_sync(monkeypatch, table, perfect_robot(open_loop), scenario(), follow_floor=False)
    assert calls == [0.0]  # the worker generates the others (it runs core.cycle itself)
    assert result.deadline_misses == 0 and result.realtime["late_generations"] == 0
    assert not result.fell
    figures = result.realtime
    assert figures["prepared_s"] >= slow
    # the two parts make the run's wall time, up to what follows the last period (the result)
    assert 0.0 <= result.wall_time - (figures["prepared_s"] + figures["paced_s"]) < 0.1
    summary = _realtime_summary(result)
    assert summary is not None
    assert summary["wall_over_simulated"] == pytest.approx(figures["paced_s"] / result.sim_time, rel=1e-12)


def test_the_loop_asks_for_a_larger_share_of_the_cpu_and_gives_it_back(monkeypatch, table, open_loop) -> None:
    """Where the system allows it the run's niceness is NICENESS and the old one comes back
    after; where it does not, the run goes on and says so (``niceness`` None); a process run
    with a niceness above 0 (``nice``) keeps it."""
    import os

    before = os.getpriority(os.PRIO_PROCESS, 0)
    _, result = run_sync(monkeypatch, table, perfect_robot(open_loop), scenario())
    assert os.getpriority(os.PRIO_PROCESS, 0) == before
    allowed = result.realtime["niceness"] is not None
    expected = before if before > 0 else min(before, rt.NICENESS)
    assert result.realtime["niceness"] == (expected if allowed else None)
    asked: list[int] = []
    with monkeypatch.context() as m:
        m.setattr(rt.os, "getpriority", lambda which, who: 19)  # as under nice -n 19
        m.setattr(rt.os, "setpriority", lambda which, who, value: asked.append(value))
        assert rt.raised_priority(rt.NICENESS) == 19 and asked == []

    def refused(*args) -> None:
        raise PermissionError("not permitted")

    monkeypatch.setattr(rt.os, "setpriority", refused)  # as for a user without the right
    assert rt.raised_priority(rt.NICENESS) == (None if before > rt.NICENESS else before)
    assert os.getpriority(os.PRIO_PROCESS, 0) == before


def test_a_command_reaches_the_robot_at_the_next_ts_plus_one_cycle(monkeypatch, table, open_loop) -> None:
    """Received in the period that ends at 3.005 s, sent with the request at ts = 3.02 s,
    its cycle takes over at tu = 3.04 s: its first period ends at 3.041 s, 36 ms later.
    Paced, each request is due at its ``tu`` on the wall clock, one cycle after the last's,
    and the worker's cycle is given that less what its playbacks take (and the send)."""
    import time

    sent: list[tuple[float, float | None, float]] = []
    deadlines: list[float | None] = []
    cycle = wk.core.cycle

    def recording_cycle(setup, state, inputs):
        deadlines.append(inputs.deadline)
        return cycle(setup, state, inputs)

    monkeypatch.setattr(wk.core, "cycle", recording_cycle)

    class Recording(SyncWorker):
        def submit(self, request) -> None:
            sent.append((time.monotonic(), request.due, self.planner.finishing_s))
            super().submit(request)

    backend = perfect_robot(open_loop)
    walk = scenario(TimedCommand(3.005, VelocityCommand(0.1, 0.0, 0.0)))
    _, result = run_sync(monkeypatch, table, backend, walk, pace=True, worker=Recording)
    latency = result.realtime["command_latency_ms"]
    assert list(latency["simulated_per_command"].values()) == [pytest.approx(36.0, abs=1e-6)]
    (wall,) = latency["per_command"].values()
    assert wall > 0.0 and latency["median"] == wall
    due = np.array([d for _, d, _ in sent], dtype=float)
    assert len(sent) == CYCLES  # one at each ts (the first cycle was made before the clock)
    np.testing.assert_allclose(np.diff(due), 0.02, rtol=0, atol=1e-9)
    # the first request goes at the clock's start, the first ts, and is due a cycle later
    assert 0.0 < due[0] - sent[0][0] <= 0.02
    expected = [d - finishing - wk.SEND_MARGIN for _, d, finishing in sent]
    assert deadlines[0] is None  # the first cycle, made before the clock starts
    assert deadlines[1:] == expected
    assert sent[0][2] > 0.0  # the first request's allowance came from the warm-up playback


@pytest.mark.slow
def test_the_process_worker_keeps_a_paced_loop(table, open_loop) -> None:
    """The real worker process on the perfect fake, paced by the wall clock: each late cycle
    (if the machine made any late) was played by the continuation and counted; the feet land
    where commanded; and if every cycle, joined to the next, arrived before its last 10 ms
    were played (``joined_in_tail`` 0), the walk is the open loop's."""
    backend = perfect_robot(open_loop)
    gen = PatternGenerator(table=table)
    result = WalkingController(gen, backend).run(scenario(), realtime=rt.RealtimeOptions(worker="process"))
    figures = result.realtime
    assert figures is not None and not result.fell
    continued = [e for e in gen.events if e.kind == "continued"]
    assert figures["late_generations"] == len(continued)
    assert figures["cycles"] == CYCLES and figures["periods"] == round(DURATION / backend.dt)
    assert figures["generation_latency_ms"]["median"] > 0.0
    soles = backend.sole_positions()[:, :2]
    np.testing.assert_allclose(soles, [(0.4, 0.095), (0.4, -0.095)], rtol=0, atol=1e-4)
    if not continued and figures["joined_in_tail"] == 0:
        np.testing.assert_allclose(
            result.pattern.stack("joints"), open_loop["joints"], rtol=0, atol=SAME_PATTERN
        )


@pytest.mark.slow
def test_beside_a_cpu_hog_the_robot_keeps_walking_and_late_cycles_are_continued(table, tmp_path) -> None:
    """``shortcycle walk --realtime`` of four steps in place and the stop (7 s) in MuJoCo with a
    busy process on every CPU: no fall; every late generation was played by the
    continuation, and counted. (``table``: the gain table cached before the hogs start.)"""
    import json
    import multiprocessing
    import os

    from shortcycle.cli import main
    from shortcycle.robot.robot_file import JVRC1

    y = 0.5 * JVRC1.parameters().gait.foot_spacing  # [m]
    steps = "".join(
        f'{{ side = "{side}", x = 0.0, y = {sign * y} }}, ' for side, sign in [("left", 1), ("right", -1)] * 2
    )
    scenario = tmp_path / "steps.toml"
    scenario.write_text(f'duration = 7.0\n[[command]]\nt = 0.0\ntype = "footsteps"\nsteps = [{steps}]\n')
    stop = multiprocessing.get_context("spawn").Event()
    hogs = [
        multiprocessing.get_context("spawn").Process(target=_busy, args=(stop,), daemon=True)
        for _ in range(len(os.sched_getaffinity(0)))
    ]
    for hog in hogs:
        hog.start()
    try:
        code = main(["walk", str(scenario), "--realtime", "--no-video", "--out", str(tmp_path / "walk")])
    finally:
        stop.set()
        for hog in hogs:
            hog.join(timeout=5.0)
    summary = json.loads((tmp_path / "walk" / "summary.json").read_text())
    assert code == 0 and not summary["fell"]
    figures = summary["realtime"]
    continued = [e for e in summary["events"] if e["kind"] == "continued"]
    assert figures["late_generations"] == len(continued) == summary["deadline_misses"]
    assert figures["cycles"] == round(summary["scenario"]["duration_s"] / 0.02)
    assert (tmp_path / "walk" / "realtime.png").stat().st_size > 10_000


def _busy(stop) -> None:
    """Burn a CPU until ``stop`` is set."""
    while not stop.is_set():
        sum(range(10_000))


class SlowPlanner:
    """Serves a request by waiting a while, then sending back a large arrival, as a late
    generation with a continued plan does."""

    def serve(self, request):
        import time

        time.sleep(0.05)
        yield wk.Arrival(request.ticket, "result", None, "x" * 1_000_000, time.monotonic())


@pytest.mark.parametrize("kind", ["process", "thread"])
def test_large_requests_piling_up_neither_block_the_loop_nor_get_served_stale(kind) -> None:
    """Ten requests of 1 MB each sent at once, before the loop reads anything: the sends
    return (the worker receives as they come), and of those waiting only the newest is
    served. A thread watches for a deadlock; 60 s is far beyond the 0.1 s of serving."""
    import threading

    worker = rt.start_worker(kind, SlowPlanner())  # type: ignore[arg-type]
    served: list[int] = []

    def loop() -> None:
        big = np.zeros(125_000)  # 1 MB
        for ticket in range(10):
            worker.submit(wk.Request(ticket, "result", big, big, None, big))  # type: ignore[arg-type]
        while not served or served[-1] != 9:
            arrival = worker.poll()
            if arrival is not None:
                served.append(arrival.ticket)

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    thread.join(timeout=60.0)
    assert not thread.is_alive()  # (a stuck worker is left to die with the test process)
    worker.close()
    assert served[-1] == 9 and len(served) < 10 and served == sorted(served)


def test_a_ctrl_c_while_the_loop_prepares_closes_the_worker_and_gives_the_niceness_back(
    monkeypatch, table, open_loop
) -> None:
    """A Ctrl-C in the collection before the clock starts (about 30 ms) left the worker
    running, the loop pinned to one core and its niceness raised: all were undone only
    from the clock's start on."""
    closed = []

    class Closing(SyncWorker):
        def close(self) -> None:
            closed.append(True)
            super().close()

    def interrupted() -> None:
        raise KeyboardInterrupt

    before = os.getpriority(os.PRIO_PROCESS, 0)
    monkeypatch.setattr(rt.gc, "freeze", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_sync(monkeypatch, table, perfect_robot(open_loop), scenario(), worker=Closing)
    assert closed == [True]
    assert os.getpriority(os.PRIO_PROCESS, 0) == before


class _PlaybackError(Exception):
    """Raised by a playback in the test."""


def test_a_playback_that_raises_in_the_worker_is_a_failure_and_the_walk_goes_on(
    monkeypatch, table, open_loop, caplog
) -> None:
    """Not only the cycle: whatever the worker does for a request may raise; the request
    then gets a "failed" arrival, the loop plays the fallback and reports why."""
    calls = {"n": 0}
    prepare = wk.Planner.prepare

    def sometimes(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 40:  # a request well into the walk
            raise _PlaybackError("the playback broke")
        return prepare(self, *args, **kwargs)

    monkeypatch.setattr(wk.Planner, "prepare", sometimes)
    backend = perfect_robot(open_loop)
    with caplog.at_level(logging.ERROR, logger="shortcycle"):
        gen, result = run_sync(monkeypatch, table, backend, scenario())
    assert len(result.failures) == 1 and "_PlaybackError: the playback broke" in result.failures[0]
    # recorded as the lock-step loop records it: a failure, then the continuation, and its traceback
    kinds = [e.kind for e in gen.events]
    assert kinds.count("failed") == 1 and kinds.index("failed") < kinds.index("continued")
    assert any("Traceback" in r.getMessage() and "in sometimes" in r.getMessage() for r in caplog.records)
    assert result.realtime is not None and result.realtime["late_generations"] == 0
    assert result.stop_reason is None and not result.fell
    soles = backend.sole_positions()[:, :2]  # the plan went on: the feet landed as commanded
    np.testing.assert_allclose(soles, [(0.4, 0.095), (0.4, -0.095)], rtol=0, atol=1e-4)


class _DyingWorker(SyncWorker):
    """Stops (as a thread that ended or a process that died) when its ``dies_at``-th request
    comes (its kept cycles go with it); None: never."""

    def __init__(self, planner, hold=(), dies_at=None) -> None:
        super().__init__(planner, hold)
        self.dies_at, self.dead, self.requests = dies_at, False, 0

    def submit(self, request) -> None:
        self.requests += 1
        if self.dead or self.requests == self.dies_at:
            self.dead = True
            return
        super().submit(request)

    def poll(self):
        if self.dead:
            raise wk.WorkerLostError("the generation thread ended")
        return super().poll()


def test_a_worker_that_stops_is_started_again_and_the_walk_goes_on(monkeypatch, table, open_loop) -> None:
    started: list[_DyingWorker] = []

    def start(kind, planner):
        started.append(_DyingWorker(planner, dies_at=60 if not started else None))  # at t = 1.18 s
        return started[-1]

    monkeypatch.setattr(rt, "start_worker", start)
    backend = perfect_robot(open_loop)
    gen = PatternGenerator(table=table)
    result = WalkingController(gen, backend).run(scenario(), realtime=rt.RealtimeOptions(pace=False))
    assert len(started) == 2 and result.realtime is not None and result.realtime["worker_restarts"] == 1
    assert len(result.failures) == 1 and "the generation thread ended" in result.failures[0]
    assert result.stop_reason is None and not result.fell
    assert result.sim_time == pytest.approx(DURATION, abs=1e-9)
    soles = backend.sole_positions()[:, :2]
    np.testing.assert_allclose(soles, [(0.4, 0.095), (0.4, -0.095)], rtol=0, atol=1e-4)


def test_a_worker_that_keeps_stopping_ends_the_run_saying_why(monkeypatch, table, open_loop) -> None:
    monkeypatch.setattr(rt, "start_worker", lambda kind, planner: _DyingWorker(planner, dies_at=3))
    result = WalkingController(PatternGenerator(table=table), perfect_robot(open_loop)).run(
        scenario(), realtime=rt.RealtimeOptions(pace=False)
    )
    assert result.realtime is not None and result.realtime["worker_restarts"] == rt.MAX_WORKER_RESTARTS
    assert result.stop_reason is not None and "stopped 4 times" in result.stop_reason
    assert len(result.failures) == rt.MAX_WORKER_RESTARTS + 1 and result.sim_time < DURATION


def test_a_worker_process_that_died_is_reported_not_raised(table) -> None:
    """The pipe of a dead process: ``poll`` says it is lost (with the exit code), ``submit``
    does not raise."""
    import os
    import signal
    import time

    worker = rt.start_worker("process", SlowPlanner())  # type: ignore[arg-type]
    assert isinstance(worker, wk.ProcessWorker) and worker.pid is not None
    os.kill(worker.pid, signal.SIGKILL)
    time.sleep(0.2)
    big = np.zeros(2)
    worker.submit(wk.Request(1, "result", big, big, None, big))  # type: ignore[arg-type]
    with pytest.raises(wk.WorkerLostError, match="exit code -9"):
        for _ in range(100):
            worker.poll()
            time.sleep(0.01)
    worker.close()


def _unreadable() -> None:
    raise RuntimeError("cannot be read back")


class _Unreadable:
    """Pickles, but cannot be unpickled."""

    def __reduce__(self):
        return (_unreadable, ())


def test_a_request_the_worker_process_cannot_read_ends_it_and_the_loop_is_told(capfd) -> None:
    """The worker's receiving thread ended on any error but a closed pipe, leaving the
    process alive and deaf: every cycle late, the worker never started again. It ends the
    process now, which the loop sees as a lost worker (and starts another)."""
    import time

    worker = rt.start_worker("process", SlowPlanner())  # type: ignore[arg-type]
    assert isinstance(worker, wk.ProcessWorker)
    worker.submit(_Unreadable())  # type: ignore[arg-type]
    with pytest.raises(wk.WorkerLostError, match="exit code 0"):
        for _ in range(500):
            worker.poll()
            time.sleep(0.01)
    worker.close()
    assert "could not read a request" in capfd.readouterr().err


def test_until_ends_the_run_at_a_cycle_as_at_the_scenarios_end(monkeypatch, table, open_loop) -> None:
    """A viewer closed, Ctrl-C in a live drive: the run ends before the next cycle and its
    result is whole (what was played, no failure)."""
    asked = {"n": 0}

    def until() -> bool:  # asked before each cycle after the first
        asked["n"] += 1
        return asked["n"] >= 50

    monkeypatch.setattr(rt, "start_worker", lambda kind, planner: SyncWorker(planner))
    gen = PatternGenerator(table=table)
    options = rt.RealtimeOptions(pace=False, until=until)
    result = WalkingController(gen, perfect_robot(open_loop)).run(scenario(), realtime=options)
    assert result.sim_time == pytest.approx(50 * 0.02, abs=1e-9) and len(result.pattern.stack("t")) == 100
    assert result.stop_reason is None and not result.failures and not result.fell
    assert result.realtime is not None and result.realtime["cycles"] == 50
    # ended at once (a viewer closed while the run prepared): one cycle, whole figures
    options = rt.RealtimeOptions(pace=False, until=lambda: True)
    result = WalkingController(PatternGenerator(table=table), perfect_robot(open_loop)).run(
        scenario(), realtime=options
    )
    assert result.realtime is not None and result.realtime["cycles"] == 1
    assert result.realtime["loop_period_ms"]["median"] is not None


@pytest.mark.slow
def test_a_worker_process_that_dies_mid_walk_is_forked_again_and_the_walk_goes_on(
    monkeypatch, table, open_loop
) -> None:
    """The real process worker, paced: its process exits at request 30 (as one the
    out-of-memory killer took); the loop records it, forks a new worker, and the feet land
    where commanded."""
    import os

    serve = wk.Planner.serve

    def dying(self, request):
        if request.ticket == 30:
            os._exit(1)
        yield from serve(self, request)

    monkeypatch.setattr(wk.Planner, "serve", dying)  # in the forked workers too
    cpus = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    backend = perfect_robot(open_loop)
    gen = PatternGenerator(table=table)
    result = WalkingController(gen, backend).run(scenario(), realtime=rt.RealtimeOptions(worker="process"))
    assert result.realtime is not None and result.realtime["worker_restarts"] == 1
    assert len(result.failures) == 1 and "the generation process ended (exit code 1)" in result.failures[0]
    assert result.stop_reason is None and not result.fell
    soles = backend.sole_positions()[:, :2]
    np.testing.assert_allclose(soles, [(0.4, 0.095), (0.4, -0.095)], rtol=0, atol=1e-4)
    if cpus is not None:  # the loop's CPUs given back, after two workers
        assert os.sched_getaffinity(0) == cpus
