"""Real-time mode: the 1 ms loop paced by the wall clock, the generation running beside it.

The paper's timing (Sec. 5) for real: at ``ts`` the loop hands the generator its inputs
and goes on playing the current pattern; the new pattern is used at ``tu = ts + 20 ms``
only if it has arrived by then; otherwise the previous plan goes on (the continuation,
computed at ``ts`` from the same state) and the late result is dropped when it comes.

Two pieces live here:

- :class:`WallClock` paces the loop: period ``k`` may not end before ``t0 + (k + 1) dt``
  of the monotonic clock. It sleeps when ahead (the last :data:`SPIN` seconds spinning,
  since a sleep wakes up to about 0.1 ms late), and counts the periods that ended after
  their deadline (overruns); a late loop does not sleep until it has caught up.
- A generation worker (:class:`ProcessWorker`, :class:`ThreadWorker`) runs
  :func:`shortcycle.generation.cycle.cycle` on ``(state, inputs)`` and hands back the
  result with the monotonic time it was done. The process worker is forked once with the
  generator's setup (gain table, models) and receives only the state and the inputs each
  cycle (about 14 kB pickled, 0.2 ms there and back); the thread worker shares the
  interpreter, and so the GIL, with the loop.

A real robot whose ``Backend.step`` blocks until its own next control period needs no
:class:`WallClock` (pass ``pace=False``): the robot's clock paces the loop.
"""

from __future__ import annotations

import gc
import logging
import multiprocessing
import os
import queue
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from shortcycle.closed_loop.guard import GenerationGuard
from shortcycle.closed_loop.playback import Playback, prepare_playback
from shortcycle.closed_loop.timing import connect
from shortcycle.exceptions import CommandError, GenerationError, InputError
from shortcycle.generation import cycle as core
from shortcycle.generation.segment import Segment
from shortcycle.generation.setup import GeneratorSetup
from shortcycle.generation.state import CycleInputs, GeneratorState

if TYPE_CHECKING:
    from shortcycle.closed_loop.controller import PushProfile, WalkingController, WalkResult
    from shortcycle.scenarios import Scenario, TimedCommand
    from shortcycle.simulation.backend import Observation

Array = NDArray[np.float64]
log = logging.getLogger("shortcycle")

#: Rows of the log streamed at a time, written within one control period (0.5 s: about 0.4
#: ms, the pattern's 25 segments as much; lock-step's 10 000 rows would hold the loop 12 ms).
REALTIME_LOG_BLOCK = 500
#: Seconds before a deadline that the pacer spins instead of sleeping.
SPIN = 3e-4
#: Kinds of generation worker.
WORKERS = ("process", "thread")


