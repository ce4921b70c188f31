"""The world in the console (issue 21): the room's bounds and obstacles drawn from the server's
``server/world`` message, the path the server follows (``server/path``) with its footprints,
a composed goal's path previewed before *Start walking to goal* (the global planner run here,
off the draw thread, with the server's parameters: planning time, length, or "no path" and its
reason), and obstacles added and dragged by the control holder, each change sent to the
server as a ``WorldEdit`` (``server/world_edit``).

:class:`WorldView` is shared by every page, like :class:`~server.console.scene.PairScene`;
:meth:`WorldView.panel` adds one page's *World* folder.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from typing import Any, Callable

import numpy as np
import viser

from controller.footprint import pair_footprint
from controller.global_planner import plan_path
from controller.obstacles import Pose
from controller.world import Obstacle, World, WorldError
from robots.wire import schemas, topics
from server.console.commands import ControlArbiter
from server.console.scene import GROUND_Z_M, polyline_segments, set_if_changed
from server.live.world_link import world_from_message, world_message
from server.net import transport
from server.pair.path_following import follow_params
from server.pair.setup import Setup

log = logging.getLogger("tandem.console")

OBSTACLE_RGB = (110, 120, 140)
BOUNDS_RGB = (90, 90, 90)
PATH_RGB = (235, 140, 30)            # the server's path
PREVIEW_PATH_RGB = (40, 160, 80)     # a composed goal's path (as its footsteps)
OBSTACLE_HEIGHT_M = 0.3              # drawn height of an obstacle's outline
NEW_OBSTACLE_M = 0.3                 # side of an added square obstacle
NEW_OBSTACLE_AHEAD_M = 1.2           # where it is added: this far ahead of the pair
FOOTPRINTS_SHOWN = 24                # footprints drawn along a path, at most


def prism_segments(polygon: list[tuple[float, float]], height_m: float) -> np.ndarray:
    """(N, 2, 3) segments of a polygon's outline at the floor and at ``height_m``, joined."""
    low = polyline_segments(polygon, GROUND_Z_M, closed=True)
    high = polyline_segments(polygon, height_m, closed=True)
    posts = np.array([[(x, y, GROUND_Z_M), (x, y, height_m)] for x, y in polygon],
                     dtype=np.float32)
    return np.concatenate([low, high, posts])


def path_segments(poses: list[Pose], params, every: int | None = None) -> np.ndarray:
    """The path of the object's centre and the pair's footprints at some of its poses."""
    if not poses:
        return np.zeros((0, 2, 3), np.float32)
    segs = [polyline_segments([(p[0], p[1]) for p in poses], 2 * GROUND_Z_M)]
    every = every or max(1, math.ceil(len(poses) / FOOTPRINTS_SHOWN))
    shown = list(poses[::every]) + ([poses[-1]] if (len(poses) - 1) % every else [])
    for pose in shown:
        for poly in pair_footprint(tuple(pose), params.footprint):
            segs.append(polyline_segments([tuple(q) for q in poly], 2 * GROUND_Z_M, closed=True))
    return np.concatenate(segs)


def describe_plan(plan: Any) -> str:
    """One line on a planned path: its length and turn, planning time and clearance, or
    "no path" and why."""
    if isinstance(plan, Exception):
        return f"**no path**: {plan}"
    if not plan.found:
        return f"**no path**: {plan.reason} (planned in {plan.plan_time_s:.2f} s)"
    return (f"path {plan.length_m:.2f} m, turning {math.degrees(plan.turn_rad):.0f}°, "
            f"{len(plan.path)} waypoints; planned in {plan.plan_time_s:.2f} s, clearance "
            f"{plan.min_clearance_m * 100:.1f} cm")


