"""The console's replay mode: timeline over a recording, drawn in a real browser, no session."""

from __future__ import annotations

import time
from pathlib import Path

from console_page import CHROMIUM_ARGS

from server.console.replay import ReplayConsole, ReplayFeed
from server.record.replay import Recording, ReplayPlayer

DEMO = Path(__file__).resolve().parents[1] / "assets" / "demos" / "slip.mcap"


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_feed_follows_the_play_head_and_seeks_back():
    rec = Recording.open(DEMO)
    clock = FakeClock()
    player = ReplayPlayer(rec, clock=clock)
    feed = ReplayFeed(rec, player)
    player.play()
    clock.t = 3.0
    snap = feed.snapshot()
    expect = rec.snapshot_at(rec.start_s + 3.0)
    diag_topic = next(t for t, c in rec.channels.items() if c.kind == "diag")
    assert snap.diag.msg == expect[diag_topic].msg
    assert snap.states[2].msg.com_pos_m == expect[diag_topic.replace(
        "server/diag", "robot/2/state")].msg.com_pos_m
    n_late = len(feed.history.window(100.0)["t_s"])
    player.seek(1.0)
    snap = feed.snapshot()
    t_s = feed.history.window(100.0)["t_s"]
    assert len(t_s) < n_late and t_s.max() <= 1.0 + 1e-6        # history rebuilt at the seek
    assert snap.diag.msg.t_s <= 1.0 + 1e-6


def test_replay_console_has_no_session_and_draws_in_chromium(tmp_path, chromium):
    from playwright import sync_api as playwright
    rec = Recording.open(DEMO)
    console = ReplayConsole(rec, port=0, speed=2.0).start()
    try:
        assert "zenoh" not in type(console).__dict__ and not hasattr(console, "node")
        with playwright.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
            try:
                page = browser.new_page()
                page.goto(f"http://127.0.0.1:{console.port}")
                page.get_by_text("Replay mode: nothing is sent to any robot.").wait_for(
                    timeout=20000)
                console.player.seek(0.0)
                console.player.play()
                before = console.player.position_s
                page.get_by_role("button", name="Play / pause").click()   # → paused
                deadline = time.monotonic() + 15.0    # the click's callback, on a loaded machine
                while console.player.playing and time.monotonic() < deadline:
                    time.sleep(0.05)
                assert not console.player.playing, "the Play / pause click did not pause"
                paused_at = console.player.position_s
                time.sleep(0.5)
                assert console.player.position_s == paused_at
                assert paused_at >= before
                page.screenshot(path=str(tmp_path / "replay.png"))
            finally:
                browser.close()
    finally:
        console.close()
