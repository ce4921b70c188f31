"""A fixed-rate loop clock that measures itself and never tries to catch up after an overrun."""

from __future__ import annotations

import collections
import dataclasses
import time
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LoopStats:
    period_s: float      # mean measured period over the window
    jitter_s: float      # standard deviation of the period
    overruns: int        # ticks whose work took longer than the period (total)
    tick_p50_s: float    # work time per tick
    tick_p99_s: float


def raise_priority(niceness: int = -10) -> str:
    """Ask the OS to favour this process (a control loop or a robot side) over best-effort
    work such as a software-rendered browser; harmless when not permitted. Returns what
    happened, for the log."""
    import os
    try:
        os.setpriority(os.PRIO_PROCESS, 0, niceness)
        return f"process priority raised (nice {niceness})"
    except (PermissionError, OSError) as exc:
        return f"process priority unchanged ({exc.strerror or exc})"


class RateLimiter:
    """``sleep()`` until the next tick at ``rate_hz``; a late tick starts the schedule anew
    rather than firing a burst of catch-up ticks (loop-rate-limiters' behaviour)."""

    def __init__(self, rate_hz: float, window: int = 600):
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0; got {rate_hz!r}")
        self.period_s = 1.0 / rate_hz
        self._next = time.perf_counter() + self.period_s
        self._last_start: float | None = None
        self._periods: collections.deque[float] = collections.deque(maxlen=window)
        self._work: collections.deque[float] = collections.deque(maxlen=window)
        self.overruns = 0
        self._tick_start = time.perf_counter()

    def tick_started(self) -> float:
        now = time.perf_counter()
        if self._last_start is not None:
            self._periods.append(now - self._last_start)
        self._last_start = now
        self._tick_start = now
        return now

    def sleep(self) -> None:
        now = time.perf_counter()
        work = now - self._tick_start
        self._work.append(work)
        if work > self.period_s:
            self.overruns += 1
        delay = self._next - now
        if delay > 0:
            time.sleep(delay)
            self._next += self.period_s
        else:
            self._next = now + self.period_s   # late: do not catch up

    def stats(self, every: int = 30) -> LoopStats:
        """Loop statistics over the window, recomputed every ``every`` calls (a percentile over
        600 samples costs ~0.5 ms: too much for every 16.7 ms tick)."""
        self._calls = getattr(self, "_calls", 0) + 1
        cached = getattr(self, "_stats", None)
        if cached is not None and self._calls % every:
            return dataclasses.replace(cached, overruns=self.overruns)
        self._stats = self._compute()
        return self._stats

    def _compute(self) -> LoopStats:
        per = np.array(self._periods) if self._periods else np.array([self.period_s])
        work = np.array(self._work) if self._work else np.array([0.0])
        return LoopStats(float(per.mean()), float(per.std()), self.overruns,
                         float(np.percentile(work, 50)), float(np.percentile(work, 99)))
