"""The generation guard: a generation that fails or is late must not stop the robot.

Each generation's wall time is compared with its deadline (the cycle, 20 ms). In this
loop the simulation waits for the generator, so a late result is still used and only
counted. A generation that raises is logged with its exception and the previous cycle's
plan goes on (:meth:`PatternGenerator.continuation`); if that fails too, the run ends
with the reason.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from shortcycle.exceptions import GenerationError
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.segment import Segment
from shortcycle.planning import submit_due
from shortcycle.scenarios import TimedCommand

Array = NDArray[np.float64]
log = logging.getLogger("shortcycle")


@dataclass
class GenerationGuard:
    """Runs the generator's cycles for the closed loop and keeps their record.

    Attributes:
        generator: The generator.
        deadline: Generation budget [s].
        pending: Timed commands not yet sent, in time order.
        generation_ms: Wall time of each generation [ms].
        misses: Generations over the deadline.
        failures: Why each failed generation failed, "t = ... s: <exception>".
    """

    generator: PatternGenerator
    deadline: float
    pending: list[TimedCommand]
    generation_ms: list[float] = field(default_factory=list)
    misses: int = 0
    failures: list[str] = field(default_factory=list)

    def next_segment(self, com_deviation: Array | None = None, on_deadline: bool = True) -> Segment:
        """The commands due by the generator's time are sent, then the next segment is
        generated, or continued from the last plan if the generation fails. With
        ``on_deadline`` False (a cycle that nothing waits for, as the first one of a real-time
        run, made before its clock starts) its time is recorded but not held to the deadline.

        Raises:
            GenerationError: Neither the generation nor the continuation worked.
        """
        gen = self.generator
        submit_due(gen, self.pending)
        start = time.perf_counter()
        try:
            segment = gen.cycle(com_deviation)
        except Exception as exc:
            reason = f"t = {gen.t:.2f} s: {type(exc).__name__}: {exc}"
            log.error("generation failed, the previous plan goes on: %s", reason, exc_info=exc)
            self.failures.append(reason)
            try:
                return gen.continuation()
            except GenerationError as again:
                raise GenerationError(
                    f"generation failed ({reason}) and could not be continued: {again}"
                ) from exc
        elapsed = time.perf_counter() - start
        self.generation_ms.append(1e3 * elapsed)
        if on_deadline and elapsed > self.deadline:
            self.misses += 1
        return segment
