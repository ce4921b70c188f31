"""Where received messages wait for their consumer, and the count of those refused.

Pure Python (no Zenoh): the transport's subscriptions fill these, and so do in-process plants.
:class:`Latest` is latest-wins (states, diagnostics); :class:`CommandQueue` a bounded FIFO that
drops and counts the oldest (commands); :class:`RejectCounter` counts rejected messages by topic
and reason code.
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from robots.wire.schemas import MessageRejected

log = logging.getLogger("tandem.transport")


class RejectCounter:
    """Thread-safe counts of rejected messages by ``topic`` and reason code; logs each reason
    the first time per topic and then every 100th, so a flood cannot drown the log."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._counts: collections.Counter[tuple[str, str]] = collections.Counter()
        self._total = 0                     # the counts' sum (read once per robot cycle)
        self.last_reason: str = ""

    def count(self, topic: str, exc: MessageRejected) -> None:
        """Record one rejection of a message on ``topic``."""
        with self._lock:
            self._counts[(topic, exc.code)] += 1
            self._total += 1
            n = self._counts[(topic, exc.code)]
            self.last_reason = exc.reason
        if n == 1 or n % 100 == 0:
            log.warning("rejected message #%d on %s: %s", n, topic, exc.reason)

    @property
    def total(self) -> int:
        return self._total

    def by_code(self) -> dict[str, int]:
        """Counts per reason code, summed over topics."""
        out: collections.Counter[str] = collections.Counter()
        with self._lock:
            for (_, code), n in self._counts.items():
                out[code] += n
        return dict(out)

    def by_topic(self) -> dict[str, int]:
        """Counts per topic, summed over reason codes."""
        out: collections.Counter[str] = collections.Counter()
        with self._lock:
            for (topic, _), n in self._counts.items():
                out[topic] += n
        return dict(out)


# --- mailboxes -------------------------------------------------------------------------------

class Latest:
    """Latest-wins mailbox: keeps only the newest valid message and its receipt time."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._item: tuple[Any, float] | None = None
        self.received = 0

    def put(self, msg: Any) -> None:
        with self._lock:
            self._item = (msg, time.monotonic())
            self.received += 1

    def get(self) -> tuple[Any, float] | None:
        """``(message, receipt time.monotonic() s)`` of the newest message, or None."""
        with self._lock:
            return self._item


class CommandQueue:
    """Bounded FIFO of valid commands. When full, the OLDEST is dropped and counted in
    ``overflow`` (and logged): a newer command supersedes it, and nothing goes unaccounted."""

    def __init__(self, maxsize: int = 64, clock: Callable[[], float] = time.monotonic) -> None:
        self._cond = threading.Condition()
        self._items: collections.deque[tuple[Any, float]] = collections.deque()
        self.maxsize = maxsize
        self.clock = clock                  # receipt stamps (a lockstep plant's time)
        self.overflow = 0
        self.received = 0

    def put(self, msg: Any) -> None:
        with self._cond:
            if len(self._items) >= self.maxsize:
                self._items.popleft()
                self.overflow += 1
                log.warning("command queue full (%d): dropped the oldest, %d so far",
                            self.maxsize, self.overflow)
            self._items.append((msg, self.clock()))
            self.received += 1
            self._cond.notify()

    def get(self, timeout_s: float | None = None) -> tuple[Any, float] | None:
        """Pop the oldest ``(message, receipt monotonic s)``, waiting up to ``timeout_s``."""
        with self._cond:
            if not self._items and timeout_s:
                self._cond.wait(timeout_s)
            return self._items.popleft() if self._items else None

    def drain(self) -> list[tuple[Any, float]]:
        """Pop everything queued, oldest first (none queued: no lock taken; a command put
        meanwhile is the next drain's)."""
        if not self._items:
            return []
        with self._cond:
            items = list(self._items)
            self._items.clear()
            return items

    def __len__(self) -> int:
        with self._cond:
            return len(self._items)
