"""The console in replay mode: the same scene, plots and status as live, fed from an MCAP
recording through a play head with a timeline (play, pause, speed, scrub).

Replay holds no Zenoh session at all, so it cannot publish anything to a robot topic; the
command panels of the live console are simply not built.
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
import time
from typing import Any

import viser

from robots.nao_pair import nao_pair
from robots.wire import schemas
from server.console import security
from server.console.feed import History, Received, Snapshot
from server.console.pacing import run_frames
from server.console.plots import PlotPanel, fsm_text
from server.console.scene import PairScene
from server.record.replay import Recording, ReplayPlayer

log = logging.getLogger("tandem.console.replay")

SPEEDS = ("0.25", "0.5", "1", "2", "4")


class ReplayFeed:
    """The live console's Feed interface (``snapshot()``, ``history``) over a play head."""

    def __init__(self, recording: Recording, player: ReplayPlayer, history_s: float = 10.0):
        self.recording = recording
        self.player = player
        self.history = History()
        self.history_s = history_s
        self._diag_topics = [t for t, c in recording.channels.items() if c.kind == "diag"]
        self._state_topics = {int(t.split("/")[-2]): t for t, c in recording.channels.items()
                              if c.kind == "state"}
        self._status_topics = [t for t, c in recording.channels.items() if c.kind == "status"]
        self._last_t: float | None = None

    def _refill(self, t_s: float) -> None:
        """History = the Diags of the last ``history_s`` before ``t_s`` (after a seek)."""
        self.history = History()
        for m in self.recording.messages(t_s - self.history_s, t_s, topics=self._diag_topics):
            self.history.append(m.msg)

    def snapshot(self) -> Snapshot:
        t = self.player.time_s
        if self._last_t is None or t < self._last_t or t - self._last_t > 1.0:
            self._refill(t)
        else:
            for m in self.recording.messages(self._last_t + 1e-9, t, topics=self._diag_topics):
                self.history.append(m.msg)
        self._last_t = t
        snap = self.recording.snapshot_at(t)

        def rec(topic: str | None) -> Received | None:
            m = snap.get(topic) if topic else None
            return None if m is None else Received(m.msg, max(0.0, t - m.log_s))
        return Snapshot(states={r: rec(self._state_topics.get(r)) for r in (1, 2)},
                        status=rec(self._status_topics[0] if self._status_topics else None),
                        diag=rec(self._diag_topics[0] if self._diag_topics else None))


def replay_markdown(rec: Recording, player: ReplayPlayer, snap: Snapshot) -> str:
    state = "playing" if player.playing else "paused"
    lines = [f"**Replay** `{rec.path.name}` — pair `{rec.pair}`",
             f"{state} ×{player.speed:g} · t = {player.position_s:6.2f} / {player.duration_s:.2f} s",
             "", "_Replay mode: nothing is sent to any robot._"]
    if snap.diag is not None:
        d: schemas.Diag = snap.diag.msg
        lines += ["", f"controller `{d.controller}` · "
                      f"FSM {fsm_text(d)} · "
                      f"Δ = {d.rel_disp_m * 100:.2f} cm · K_eq {d.k_eq_n_per_m:.0f} N/m",
                  "parameters: " + ", ".join(f"`{k}={v:g}`" for k, v in sorted(d.params.items())),
                  f"last command: {d.last_command or '—'}" +
                  (f" by `{d.last_operator}`" if d.last_operator else "")]
    return "\n".join(lines)


class ReplayConsole:
    """A viser app that replays ``recording``; ``start()`` / ``close()`` like the live one."""

    def __init__(self, recording: Recording, host: str = "127.0.0.1", port: int = 8080,
                 speed: float = 1.0, rate_hz: float = 30.0, distance_m: float | None = None):
        security.check_bind_host(host, False)
        self.recording = recording
        self.player = ReplayPlayer(recording, speed=speed)
        self.feed = ReplayFeed(recording, self.player)
        self.host, self.requested_port, self.rate_hz = host, port, rate_hz
        self.distance_m = nao_pair().distance_m if distance_m is None else distance_m
        self.policy = security.OriginPolicy(bind_host=host, extra_origins=())
        self.server: viser.ViserServer | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._scrubbing = False

    @property
    def port(self) -> int:
        assert self.server is not None
        return self.server.get_port()

    def start(self) -> "ReplayConsole":
        with security.origin_guard(self.policy):
            server = viser.ViserServer(host=self.host, port=self.requested_port, verbose=False,
                                       label=f"Tandem replay — {self.recording.path.name}")
        self.server = server
        security.disable_share(server)
        server.gui.configure_theme(show_share_button=False, control_width="large")
        server.initial_camera.position = (-0.55, -0.75, 0.65)
        server.initial_camera.look_at = (self.distance_m / 2, 0.0, 0.18)
        self.scene = PairScene(server, self.distance_m)
        self.scene.gizmo.visible = False            # no goals in replay
        gui = server.gui
        with gui.add_folder("Timeline", order=0.5):
            self.play_btn = gui.add_button("Play / pause")
            self.speed = gui.add_dropdown("Speed", SPEEDS, initial_value="1")
            self.slider = gui.add_slider("Time (s)", min=0.0,
                                         max=max(self.player.duration_s, 1e-3), step=1 / 60,
                                         initial_value=0.0)
        self.info = gui.add_markdown("")
        self.plots = PlotPanel(gui)
        self.play_btn.on_click(lambda _: self.player.pause() if self.player.playing
                               else self.player.play())
        self.speed.on_update(lambda _: self.player.set_speed(float(self.speed.value)))
        self.slider.on_update(self._scrubbed)
        self.player.play()
        self._thread = threading.Thread(target=self._loop, name="replay-draw", daemon=True)
        self._thread.start()
        return self

    def _scrubbed(self, _: Any) -> None:
        if not self._scrubbing:             # a user moved it (not our own update)
            self.player.seek(float(self.slider.value))

    def _loop(self) -> None:
        run_frames(lambda _now: self.draw(), lambda: self.server, self.rate_hz, self._stop,
                   "replay")

    def draw(self) -> None:
        assert self.server is not None
        snap = self.feed.snapshot()
        with self.server.atomic():
            self.scene.update(snap, time.monotonic())
            self.plots.update(self.feed.history)
            self.info.content = replay_markdown(self.recording, self.player, snap)
            self._scrubbing = True
            try:
                self.slider.value = round(self.player.position_s, 3)
            finally:
                self._scrubbing = False

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self.server is not None:
            self.server.stop()
            self.server = None


def run_replay(recording: Recording, args: argparse.Namespace) -> int:
    """``tandem replay FILE.mcap``: serve the replay console until Ctrl-C."""
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    console = ReplayConsole(recording, port=getattr(args, "port", 8080),
                            speed=getattr(args, "speed", 1.0)).start()
    print(f"replay console: http://127.0.0.1:{console.port}  (Ctrl-C to stop)", flush=True)
    try:
        duration = getattr(args, "duration", None)
        stop.wait(duration)
    finally:
        console.close()
    return 0