class CommandSource(Protocol):
    """Where a real-time run's commands come from (besides the scenario's, if any)."""

    def due(self, t: float) -> list[TimedCommand]:
        """The commands due by simulated time ``t`` [s] not handed out yet, in order."""
        ...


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
    """

    worker: str = "process"
    pace: bool = True
    source: CommandSource | None = None
    on_period: Callable[[float, Segment, Observation], None] | None = None

    def __post_init__(self) -> None:
        if self.worker not in WORKERS:
            raise InputError("worker", f"must be one of {', '.join(WORKERS)}, got {self.worker!r}")


class Durations:
    """Durations [ms] in bounded memory, for runs of any length: a histogram of 0.01 ms bins
    up to 100 ms (the last bin holds everything above) gives the median and the p99 to
    0.01 ms, the largest is kept exactly, and the largest of every ``span`` values makes a
    series for the plot (the span doubles whenever the series reaches :attr:`POINTS`)."""

    BIN, TOP, POINTS = 0.01, 100.0, 10_000

    def __init__(self) -> None:
        self.counts = np.zeros(round(self.TOP / self.BIN) + 1, dtype=np.int64)
        self.count = 0
        self.largest = 0.0
        self.span = 1
        self.series: list[float] = []  # the largest of each span
        self._pending = 0.0
        self._in_span = 0

    def add(self, value: float) -> None:
        """One duration [ms]."""
        self.counts[min(int(value / self.BIN), self.counts.shape[0] - 1)] += 1
        self.count += 1
        self.largest = max(self.largest, value)
        self._pending = max(self._pending, value)
        self._in_span += 1
        if self._in_span == self.span:
            self.series.append(self._pending)
            self._pending, self._in_span = 0.0, 0
            if len(self.series) >= self.POINTS:
                pairs = self.series
                self.series = [max(pairs[i], pairs[i + 1]) for i in range(0, len(pairs) - 1, 2)]
                self.span *= 2

    def points(self) -> list[float]:
        """The series for the plot, with the span still being filled at its end."""
        return self.series + ([self._pending] if self._in_span else [])

    def quantile(self, q: float) -> float | None:
        """The ``q`` quantile [ms] (the middle of its bin), or None without values."""
        if not self.count:
            return None
        index = int(np.searchsorted(np.cumsum(self.counts), q * self.count))
        return min((index + 0.5) * self.BIN, self.largest)

    def figures(self) -> dict[str, float | None]:
        """Median, p99 and max [ms]."""
        return {
            "median": self.quantile(0.5),
            "p99": self.quantile(0.99),
            "max": self.largest if self.count else None,
        }


class WallClock:
    """Paces periods of ``dt`` [s] on the monotonic clock and records how long each took
    (:class:`Durations`: bounded, a run may last hours).

    Args:
        dt: The control period [s].
        pace: Sleep until each deadline (False: only record, the backend paces).
    """

    def __init__(self, dt: float, pace: bool = True) -> None:
        self.dt = dt
        self.pace = pace
        self.t0 = self.last = time.monotonic()
        self.periods = 0
        self.durations = Durations()
        self.overruns = 0

    def start(self) -> None:
        """Period 0 starts now."""
        self.t0 = self.last = time.monotonic()
        self.periods = 0
        self.durations = Durations()
        self.overruns = 0

    def wait(self) -> float:
        """End the current period: wait for its deadline (when pacing); returns the monotonic
        time it ended [s]."""
        deadline = self.t0 + (self.periods + 1) * self.dt
        now = time.monotonic()
        if self.pace:
            if now > deadline:
                self.overruns += 1
            else:
                if deadline - now > SPIN:
                    time.sleep(deadline - now - SPIN)
                while True:
                    now = time.monotonic()
                    if now >= deadline:
                        break
        self.durations.add(1e3 * (now - self.last))  # from the end of the one before
        self.last = now
        self.periods += 1
        return now


@dataclass(frozen=True)
class PlaybackSettings:
    """What preparing a playback needs besides the segments (see :func:`prepare_playback`).

    Attributes:
        dt: Sampling period T of the pattern [s].
        steps_per_sample: Control periods per sample.
        periods: Control periods per cycle.
        torque_feedforward: Compute the feed-forward torques.
    """

    dt: float
    steps_per_sample: int
    periods: int
    torque_feedforward: bool


@dataclass(frozen=True)
class Request:
    """What the loop hands the generation at ``ts``.

    Attributes:
        ticket: The request's number.
        base: The cycle playing now, whose end state the new one starts from: a
            :class:`Planned`, or "result" / "fallback" for the one the worker made for the
            previous request (it keeps both, so they need not be sent back).
        offset, velocity: The torso correction predicted for ``tu`` (eq. 15) [m], [m/s],
            world frame, shape (2,) each.
        inputs: The commands received and the measured tipping.
        previous_q: The configuration played last before the new cycle, in its frame
            (pinocchio order).
    """

    ticket: int
    base: str | Planned
    offset: Array
    velocity: Array
    inputs: CycleInputs
    previous_q: Array


@dataclass(frozen=True)
class Planned:
    """A cycle ready to play: its segment, the state after it, its playback (joined to the
    cycle's own continuation, as the paper's pattern goes on beyond the cycle), the
    generation's result (None for a continuation), and the configuration played before it
    (pinocchio order)."""

    segment: Segment
    state: GeneratorState
    playback: Playback
    result: core.CycleResult | None
    previous_q: Array


@dataclass(frozen=True)
class Arrival:
    """What the worker hands back for a request: first the continuation of the plan (the
    fallback), then the current cycle joined to the new one, then the new cycle ready to
    play; or, after the fallback, why the generation failed.

    Attributes:
        ticket: The request's number.
        kind: "fallback", "joined", "result" or "failed".
        planned: The cycle (None when failed).
        error: Why the generation failed ("ExceptionType: message"), or None.
        done: Monotonic time at which the worker finished it [s].
        joined: With kind "joined", sent as soon as the cycle is generated: the playback of
            the cycle playing now joined to the new cycle's first sample, as the lock-step
            loop plays it; the loop takes it for the periods still to come.
    """

    ticket: int
    kind: str
    planned: Planned | None
    error: str | None
    done: float
    joined: Playback | None = None


class Planner:
    """Serves requests: the torso correction applied, the continuation and the generation of
    the next cycle, each with its playback. Keeps the two states of its last request.

    Args:
        setup: The generator's setup.
        settings: How the playbacks are prepared.
    """

    def __init__(self, setup: GeneratorSetup, settings: PlaybackSettings) -> None:
        if setup.stage is None or setup.model is None:
            raise InputError("generator", "real time needs the whole-body generator")
        self.setup, self.settings = setup, settings
        self.body, self.model = setup.stage.body, setup.model
        self.kept: dict[str, Planned] = {}

    def serve(self, request: Request) -> Iterator[Arrival]:
        """The fallback as soon as it is ready, then the result."""
        setup, ticket = self.setup, request.ticket
        playing = request.base if isinstance(request.base, Planned) else self.kept[request.base]
        state = core.shift_torso(setup, playing.state, request.offset, request.velocity)
        fallback = self.continued(state, request.previous_q)
        self.kept = {"fallback": fallback}
        yield Arrival(ticket, "fallback", fallback, None, time.monotonic())
        try:
            result = core.cycle(setup, state, request.inputs)
        except Exception as exc:  # reported to the loop, which plays the fallback
            yield Arrival(ticket, "failed", None, f"{type(exc).__name__}: {exc}", time.monotonic())
            return
        # first what the cycle playing now needs: its end joined to the new cycle
        joined = self.prepare(playing.segment, result.segment, request.offset, playing.previous_q)
        yield Arrival(ticket, "joined", None, None, time.monotonic(), joined)
        playback = self.playback(result.segment, result.state, request.previous_q)
        planned = Planned(result.segment, result.state, playback, result, request.previous_q)
        self.kept["result"] = planned
        yield Arrival(ticket, "result", planned, None, time.monotonic())

    def continued(self, state: GeneratorState, previous_q: Array) -> Planned:
        """The cycle after ``state`` continued from its plan, with its playback."""
        segment, after = core.continuation(self.setup, state)
        return Planned(segment, after, self.playback(segment, after, previous_q), None, previous_q)

    def playback(self, segment: Segment, after: GeneratorState, previous_q: Array) -> Playback:
        """The playback of ``segment``, joined to the continuation of ``after`` (the state
        the segment leads to, not yet corrected: nothing absorbed).

        The multibody ZMP of the next generation at ``tu`` is not known yet; the feedback's
        reference goes towards the ZMP reference there plus the error the segment's last
        sample had (the corrected multibody ZMP minus the reference changes little in 10 ms;
        a continuation has no error: its reference stands in for its ZMP)."""
        ahead, _ = core.continuation(self.setup, after)
        if segment.zmp_gen is not None:
            error = segment.zmp_gen[-1] - segment.zmp_ref[-1]
            ahead = replace(ahead, zmp_gen=ahead.zmp_ref + error)
        return self.prepare(segment, ahead, np.zeros(2), previous_q)

    def prepare(self, segment: Segment, ahead: Segment, absorbed: Array, previous_q: Array) -> Playback:
        """:func:`prepare_playback` of ``segment`` joined to ``ahead``, which absorbed
        ``absorbed`` [m] of torso correction."""
        s = self.settings
        return prepare_playback(
            self.body,
            self.model,
            segment,
            ahead,
            absorbed,
            previous_q,
            s.dt,
            s.steps_per_sample,
            s.periods,
            s.torque_feedforward,
        )


class GenerationWorker(Protocol):
    """Serves requests beside the loop, one at a time, in order."""

    def submit(self, request: Request) -> None:
        """Hand over a request; returns at once."""
        ...

    def poll(self) -> Arrival | None:
        """The next arrival if there is one (never waits), else None."""
        ...

    def close(self) -> None:
        """Stop the worker."""
        ...


class ThreadWorker:
    """Requests served in a thread of this process (it shares the GIL with the loop)."""

    def __init__(self, planner: Planner) -> None:
        self._planner = planner
        self._requests: queue.Queue[Request | None] = queue.Queue()
        self._arrivals: queue.Queue[Arrival] = queue.Queue()
        self._thread = threading.Thread(target=self._serve, name="shortcycle-generator", daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while (request := newest(self._requests)) is not None:
            for arrival in self._planner.serve(request):
                self._arrivals.put(arrival)

    def submit(self, request: Request) -> None:
        self._requests.put(request)

    def poll(self) -> Arrival | None:
        try:
            return self._arrivals.get_nowait()
        except queue.Empty:
            return None

    def close(self) -> None:
        self._requests.put(None)
        self._thread.join(timeout=5.0)


def newest(requests: queue.Queue[Request | None]) -> Request | None:
    """The newest of the requests waiting (waits for one): a request superseded before it
    was started is skipped, its cycle is late anyway (the loop has continued the plan, and
    the next request carries what it played); None once the worker is closed."""
    request = requests.get()
    while request is not None:
        try:
            request = requests.get_nowait()
        except queue.Empty:
            break
    return request


def _serve_process(planner: Planner, connection: Any, cpus: set[int] | None) -> None:
    """The worker process: serves requests until ``None``. A thread receives them as they
    come, so the loop's send never waits for a generation: were both ends to send large
    messages into full pipes (a continued plan goes with each request after a late cycle),
    neither would read again."""
    if cpus:
        os.sched_setaffinity(0, cpus)
    requests: queue.Queue[Request | None] = queue.Queue()

    def receive() -> None:
        while True:
            try:
                request = connection.recv()
            except (EOFError, OSError):
                request = None
            requests.put(request)
            if request is None:
                return

    threading.Thread(target=receive, name="shortcycle-requests", daemon=True).start()
    while (request := newest(requests)) is not None:
        for arrival in planner.serve(request):
            connection.send(arrival)


class ProcessWorker:
    """Requests served by a process forked with the planner (the generator's setup is
    inherited, not sent)."""

    def __init__(self, planner: Planner) -> None:
        context = multiprocessing.get_context("fork")
        self._connection, child = context.Pipe()
        # the loop and the generator on CPUs of their own where there are two: woken by a
        # message, the generator would otherwise often preempt the loop on its CPU
        self._cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        split = len(self._cpus) >= 2
        worker_cpus = set(self._cpus[1:]) if split else None
        self._process = context.Process(
            target=_serve_process,
            args=(planner, child, worker_cpus),
            name="shortcycle-generator",
            daemon=True,
        )
        self._process.start()
        child.close()
        if split:
            os.sched_setaffinity(0, {self._cpus[0]})

    def submit(self, request: Request) -> None:
        self._connection.send(request)

    def poll(self) -> Arrival | None:
        if not self._connection.poll():
            return None
        arrival: Arrival = self._connection.recv()
        return arrival

    def close(self) -> None:
        try:
            self._connection.send(None)
        except (BrokenPipeError, OSError):
            pass
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.kill()
        self._connection.close()
        if len(self._cpus) >= 2:
            os.sched_setaffinity(0, set(self._cpus))


def start_worker(kind: str, planner: Planner) -> GenerationWorker:
    """A worker of ``kind`` (:data:`WORKERS`) serving with ``planner``."""
    if kind == "thread":
        return ThreadWorker(planner)
    return ProcessWorker(planner)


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
    playback = planner.playback(current, gen.state, run.previous_q)
    # the continuation's path once, its result dropped (the state is a value): what it calls
    # first is loaded now, here and in the worker forked after, not in the first cycles
    planner.continued(core.shift_torso(gen.setup, gen.state, np.zeros(2)), run.previous_q)
    worker = start_worker(options.worker, planner)
    clock = WallClock(run.period, options.pace)
    base: str | Planned = Planned(current, gen.state, playback, None, run.previous_q)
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

    def after_period(t: float) -> Playback | None:
        nonlocal carried, joined_in_tail, period_in_cycle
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
        while (arrival := worker.poll()) is not None:
            if arrival.kind in ("result", "failed"):  # late ones too: from ts to the arrival
                latency_ms.add(1e3 * (arrival.done - submitted.pop(arrival.ticket)))
                for skipped in [k for k in submitted if k < arrival.ticket]:
                    del submitted[skipped]  # superseded before it was started: never served
            if arrival.ticket == ticket:  # an older ticket's is late: dropped
                arrived[arrival.kind] = arrival
                joined = arrival.joined or joined
        if options.on_period is not None and run.obs is not None:
            options.on_period(t, current, run.obs)
        if joined is not None and period_in_cycle > run.steps_per_sample:
            joined_in_tail += 1
        return joined

    # what exists now (models, tables, the first cycle) lives as long as the run: out of the
    # collector's sight, so that its full collections are short (28 ms over everything)
    gc.collect()
    gc.freeze()
    clock.start()
    try:
        for _ in range(run.cycles):
            run.pattern.append(current)
            prediction = connect(feedback, absorbed, start_of_cycle, controller.method, run.cycle)
            start_of_cycle = feedback.correction.copy()
            previous_q = playback.last_configuration.copy()
            previous_q[:2] += prediction.offset  # in the next cycle's frame
            inputs = gen.inputs(controller.deviation(run, current))
            ticket += 1
            arrived.clear()
            period_in_cycle = 0
            velocity = np.zeros(2) if prediction.velocity is None else prediction.velocity
            submitted[ticket] = time.monotonic()
            worker.submit(Request(ticket, base, prediction.offset, velocity, inputs, previous_q))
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
                playback, base = result.planned.playback, "result"
            else:
                if "failed" in arrived:
                    reason = f"t = {gen.t:.2f} s: {arrived['failed'].error}"
                    log.error("generation failed, the previous plan goes on: %s", reason)
                    guard.failures.append(reason)
                else:
                    late += 1
                if fallback is None or fallback.planned is None:  # not even that came: continue here
                    try:
                        shifted = core.shift_torso(
                            gen.setup, gen.state, prediction.offset, prediction.velocity
                        )
                        planned = planner.continued(shifted, previous_q)
                    except GenerationError as exc:
                        stop_reason = str(exc)
                        break
                    base = planned
                else:
                    planned, base = fallback.planned, "fallback"
                current = gen.accept_continuation(planned.segment, planned.state)
                playback = planned.playback
            absorbed = prediction.offset
    finally:
        worker.close()
        gc.unfreeze()
    guard.misses += late
    latencies = {f"{r.index}@{r.t:g}s": r.latency_ms() for r in records}
    simulated = {f"{r.index}@{r.t:g}s": r.simulated_latency_ms() for r in records}
    known = [v for v in latencies.values() if v is not None]
    periods = clock.durations
    figures_of_run = {
        "worker": options.worker,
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
    }
    return run.result(guard, stop_reason, figures_of_run)
