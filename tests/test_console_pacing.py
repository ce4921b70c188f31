"""The draw loop keeps the pages fed when drawing is slower than its rate (server/console/pacing.py).

A real viser server and a real WebSocket client: each frame updates a shared markdown inside
``server.atomic()`` and then stays in the block longer than the frame period, as a draw does on
a starved machine. Without the flush and the idle gap the client received 0–3 messages in 5 s
(docs/console.md); with them, one per frame.
"""

from __future__ import annotations

import threading
import time

import pytest
import viser
from websockets.sync.client import connect

from server.console.pacing import MIN_IDLE_S, run_frames

RATE_HZ = 20.0


def _received(server: viser.ViserServer, seconds: float) -> int:
    """WebSocket messages a page's connection receives in ``seconds`` (after its first)."""
    with connect(f"ws://127.0.0.1:{server.get_port()}", max_size=None,
                 subprotocols=[f"viser-v{viser.__version__}"]) as ws:
        ws.recv(timeout=5.0)                    # the initial state
        n, end = 0, time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                ws.recv(timeout=0.2)
                n += 1
            except TimeoutError:
                pass
        return n


def test_a_late_draw_still_reaches_the_pages() -> None:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    stop = threading.Event()
    frames = [0]
    try:
        md = server.gui.add_markdown("0")

        def frame(now: float) -> None:
            with server.atomic():
                frames[0] += 1
                md.content = f"frame {frames[0]}"
                while time.monotonic() - now < 1.2 / RATE_HZ:   # late: busy, holding the GIL
                    pass

        thread = threading.Thread(target=run_frames, args=(frame, lambda: server, RATE_HZ, stop))
        thread.start()
        try:
            n = _received(server, 3.0)
        finally:
            stop.set()
            thread.join(timeout=5.0)
    finally:
        server.stop()
    period_s = 1.2 / RATE_HZ + MIN_IDLE_S
    assert frames[0] >= 3.0 / period_s * 0.5, frames[0]           # the loop went on, late
    assert n >= 0.5 * 3.0 / period_s, (n, frames[0])              # and the page saw the frames


def test_a_failing_frame_is_logged_and_the_loop_goes_on(caplog) -> None:
    stop, calls = threading.Event(), []

    def frame(now: float) -> None:
        calls.append(now)
        if len(calls) >= 3:
            stop.set()
        raise RuntimeError("boom")

    run_frames(frame, lambda: None, 200.0, stop, "replay")
    assert len(calls) == 3
    assert all(b - a >= MIN_IDLE_S * 0.9 for a, b in zip(calls, calls[1:]))
    assert "replay draw failed" in caplog.text


@pytest.mark.parametrize("rate", [0.0, -1.0, float("nan")])
def test_a_rate_that_is_not_positive_is_refused(rate: float) -> None:
    with pytest.raises(ValueError, match="rate_hz"):
        run_frames(lambda now: None, lambda: None, rate, threading.Event())
