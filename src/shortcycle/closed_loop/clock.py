"""The wall clock of the real-time loop (:mod:`.realtime`).

:class:`WallClock` paces the loop: period ``k`` may not end before ``t0 + (k + 1) dt`` of the
monotonic clock. It sleeps when ahead (the last :data:`SPIN` seconds spinning, since a sleep
wakes up to about 0.1 ms late), and counts the periods that ended after their deadline
(overruns); a late loop does not sleep until it has caught up. :class:`Durations` keeps the
periods' and the generations' durations for the run's figures.
"""

from __future__ import annotations

import time

import numpy as np

#: Seconds before a deadline that the pacer spins instead of sleeping.
SPIN = 3e-4


class Durations:
    """Durations [ms] in bounded memory, for runs of any length: a histogram of 0.01 ms bins
    up to 100 ms, then of 1 ms bins up to 10 s (the last holds everything above), gives the
    median and the p99 to 0.01 ms below 100 ms and to 1 ms above (a generation late by
    many cycles; they were all one bin, and a p99 of 215 ms read 100.005), the largest is
    kept exactly, and the largest of every ``span`` values makes a series for the plot (the
    span doubles whenever the series reaches :attr:`POINTS`)."""

    BIN, TOP, POINTS = 0.01, 100.0, 10_000
    COARSE, CEILING = 1.0, 10_000.0
    #: The fine bins, below TOP; the coarse ones follow, the last holding all above CEILING.
    FINE = round(TOP / BIN)

    def __init__(self) -> None:
        self.counts = np.zeros(self.FINE + round((self.CEILING - self.TOP) / self.COARSE) + 1, dtype=np.int64)
        self.count = 0
        self.largest = 0.0
        self.span = 1
        self.series: list[float] = []  # the largest of each span
        self._pending = 0.0
        self._in_span = 0

    def add(self, value: float) -> None:
        """One duration [ms]."""
        if value < self.TOP:
            self.counts[int(value / self.BIN)] += 1
        else:
            self.counts[min(self.FINE + int((value - self.TOP) / self.COARSE), self.counts.shape[0] - 1)] += 1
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
        if index < self.FINE:  # the middle of its bin
            return min((index + 0.5) * self.BIN, self.largest)
        return min(self.TOP + (index - self.FINE + 0.5) * self.COARSE, self.largest)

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
