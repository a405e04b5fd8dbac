"""The generation worker of the real-time loop (:mod:`.realtime`): where the generator runs
beside the 1 ms loop.

A worker (:class:`ProcessWorker`, :class:`ThreadWorker`) runs
:func:`shortcycle.generation.cycle.cycle` on ``(state, inputs)`` (:class:`Planner`) and hands
back the result with the monotonic time it was done. The process worker is forked once with
the generator's setup (gain table, models) and receives only the inputs each cycle, with the
state it starts from named when the worker keeps it (about 1 kB pickled) or sent whole
(about 50 kB, as is each arrival); the thread worker shares the interpreter, and so the
GIL, with the loop.
"""

from __future__ import annotations

import multiprocessing
import os
import queue
import signal
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from shortcycle.closed_loop.playback import Playback, prepare_playback
from shortcycle.exceptions import GenerationError, InputError
from shortcycle.generation import continuation as continued
from shortcycle.generation import cycle as core
from shortcycle.generation.segment import Segment
from shortcycle.generation.setup import GeneratorSetup
from shortcycle.generation.state import CycleInputs, GeneratorState

Array = NDArray[np.float64]

#: Kinds of generation worker.
WORKERS = ("process", "thread")
#: Time allowed for handing the result to the loop after it is ready [s]: pickling and
#: sending a cycle ready to play (about 100 kB) takes about 0.25 ms on the development VMs.
SEND_MARGIN = 1e-3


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
        due: Monotonic time [s] by which the result must have arrived (``tu``), or None:
            the cycle's deadline (``CycleInputs.deadline``) is set from it, less the time the
            playbacks after the cycle took last time and :data:`SEND_MARGIN`.
    """

    ticket: int
    base: str | Planned
    offset: Array
    velocity: Array
    inputs: CycleInputs
    previous_q: Array
    due: float | None = None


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
    play; or, in place of the fallback or after it (and after the joined one), why making
    it failed.

    Attributes:
        ticket: The request's number.
        kind: "fallback", "joined", "result" or "failed".
        planned: The cycle (None when failed).
        error: Why the generation failed ("ExceptionType: message"), or None.
        done: Monotonic time at which the worker finished it [s].
        joined: With kind "joined", sent as soon as the cycle is generated: the playback of
            the cycle playing now joined to the new cycle's first sample, as the lock-step
            loop plays it; the loop takes it for the periods still to come.
        trace: With kind "failed", the exception's traceback as text (the loop logs it, as
            the lock-step loop logs the exception).
    """

    ticket: int
    kind: str
    planned: Planned | None
    error: str | None
    done: float
    joined: Playback | None = None
    trace: str | None = None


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
        self.finishing_s = 0.0  # what the playbacks after the last cycle took [s]

    def expect_finishing(self, seconds: float) -> None:
        """What the playbacks after a cycle are expected to take [s], until one is timed (the
        first request's deadline allows for it)."""
        self.finishing_s = float(seconds)

    def serve(self, request: Request) -> Iterator[Arrival]:
        """The fallback as soon as it is ready, then the result; a "failed" arrival instead
        of either if making it raised (the worker goes on with the next request; the loop
        reports the failure and plays the fallback, or continues the plan itself)."""
        ticket = request.ticket
        try:
            playing = request.base if isinstance(request.base, Planned) else self.kept[request.base]
            state = continued.shift_torso(self.setup, playing.state, request.offset, request.velocity)
            fallback = self.continued(state, request.previous_q)
        except Exception as exc:  # reported to the loop, which continues the plan itself
            self.kept = {}
            yield _failed(ticket, exc)
            return
        self.kept = {"fallback": fallback}
        yield Arrival(ticket, "fallback", fallback, None, time.monotonic())
        try:
            yield from self._generated(request, playing, state)
        except Exception as exc:  # reported to the loop, which plays the fallback
            yield _failed(ticket, exc)

    def _generated(self, request: Request, playing: Planned, state: GeneratorState) -> Iterator[Arrival]:
        """The cycle generated from ``state``: the cycle ``playing`` joined to it, then the
        cycle ready to play."""
        inputs = request.inputs
        if request.due is not None:
            inputs = replace(inputs, deadline=request.due - self.finishing_s - SEND_MARGIN)
        result = core.cycle(self.setup, state, inputs)
        # first what the cycle playing now needs: its end joined to the new cycle
        finishing = time.monotonic()
        joined = self.prepare(playing.segment, result.segment, request.offset, playing.previous_q)
        yield Arrival(request.ticket, "joined", None, None, time.monotonic(), joined)
        playback = self.playback(result.segment, result.state, request.previous_q)
        planned = Planned(result.segment, result.state, playback, result, request.previous_q)
        self.kept["result"] = planned
        done = time.monotonic()
        self.finishing_s = done - finishing
        yield Arrival(request.ticket, "result", planned, None, done)

    def continued(self, state: GeneratorState, previous_q: Array) -> Planned:
        """The cycle after ``state`` continued from its plan, with its playback."""
        segment, after = continued.continuation(self.setup, state)
        return Planned(segment, after, self.playback(segment, after, previous_q), None, previous_q)

    def playback(self, segment: Segment, after: GeneratorState, previous_q: Array) -> Playback:
        """The playback of ``segment``, joined to the continuation of ``after`` (the state
        the segment leads to, not yet corrected: nothing absorbed).

        The multibody ZMP of the next generation at ``tu`` is not known yet; the feedback's
        reference goes towards the ZMP reference there plus the error the segment's last
        sample had (the corrected multibody ZMP minus the reference changes little in 10 ms;
        a continuation has no error: its reference stands in for its ZMP)."""
        ahead, _ = continued.continuation(self.setup, after)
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