class WorldView:
    """The world's drawing, the path preview and the obstacle editing of one console."""

    def __init__(self, node: transport.Node, pair: str, arbiter: ControlArbiter,
                 setup: Setup | None = None) -> None:
        self.node, self.pair, self.arbiter = node, pair, arbiter
        self.params = follow_params(setup or Setup())
        self.world_box = node.latest(topics.world_key(pair), "world")
        self.path_box = node.latest(topics.path_key(pair), "path")
        self.world: World | None = None
        self.revision = -1
        self.preview: Any = None               # the composed goal's GlobalPlan (or None)
        self.preview_text = ""
        self.action_text = ""
        self._lock = threading.Lock()
        self._job: tuple | None = None
        self._job_seq = 0
        self._wake = threading.Event()
        self._seq = 0
        self._panels: list[Any] = []
        self._handles: dict[str, Any] = {}
        self._obstacles: dict[str, Any] = {}
        self.server: viser.ViserServer | None = None
        self._path_seq = -1
        self._thread = threading.Thread(target=self._plan_loop, name="console-plan",
                                        daemon=True)
        self._stop = threading.Event()
        self._thread.start()

    # --- the scene ---------------------------------------------------------------------------
    def attach(self, server: viser.ViserServer) -> None:
        """Make the shared scene nodes."""
        self.server = server
        scene = server.scene
        empty = np.zeros((0, 2, 3), np.float32)
        self.bounds = scene.add_line_segments("/world/bounds", empty, BOUNDS_RGB,
                                              thickness=0.004, visible=False)
        self.path = scene.add_line_segments("/world/path", empty, PATH_RGB, thickness=0.003,
                                            visible=False)
        self.preview_line = scene.add_line_segments("/world/preview_path", empty,
                                                    PREVIEW_PATH_RGB, thickness=0.003,
                                                    visible=False)

    def update(self) -> None:
        """Redraw what changed: the world (a new revision or content), the server's path."""
        if self.server is None:
            return
        item = self.world_box.get()
        if item is not None:
            try:
                world = world_from_message(item[0])
            except WorldError as exc:
                log.warning("world from the server not drawn: %s", exc)
                world = None
            if world is not None and world != self.world:
                self._draw_world(world)
        item = self.path_box.get()
        if item is not None and item[0].seq != self._path_seq:
            msg: schemas.PathInfo = item[0]
            self._path_seq = msg.seq
            shown = msg.found and msg.state in ("planning", "following", "blocked")
            if shown:
                set_if_changed(self.path, "points", path_segments(list(msg.poses), self.params),
                               tol=1e-4)
            set_if_changed(self.path, "visible", shown)
            self._show()

    def _draw_world(self, world: World) -> None:
        scene = self.server.scene
        self.world = world
        (x0, y0), (x1, y1) = world.bounds
        set_if_changed(self.bounds, "points", polyline_segments(
            [(x0, y0), (x1, y0), (x1, y1), (x0, y1)], GROUND_Z_M, closed=True), tol=1e-4)
        set_if_changed(self.bounds, "visible", True)
        names = set(world.names())
        for name in list(self._obstacles):
            if name not in names:
                self._obstacles.pop(name).remove()
                self._handles.pop(name).remove()
        for ob in world.obstacles:
            segs = prism_segments(list(ob.polygon), OBSTACLE_HEIGHT_M)
            cx, cy = np.mean(np.asarray(ob.polygon), axis=0)
            if ob.name not in self._obstacles:
                self._obstacles[ob.name] = scene.add_line_segments(
                    f"/world/obstacles/{ob.name}", segs, OBSTACLE_RGB, thickness=0.004)
                handle = scene.add_transform_controls(
                    f"/world/handles/{ob.name}", scale=0.25, line_width=3.0,
                    active_axes=(True, True, False), disable_rotations=True,
                    position=(float(cx), float(cy), OBSTACLE_HEIGHT_M), depth_test=False)
                handle.on_update(lambda ev, name=ob.name: self._dragged(name, ev))
                self._handles[ob.name] = handle
            else:
                set_if_changed(self._obstacles[ob.name], "points", segs, tol=1e-4)
                set_if_changed(self._handles[ob.name], "position",
                               (float(cx), float(cy), OBSTACLE_HEIGHT_M))

    # --- the preview of a composed goal ------------------------------------------------------
    def propose(self, goal: Pose | None, start: Pose | None) -> None:
        """Plan the path to a composed goal from ``start`` (the pair now) off the draw thread;
        None clears the preview."""
        with self._lock:
            self._job_seq += 1
            self._job = None if goal is None or start is None or self.world is None else \
                (self._job_seq, self.world, tuple(start), tuple(goal))
            if self._job is None:
                self.preview, self.preview_text = None, "" if goal is None or \
                    self.world is None else "no path preview: the pair's pose is not known"
        if goal is None or self.world is None:
            if self.server is not None:
                set_if_changed(self.preview_line, "visible", False)
            self._show()
        self._wake.set()

    @staticmethod
    def goal_text(goal: Pose) -> str:
        """The goal panel's line for a goal planned through the world."""
        return (f"goal ({goal[0]:+.2f} m, {goal[1]:+.2f} m, {math.degrees(goal[2]):+.0f}°): "
                "planned around the room's obstacles, its path previewed in green (*World*) "
                "— press *Start walking to goal*")

    def wait_preview(self, timeout_s: float = 10.0) -> Any:
        """The preview once planned (tests and scripts)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with self._lock:
                if self._job is None:
                    return self.preview
            time.sleep(0.02)
        return None

    def _plan_loop(self) -> None:
        while not self._stop.is_set():
            self._wake.wait(0.5)
            self._wake.clear()
            with self._lock:
                job = self._job
            if job is None:
                continue
            seq, world, start, goal = job
            try:
                plan = plan_path(world, start, goal, self.params)
            except (ValueError, WorldError) as exc:
                plan = exc
            with self._lock:
                if self._job is None or self._job[0] != seq:
                    continue                     # a newer goal was composed meanwhile
                self._job, self.preview = None, plan
                self.preview_text = "preview: " + describe_plan(plan)
            if self.server is not None:
                found = not isinstance(plan, Exception) and plan.found
                with self.server.atomic():
                    if found:
                        set_if_changed(self.preview_line, "points",
                                       path_segments(list(plan.path), self.params), tol=1e-4)
                    set_if_changed(self.preview_line, "visible", found)
            self._show()

    # --- editing (the control holder only) ---------------------------------------------------
    def add_obstacle(self, client_id: int | None, at: Pose | None) -> str:
        """Add a square obstacle ahead of the pair (``at``: its pose); returns what happened."""
        if not self.arbiter.may_command(client_id):
            return "**not added**: you do not hold control"
        if self.world is None or at is None:
            return "**not added**: no world from the server yet (tandem serve --world FILE)"
        k = 1
        while f"box{k}" in self.world.names():
            k += 1
        cx = at[0] + NEW_OBSTACLE_AHEAD_M * math.cos(at[2])
        cy = at[1] + NEW_OBSTACLE_AHEAD_M * math.sin(at[2])
        h = NEW_OBSTACLE_M / 2
        ob = Obstacle(f"box{k}", ((cx - h, cy - h), (cx + h, cy - h), (cx + h, cy + h),
                                  (cx - h, cy + h)))
        return self._send(client_id, self.world.with_obstacle(ob), f"added {ob.name}")

    def _dragged(self, name: str, event: Any) -> None:
        """A drag of an obstacle's handle: dropped by the holder, the obstacle moves there
        (the server gets the world); a viewer's drag is put back."""
        if getattr(event, "phase", "end") != "end" or self.world is None:
            return
        handle = self._handles.get(name)
        if handle is None or name not in self.world.names():
            return
        ob = self.world.obstacle(name)
        cx, cy = np.mean(np.asarray(ob.polygon), axis=0)
        if not self.arbiter.may_command(event.client_id):
            handle.position = (float(cx), float(cy), OBSTACLE_HEIGHT_M)
            self._show("**not moved**: you do not hold control")
            return
        dx, dy = float(handle.position[0] - cx), float(handle.position[1] - cy)
        moved = Obstacle(name, tuple((x + dx, y + dy) for x, y in ob.polygon))
        self._show(self._send(event.client_id, self.world.with_obstacle(moved),
                              f"moved {name} by ({dx:+.2f}, {dy:+.2f}) m"))

    def _send(self, client_id: int | None, world: World, what: str) -> str:
        self._seq += 1
        operator = f"{self.node.role}.c{client_id}"[:64]
        try:
            self.node.publish(topics.world_edit_key(self.pair),
                              world_message(world, self._seq, operator, 0, schemas.WorldEdit))
        except (schemas.MessageRejected, ValueError) as exc:
            return f"**not sent**: {exc}"
        return f"{what}: sent to the server"

    # --- the pages ---------------------------------------------------------------------------
    def panel(self, client: viser.ClientHandle, pair_pose: Callable[[], Pose | None]) -> None:
        """One page's *World* folder: the paths' figures and *Add obstacle*."""
        gui = client.gui
        with gui.add_folder("World", order=3.6):
            gui.add_markdown("Obstacles are drawn grey; drag a handle to move one (control "
                             "holder). The server's path is orange, a composed goal's green.")
            md = gui.add_markdown(self._text())
            add = gui.add_button("Add obstacle", hint="a 0.3 m box 1.2 m ahead of the pair")
            add.on_click(lambda ev: self._show(self.add_obstacle(ev.client_id, pair_pose())))
        with self._lock:
            self._panels.append((client.client_id, md))

    def forget(self, client_id: int) -> None:
        with self._lock:
            self._panels = [(c, m) for c, m in self._panels if c != client_id]

    def _path_text(self, msg: schemas.PathInfo) -> str:
        if msg.state == "idle":
            return "server: no path (no goal through the world)"
        if msg.state == "no_path":
            return f"server: **no path** — {msg.reason}"
        head = {"planning": "planning…", "following": "following",
                "blocked": f"**blocked** ({msg.reason}), replanning",
                "reached": "reached"}[msg.state]
        return (f"server: {head}; path {msg.length_m:.2f} m, waypoint {msg.waypoint} of "
                f"{max(len(msg.poses) - 1, 0)}, planned in {msg.plan_time_s:.2f} s")

    def _text(self) -> str:
        item = self.path_box.get()
        lines = [self._path_text(item[0]) if item is not None else "server: no path yet"]
        lines += [t for t in (self.preview_text, self.action_text) if t]
        return "\n\n".join(lines)

    def _show(self, action: str | None = None) -> None:
        """Every page's *World* text; ``action``: what the last edit did (kept until the next)."""
        if action is not None:
            self.action_text = action
        with self._lock:
            panels = list(self._panels)
        text = self._text()
        for _, md in panels:
            try:
                set_if_changed(md, "content", text)
            except Exception:      # noqa: BLE001 - a closing page must not break the others
                log.debug("could not update a panel", exc_info=True)

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
