"""Real-time mode: the 1 ms loop paced by the wall clock, the generation running beside it.

The paper's timing (Sec. 5) for real: at ``ts`` the loop hands the generator its inputs
and goes on playing the current pattern; the new pattern is used at ``tu = ts + 20 ms``
only if it has arrived by then; otherwise the previous plan goes on (the continuation,
computed at ``ts`` from the same state) and the late result is dropped when it comes.

The loop (:func:`run_realtime`) uses two pieces: the wall clock that paces it
(:mod:`.clock`) and the generation worker beside it (:mod:`.worker`).

A real robot whose ``Backend.step`` blocks until its own next control period needs no
:class:`WallClock` (pass ``pace=False``): the robot's clock paces the loop.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

from shortcycle.closed_loop.clock import Durations, WallClock
from shortcycle.closed_loop.guard import GenerationGuard
from shortcycle.closed_loop.playback import Playback
from shortcycle.closed_loop.timing import connect
from shortcycle.closed_loop.worker import (
    WORKERS,
    Arrival,
    Planned,
    Planner,
    PlaybackSettings,
    Request,
    WorkerLostError,
    start_worker,
)
from shortcycle.exceptions import CommandError, GenerationError, InputError
from shortcycle.generation import continuation as continued
from shortcycle.generation.segment import Segment

if TYPE_CHECKING:
    from shortcycle.closed_loop.controller import PushProfile, WalkingController, WalkResult
    from shortcycle.scenarios import Scenario, TimedCommand
    from shortcycle.simulation.backend import Observation

Array = NDArray[np.float64]
log = logging.getLogger("shortcycle")

#: Rows of the log streamed at a time, written within one control period (0.5 s: about 0.4
#: ms, the pattern's 25 segments as much; lock-step's 10 000 rows would hold the loop 12 ms).
REALTIME_LOG_BLOCK = 500


class CommandSource(Protocol):
    """Where a real-time run's commands come from (besides the scenario's, if any)."""

    def due(self, t: float) -> list[TimedCommand]:
        """The commands due by simulated time ``t`` [s] not handed out yet, in order."""
        ...


#: The niceness the real-time loop and its worker ask for (a lower value: a larger share of
#: the CPU against the other processes at the default 0; -10 weighs about 9 to 1).
NICENESS = -10


def raised_priority(niceness: int = NICENESS) -> int | None:
    """Ask for ``niceness`` for this process (inherited by the worker forked after it), unless
    it runs at a niceness above the default 0 (a user who asked for less, with ``nice``,
    keeps it); the niceness it had, to give back (:func:`restore_priority`), or None where the
    system does not allow it (raising it needs root or ``CAP_SYS_NICE``; the run goes on at
    the usual share, and ``summary.json`` says so)."""
    before = os.getpriority(os.PRIO_PROCESS, 0)
    if before <= niceness or before > 0:
        return before
    try:
        os.setpriority(os.PRIO_PROCESS, 0, niceness)
    except OSError:  # PermissionError without the right
        return None
    return before


def restore_priority(before: int | None) -> None:
    """Give back the niceness :func:`raised_priority` took (always allowed: it lowers it)."""
    if before is not None:
        with contextlib.suppress(OSError):
            os.setpriority(os.PRIO_PROCESS, 0, before)


@dataclass(frozen=True)
class RealtimeOptions:
    """How the closed loop runs in real time.

    Attributes:
        worker: "process" (the generator in a forked process, the default: measured the
            smaller jitter of the loop) or "thread" (a thread of this process).
        pace: Pace the loop by the wall clock (False for a backend whose ``step`` blocks
            until the robot's next period).
        source: A live source of commands (a driver at the keyboard), asked every period;
            None: the scenario's commands only.
        on_period: Called after every period with the simulated time [s], the segment
            playing and the last observation (a viewer's refresh); it must be quick.
        until: Asked before each cycle; True ends the run there, as at the scenario's end
            (a viewer closed, Ctrl-C at the keyboard); it must be quick.
    """

    worker: str = "process"
    pace: bool = True
    source: CommandSource | None = None
    on_period: Callable[[float, Segment, Observation], None] | None = None
    until: Callable[[], bool] | None = None

    def __post_init__(self) -> None:
        if self.worker not in WORKERS:
            raise InputError("worker", f"must be one of {', '.join(WORKERS)}, got {self.worker!r}")


@dataclass
class CommandRecord:
    """One command's way to the robot: its index among the commands received and its time
    [s]; when it was received (the end of the period that reached its time) and when the
    first period played from a pattern generated with it ended, in wall (monotonic) time
    [s] and in simulated time [s] (None until then)."""

    index: int
    t: float
    received: float
    received_t: float
    executed: float | None = None
    executed_t: float | None = None

    def latency_ms(self) -> float | None:
        """Wall time from its reception to its first period [ms]."""
        return None if self.executed is None else 1e3 * (self.executed - self.received)

    def simulated_latency_ms(self) -> float | None:
        """The same in simulated time [ms]."""
        return None if self.executed_t is None else 1e3 * (self.executed_t - self.received_t)


def run_realtime(
    controller: WalkingController,
    scenario: Scenario,
    options: RealtimeOptions,
    push: PushProfile | None = None,
    progress: Callable[[float], None] | None = None,
    stream_to: Path | None = None,
) -> WalkResult:
    """:meth:`WalkingController.run` in real time (see the module's docstring).

    At ``ts`` the loop sends the request and plays the cycle's playback, which the worker
    prepared with the cycle itself (joined to the cycle's own continuation). Each period it
    waits for the wall clock, receives the commands due by the simulated time, and takes
    what the worker sent; when the new cycle arrives, the rest of the current one is played
    joined to it, as in lock-step. At ``tu`` the generated cycle takes over if it arrived;
    otherwise the fallback (the continuation of the plan) does and the cycle counts as late;
    if not even that arrived, the loop continues the plan itself.
    """
    gen, feedback = controller.gen, controller.feedback
    run = controller.start(scenario, stream_to, REALTIME_LOG_BLOCK)
    guard = GenerationGuard(gen, controller.deadline, list(scenario.commands))
    current = guard.next_segment(on_deadline=False)  # the first cycle, before the clock starts
    settings = PlaybackSettings(run.dt, run.steps_per_sample, run.periods, controller.torque_feedforward)
    planner = Planner(gen.setup, settings)
    began = time.perf_counter()
    playback = planner.playback(current, gen.state, run.previous_q)
    # a cycle's two playbacks (its end joined to the next, the next ready to play) take about
    # twice this one: the first request's deadline allows for them
    planner.expect_finishing(2.0 * (time.perf_counter() - began))
    # the continuation's path once, its result dropped (the state is a value): what it calls
    # first is loaded now, here and in the worker forked after, not in the first cycles
    planner.continued(continued.shift_torso(gen.setup, gen.state, np.zeros(2)), run.previous_q)
    niceness = raised_priority()  # before the fork: the worker inherits it
    running_niceness = None if niceness is None else os.getpriority(os.PRIO_PROCESS, 0)
    try:
        worker = start_worker(options.worker, planner)
    except BaseException:  # a Ctrl-C in the fork too: the process's niceness given back
        restore_priority(niceness)
        raise
    clock = WallClock(run.period, options.pace)
    playing = Planned(current, gen.state, playback, None, run.previous_q)  # the cycle playing
    base: str | Planned = playing  # the same, or the name the worker keeps it by
    absorbed, start_of_cycle = np.zeros(2), np.zeros(2)
    latency_ms = Durations()
    records: list[CommandRecord] = []
    waiting: list[CommandRecord] = []  # received, queued, not yet in a cycle that took over
    carried: list[CommandRecord] = []  # in the cycle that just took over
    late = cycles = 0
    joined_in_tail = 0  # cycles whose joined playback came after their tail had begun
    period_in_cycle = 0
    stop_reason = None
    arrived: dict[str, Arrival] = {}
    ticket = 0
    submitted: dict[int, float] = {}  # monotonic time each request was sent [s]
    lost: str | None = None  # why the worker stopped, until it is started again
    restarts = 0

    def after_period(t: float) -> Playback | None:
        nonlocal carried, joined_in_tail, period_in_cycle, lost
        period_in_cycle += 1
        now = clock.wait()
        for record in carried:
            record.executed, record.executed_t = now, t
        carried = []
        pending = guard.pending
        due = []
        while pending and pending[0].t <= t + 1e-9:
            due.append(pending.pop(0))
        if options.source is not None:
            due.extend(options.source.due(t))
        for timed in due:
            record = CommandRecord(len(records), timed.t, now, t)
            records.append(record)
            try:
                gen.submit(timed.command)
                waiting.append(record)
            except CommandError:
                pass  # refused and reported in the generator's events
        joined = None
        try:
            while lost is None and (arrival := worker.poll()) is not None:
                if arrival.kind in ("result", "failed"):  # late ones too: from ts to the arrival
                    latency_ms.add(1e3 * (now - submitted.pop(arrival.ticket)))  # when the loop has it
                    if arrival.planned is not None and arrival.planned.result is not None:
                        guard.generation_ms.append(sum(arrival.planned.result.tries_ms))  # its cycle alone
                    for skipped in [k for k in submitted if k < arrival.ticket]:
                        del submitted[skipped]  # superseded before it was started: never served
                if arrival.ticket == ticket:  # an older ticket's is late: dropped
                    arrived[arrival.kind] = arrival
                    joined = arrival.joined or joined
        except WorkerLostError as exc:  # started again at the next request
            lost = str(exc)
        if options.on_period is not None and run.obs is not None:
            options.on_period(t, current, run.obs)
        if joined is not None and period_in_cycle > run.periods - run.steps_per_sample:
            joined_in_tail += 1
        return joined

    try:  # from here, whatever stops the run (a Ctrl-C in the collection too) closes the worker
        # what exists now (models, tables, the first cycle) lives as long as the run: out of the
        # collector's sight, so that its full collections are short (28 ms over everything)
        gc.collect()
        gc.freeze()
        prepared_s = time.perf_counter() - run.wall  # the first cycle, warm-ups, the worker's start
        clock.start()
        for _ in range(run.cycles):
            if cycles and options.until is not None and options.until():  # after one at least
                break
            run.pattern.append(current)
            prediction = connect(feedback, absorbed, start_of_cycle, controller.method, run.cycle)
            start_of_cycle = feedback.correction.copy()
            previous_q = playback.last_configuration.copy()
            previous_q[:2] += prediction.offset  # in the next cycle's frame
            inputs = gen.inputs(controller.deviation(run, current))
            if lost is not None:  # what it kept (the fallback, the last result) went with it
                reason = f"t = {gen.t:.2f} s: {lost}"
                log.error("the generation worker stopped, the plan went on: %s", reason)
                guard.failures.append(reason)
                if restarts == MAX_WORKER_RESTARTS:
                    stop_reason = f"the generation worker stopped {restarts + 1} times, last at {reason}"
                    break
                worker.close()
                worker, lost, base = start_worker(options.worker, planner), None, playing
                restarts += 1
                submitted.clear()
            ticket += 1
            arrived.clear()
            period_in_cycle = 0
            velocity = np.zeros(2) if prediction.velocity is None else prediction.velocity
            submitted[ticket] = time.monotonic()
            # tu, when the loop looks for the result (unpaced, the wall clock means nothing)
            due = clock.t0 + (clock.periods + run.periods) * run.period if options.pace else None
            worker.submit(Request(ticket, base, prediction.offset, velocity, inputs, previous_q, due))
            if controller.play(run, playback, push, after_period):
                break
            if progress is not None:
                progress(run.obs.t if run.obs is not None else 0.0)
            # tu
            cycles += 1
            result, fallback = arrived.get("result"), arrived.get("fallback")
            if result is not None and result.planned is not None and result.planned.result is not None:
                used = len(inputs.commands)
                carried, waiting[:] = waiting[:used], waiting[used:]
                current = gen.accept(result.planned.result, inputs)
                playback, base, playing = result.planned.playback, "result", result.planned
            else:
                if lost is None:  # a lost worker is reported when it starts again, at the next request
                    if "failed" in arrived:
                        failed = arrived["failed"]
                        reason = f"t = {gen.t:.2f} s: {failed.error}"
                        log.error("generation failed, the plan goes on: %s\n%s", reason, failed.trace)
                        guard.failures.append(reason)
                        gen.report_failure(failed.error or "the generation failed")  # as lock-step
                    else:
                        late += 1
                if fallback is None or fallback.planned is None:  # not even that came: continue here
                    try:
                        shifted = continued.shift_torso(
                            gen.setup, gen.state, prediction.offset, prediction.velocity
                        )
                        planned = planner.continued(shifted, previous_q)
                    except Exception as exc:  # the plan cannot go on: the run ends and says why
                        log.error("the previous plan could not go on", exc_info=exc)
                        stop_reason = (
                            str(exc) if isinstance(exc, GenerationError) else f"{type(exc).__name__}: {exc}"
                        )
                        break
                    base = planned
                else:
                    planned, base = fallback.planned, "fallback"
                playing = planned
                current = gen.accept_continuation(planned.segment, planned.state)
                playback = planned.playback
            absorbed = prediction.offset
    except BaseException:  # an interruption too: what was logged reaches the files
        run.abandon()
        raise
    finally:
        worker.close()
        gc.unfreeze()
        restore_priority(niceness)
    if lost is not None and stop_reason is None:  # in the last cycle: no next request told it
        guard.failures.append(f"t = {gen.t:.2f} s: {lost}")
    guard.misses += late
    latencies = {f"{r.index}@{r.t:g}s": r.latency_ms() for r in records}
    simulated = {f"{r.index}@{r.t:g}s": r.simulated_latency_ms() for r in records}
    known = [v for v in latencies.values() if v is not None]
    periods = clock.durations
    figures_of_run = {
        "worker": options.worker,
        "cycle_ms": 1e3 * run.cycle,
        "niceness": running_niceness,
        "prepared_s": prepared_s,
        "paced_s": clock.last - clock.t0,
        "loop_period_ms": periods.figures(),
        "overruns": clock.overruns,
        "generation_latency_ms": latency_ms.figures(),
        "late_generations": late,
        "joined_in_tail": joined_in_tail,
        "cycles": cycles,
        "command_latency_ms": {
            "per_command": latencies,
            "median": float(np.median(known)) if known else None,
            "simulated_per_command": simulated,
        },
        "periods": periods.count,
        "period_ms": periods.points(),
        "period_span": periods.span,
        "generation_latency_per_cycle_ms": latency_ms.points(),
        "generation_span": latency_ms.span,
        "worker_restarts": restarts,
    }
    return run.result(guard, stop_reason, figures_of_run)


#: Times the loop starts a generation worker again after it stopped, before the run ends.
MAX_WORKER_RESTARTS = 3