def _failed(ticket: int, exc: Exception) -> Arrival:
    trace = "".join(traceback.format_exception(exc))
    return Arrival(ticket, "failed", None, f"{type(exc).__name__}: {exc}", time.monotonic(), trace=trace)


class WorkerLostError(GenerationError):
    """The generation worker stopped (its thread ended or its process died)."""


class GenerationWorker(Protocol):
    """Serves requests beside the loop, one at a time, in order."""

    def submit(self, request: Request) -> None:
        """Hand over a request; returns at once."""
        ...

    def poll(self) -> Arrival | None:
        """The next arrival if there is one (never waits), else None.

        Raises:
            WorkerLostError: The worker stopped; nothing more will arrive.
        """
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
            if not self._thread.is_alive():
                raise WorkerLostError("the generation thread ended") from None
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
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the loop's to handle; it closes this
    if cpus:
        os.sched_setaffinity(0, cpus)
    requests: queue.Queue[Request | None] = queue.Queue()

    def receive() -> None:
        while True:
            try:
                request = connection.recv()
            except (EOFError, OSError):
                request = None
            except Exception as exc:  # a request it cannot read: the process ends, and the
                # loop, finding it gone, starts another (a thread that ended here left the
                # process alive and deaf: every cycle late, none started again)
                print(f"shortcycle: the generation worker could not read a request: {exc!r}", file=sys.stderr)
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

    @property
    def pid(self) -> int | None:
        """The worker process's id."""
        return self._process.pid

    def submit(self, request: Request) -> None:
        try:
            self._connection.send(request)
        except (BrokenPipeError, OSError):  # the process ended: the next poll says so
            pass

    def poll(self) -> Arrival | None:
        try:
            if not self._connection.poll():
                return None
            arrival: Arrival = self._connection.recv()
        except (EOFError, OSError):  # the process ended: its end of the pipe closed
            self._process.join(timeout=1.0)
            code = self._process.exitcode
            raise WorkerLostError(f"the generation process ended (exit code {code})") from None
        except Exception as exc:  # an arrival that cannot be read: the worker is started again
            self._process.kill()
            raise WorkerLostError(f"the generation process sent what cannot be read: {exc!r}") from None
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
