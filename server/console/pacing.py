"""The draw loop of the console and of the replay: frames at a rate, each flushed to the pages.

viser sends its shared buffer (the scene and the shared GUI) to the pages only while no
``server.atomic()`` block is open, and looks for such a moment about every 1/60 s. A draw thread
that, when late, begins its next frame at once keeps a block open nearly all the time, and the
pages then see no scene or shared-panel update for seconds while their own panels (the banner)
still change (docs/console.md). So after each frame the loop asks viser to send now
(``server.flush()``) and idles at least :data:`MIN_IDLE_S` before the next: under load the
frame rate drops, the pages keep up.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

log = logging.getLogger("tandem.console")

MIN_IDLE_S = 0.01           # s outside any atomic block after each frame, even when late


def run_frames(frame: Callable[[float], None], server_of: Callable[[], Any], rate_hz: float,
               stop: threading.Event, what: str = "console") -> None:
    """Until ``stop`` is set: ``frame(now)``, the server's ``flush()``, then idle to the next
    frame's time at ``rate_hz`` (at least :data:`MIN_IDLE_S`).

    Args:
        frame: draws one frame; ``now`` is ``time.monotonic()`` at its start (s). An exception
            is logged and the loop goes on (drawing must go on).
        server_of: the ``viser.ViserServer`` whose queued messages are then sent (None:
            none, e.g. once it is closed).
        rate_hz: the frame rate when drawing keeps up (Hz, > 0); a late frame does not make
            the next one catch up.
        stop: ends the loop.
        what: named in the log when a frame fails.
    """
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
    period = 1.0 / rate_hz
    next_t = time.monotonic()
    while not stop.is_set():
        try:
            frame(time.monotonic())
        except Exception:      # noqa: BLE001 - drawing must go on
            log.exception("%s draw failed", what)
        try:
            server = server_of()
            if server is not None:
                server.flush()
        except Exception:      # noqa: BLE001 - a stopping server must not end the loop
            log.debug("%s flush failed", what, exc_info=True)
        next_t = max(next_t + period, time.monotonic() + MIN_IDLE_S)
        stop.wait(next_t - time.monotonic())
