"""The operator console: a viser web app that is a *client* of the pair's state stream.

``Console(node, pair)`` subscribes (latest-wins) to both robots' state, the server status and
the diagnostics on ``node``; ``start()`` opens the web server (127.0.0.1 by default, same-origin
WebSockets only, no share tunnel) and a draw thread that redraws the scene at ``rate_hz`` inside
``server.atomic()``. GUI callbacks only validate and publish Goal / Params / EStop / SimControl;
nothing here touches a controller object or waits on the control loop. ``close()`` stops both.
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from collections.abc import Sequence
from typing import Any

import viser

from robots.nao_pair import nao_pair
from server.console import frame_cap, security
from server.console.banner import (
    Condition,
    banner_markdown,
    motion_refusal,
    pair_condition,
    startup_condition,
)
from server.console.commands import Commander, ControlArbiter
from server.console.controls import ClientPanel
from server.console.extras import DemoMenu, RecordPanel
from server.console.feed import Feed
from server.console.goal import GoalDraft, describe, floor_goal, pair_pose
from server.console.pacing import run_frames
from server.console.plots import PlotPanel, add_status, status_markdown
from server.console.scene import PairScene
from server.console.watch import PairWatch
from server.console.world_view import WorldView
from server.net import transport
from server.pair.setup import Setup

log = logging.getLogger("tandem.console")

# Every scene update is a WebSocket message to each browser and (viser renders on demand) one
# frame of its WebGL renderer: 20 Hz keeps motion smooth at two thirds of 30 Hz's browser load.
SCENE_RATE_HZ = 20.0
PLOT_PERIOD_S = 0.2
STATUS_PERIOD_S = 0.2        # banner, E-STOP look, tuning sync, camera
STATUS_TEXT_PERIOD_S = 0.5   # the long status markdown (re-rendered whole by each browser)


class Console:
    """The web console of pair ``pair`` on ``node`` (a :class:`transport.Node` already open).

    ``host``/``port``: where the web server listens (``port=0``: any free port; see
    :attr:`port`). A non-loopback ``host`` needs ``allow_remote=True`` (the CLI's explicit
    ``--console-host``); ``extra_origins`` are public origins of an authenticating reverse
    proxy whose pages may open the WebSocket. ``simulation`` shows the disturbance panel;
    ``max_fps`` caps the pages' frame rate (:mod:`frame_cap`).
    """

    def __init__(self, node: transport.Node, pair: str, host: str = "127.0.0.1",
                 port: int = 8080, *, allow_remote: bool = False,
                 extra_origins: Sequence[str] = (), rate_hz: float = SCENE_RATE_HZ,
                 simulation: bool = True, distance_m: float | None = None,
                 max_fps: float = frame_cap.MAX_FPS) -> None:
        security.check_bind_host(host, allow_remote)
        if node.pair != pair:
            raise ValueError(f"node is for pair {node.pair!r}, not {pair!r}")
        self.node, self.pair, self.host, self.requested_port = node, pair, host, port
        self.rate_hz = float(rate_hz)
        self.simulation = simulation
        # where robot 2 stands from robot 1 (m): the pair's own (robots.nao_pair) unless given
        self.distance_m = nao_pair().distance_m if distance_m is None else distance_m
        self.policy = security.OriginPolicy(bind_host=host, extra_origins=tuple(extra_origins),
                                            page_head=frame_cap.script(max_fps))
        self.feed = Feed(node, pair)
        self.alive = node.liveliness()
        self.arbiter = ControlArbiter(self._holder_changed)
        self.commander = Commander(node, node.role, self.arbiter)
        self.goal = GoalDraft(Setup().planner_params(), self._goal_changed)
        self.watch = PairWatch()
        self.world_view = WorldView(node, pair, self.arbiter)    # the room, paths, edits
        self.server: viser.ViserServer | None = None
        self.scene: PairScene | None = None
        self.panels: dict[int, ClientPanel] = {}
        self._panels_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.frames = 0
        self.draw_s_max = 0.0
        self.draw_times_s: collections.deque[float] = collections.deque(maxlen=600)

    # --- lifecycle ---------------------------------------------------------------------------
    @property
    def port(self) -> int:
        if self.server is None:
            raise RuntimeError("console not started")
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        return f"http://{host}:{self.port}"

    def start(self) -> Console:
        """Open the web server and start the draw thread; returns self."""
        if self.server is not None:
            return self
        with security.origin_guard(self.policy):
            server = viser.ViserServer(host=self.host, port=self.requested_port, verbose=False,
                                       label=f"Tandem console — {self.pair}")
        self.server = server
        try:
            security.disable_share(server)
            server.gui.configure_theme(show_share_button=False, control_width="large",
                                       titlebar_content=None)
            mid = self.distance_m / 2
            # the pair left of centre: the control panel covers the right of the view
            server.initial_camera.position = (mid - 0.1, -1.4 - self.distance_m, 0.95)
            server.initial_camera.look_at = (mid + 0.35, 0.0, 0.15)
            self.scene = PairScene(server, self.distance_m)
            self.world_view.attach(server)
            self.status_md = add_status(server.gui)
            self.plots = PlotPanel(server.gui)
            self.recording = RecordPanel(server.gui, self.node, self.pair)
            self.demos = DemoMenu(server.gui)
            self.scene.gizmo.on_update(self._gizmo_moved)
            server.scene.on_click(modifier="shift")(self._floor_clicked)
            server.on_client_connect(self._client_connected)
            server.on_client_disconnect(self._client_disconnected)
            self._thread = threading.Thread(target=self._draw_loop, name="console-draw",
                                            daemon=True)
            self._thread.start()
        except BaseException:
            self.close()
            raise
        log.info(security.describe(self.host, self.port, self.policy.extra_origins))
        return self

    def close(self) -> None:
        """Stop drawing and the web server; never raises."""
        self._stop.set()
        self.world_view.close()
        for extra in (getattr(self, "recording", None), getattr(self, "demos", None)):
            if extra is not None:
                try:
                    extra.close()
                except Exception:  # noqa: BLE001 - closing must finish
                    log.exception("closing a console panel failed")
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self.server is not None:
            try:
                self.server.stop()
            except Exception:      # noqa: BLE001 - closing must finish
                log.exception("stopping the viser server failed")
            self.server = None

    def __enter__(self) -> Console:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- clients -----------------------------------------------------------------------------
    def _client_connected(self, client: viser.ClientHandle) -> None:
        assert self.scene is not None
        panel = ClientPanel(client, self.commander, simulation=self.simulation,
                            goal=self.goal, pair_pose=lambda: pair_pose(self.feed.snapshot()))
        with self._panels_lock:
            self.panels[client.client_id] = panel
        self.world_view.panel(client, lambda: pair_pose(self.feed.snapshot()))

    def _client_disconnected(self, client: viser.ClientHandle) -> None:
        with self._panels_lock:
            panel = self.panels.pop(client.client_id, None)
        if panel is not None:
            panel.tuning.close()
        self.arbiter.release(client.client_id)
        self.commander.forget(client.client_id)
        self.world_view.forget(client.client_id)

    def _gizmo_moved(self, event: Any) -> None:
        """A drag of the goal gizmo: dropping it composes a goal and previews it (holder
        only; a viewer's drag is put back); the walk waits for *Start walking to goal*."""
        phase = getattr(event, "phase", "end")
        self.goal.dragging = phase != "end"
        if phase != "end" or event.client_id is None:
            return
        assert self.scene is not None
        if not self.arbiter.may_command(event.client_id):
            self.goal.clear()
            with self._panels_lock:
                panel = self.panels.get(event.client_id)
            if panel is not None:
                panel.show_goal("**not composed**: you do not hold control")
            return
        self.goal.propose(self.scene.gizmo_pose(), pair_pose(self.feed.snapshot()))

    def _floor_clicked(self, event: Any) -> None:
        """A Shift+click on the floor composes a goal there at the pair's heading and previews
        it, as a dropped gizmo does (holder only); the gizmo then turns it."""
        with self._panels_lock:
            panel = self.panels.get(event.client_id)
        if not self.arbiter.may_command(event.client_id):
            if panel is not None:
                panel.show_goal("**not composed**: you do not hold control")
            return
        pair = pair_pose(self.feed.snapshot())
        try:
            goal = floor_goal(event.ray_origin, event.ray_direction, pair)
        except ValueError as exc:
            if panel is not None:
                panel.show_goal(f"**not composed**: {exc}")
            return
        self.goal.propose(goal, pair)

    def _goal_changed(self, preview, pose) -> None:
        """Show the goal being composed on every page: the gizmo there, its footsteps and
        what the walk takes (nothing composed: the gizmo goes back to the pair)."""
        if self.scene is None:
            return
        through_world = self.world_view.world is not None   # its global path, not footsteps
        self.scene.show_preview(None if preview is None or through_world else preview.landings)
        self.world_view.propose(pose, pair_pose(self.feed.snapshot()))
        if pose is not None:
            self.scene.place_gizmo(pose)
        text = "_no goal composed_" if pose is None else \
            self.world_view.goal_text(pose) if through_world else describe(preview, pose)
        with self._panels_lock:
            panels = list(self.panels.values())
        for panel in panels:
            try:
                panel.show_goal(text)
            except Exception:      # noqa: BLE001 - a closing client must not break the others
                log.debug("could not update a panel", exc_info=True)

    def _holder_changed(self, holder: int | None, previous: int | None) -> None:
        with self._panels_lock:
            panels = list(self.panels.values())
        for panel in panels:
            try:
                panel.set_holder(holder, previous)
            except Exception:      # noqa: BLE001 - a closing client must not break the others
                log.debug("could not update a panel", exc_info=True)
        log.info("control: %s", "nobody" if holder is None else self.commander.operator(holder))

    # --- drawing -----------------------------------------------------------------------------
    def _draw_loop(self) -> None:
        last = {"plot": 0.0, "status": 0.0, "text": 0.0}
        periods = {"plot": PLOT_PERIOD_S, "status": STATUS_PERIOD_S, "text": STATUS_TEXT_PERIOD_S}

        def frame(now: float) -> None:
            due = {k: now - last[k] >= p for k, p in periods.items()}
            try:
                self._draw(now, due["plot"], due["status"], due["text"])
            finally:
                last.update({k: now for k, d in due.items() if d})
                took = time.monotonic() - now
                self.draw_times_s.append(took)
                self.draw_s_max = max(self.draw_s_max, took)
                self.frames += 1

        run_frames(frame, lambda: self.server, self.rate_hz, self._stop)

    def _draw(self, now: float, plots: bool, status: bool, text: bool) -> None:
        server, scene = self.server, self.scene
        if server is None or scene is None or not self.panels:
            return          # nobody looks: a page that connects gets the state as it is then
        snap = self.feed.snapshot()
        with server.atomic():
            scene.update(snap, now)
            if plots:
                self.plots.update(self.feed.history)
            if text:
                self.status_md.content = status_markdown(
                    snap, self.alive.alive(), list(self.commander.log), self.policy.refused)
        if status:
            pose = pair_pose(snap)
            with server.atomic():
                self.world_view.update()
            if pose is not None:
                with server.atomic():
                    scene.follow_ground(pose[:2])
                    if self.goal.pose is None and not self.goal.dragging:
                        scene.place_gizmo(pose)         # nothing composed: back to the pair
            cond = pair_condition(snap, self.alive.alive(),
                                  concerns=self.watch.concerns(snap, now))
            startup = self.node.startup
            if snap.status is None and startup is not None and startup.waiting():
                cond = startup_condition(startup.waiting(), startup.last_cause)
            self.commander.motion_refused = motion_refusal(cond)
            with self._panels_lock:
                panels = list(self.panels.values())
            for panel in panels:
                try:
                    panel.update(cond, snap, now)
                except Exception:      # noqa: BLE001 - a closing client must not break the others
                    log.debug("could not update a panel", exc_info=True)

    def announce_stopped(self, linger_s: float = 0.5) -> None:
        """Say on every page that the server and this console are stopping (a closed page
        keeps the last banner under its "disconnected" veil), then let it reach the browsers."""
        cond = Condition("stop", "SERVER STOPPED", "tandem serve (or this console) is shutting "
                         "down; this page has lost its connection",
                         "restart it: <code>make run</code> (or <code>tandem serve</code>), "
                         "then reload this page")
        self._stop.set()                                 # the draw thread would overwrite it
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        with self._panels_lock:
            panels = list(self.panels.values())
        for panel in panels:
            try:
                panel.banner.content = banner_markdown(cond)
            except Exception:      # noqa: BLE001 - stopping must finish
                log.debug("could not update a panel", exc_info=True)
        if self.server is not None:
            self.server.flush()
        time.sleep(linger_s)

    # --- for tests and embedding ------------------------------------------------------------
    def draw_stats(self) -> dict[str, float]:
        """Frames drawn, and median / p95 / max draw time (s) over the last 600 frames."""
        times = sorted(self.draw_times_s)
        if not times:
            return {"frames": 0, "median_s": 0.0, "p95_s": 0.0, "max_s": 0.0}
        return {"frames": float(self.frames), "median_s": times[len(times) // 2],
                "p95_s": times[int(0.95 * (len(times) - 1))], "max_s": times[-1]}

    def scene_node_names(self) -> list[str]:
        """Names of the scene nodes the server holds (robots are under /robot1, /robot2)."""
        if self.server is None:
            return []
        api: Any = self.server.scene
        handles = getattr(api, "_handle_from_node_name", {})
        return sorted(handles)
