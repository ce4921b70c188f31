"""The world in the live loop (issue 21): the one the server plans in, a console's edits to it,
the path followed through it (:class:`~server.pair.path_following.PathFollower`), and what is
published about them: the world on ``server/world`` (on a change and every
:data:`WORLD_PERIOD_S`, so a console or simulator that joins later gets it) and the path on
``server/path`` (on a change and every :data:`PATH_PERIOD_S`).

A world message is validated twice: by its schema on receipt (sizes, finite numbers, bounds'
order) and by :func:`controller.world.parse_world` as a world file is, so a bad edit is
refused with the field it names and changes nothing.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Callable

from controller import planner as lp
from controller.world import Obstacle, World, WorldError, parse_world
from robots.wire import schemas, topics
from server.pair.path_following import PathFollower, committed_pose, follow_params, next_pose

log = logging.getLogger("tandem.server")

WORLD_PERIOD_S = 1.0
PATH_PERIOD_S = 0.5
LOCAL_CLEARANCE_M = 0.0     # the local planner's last guard: soles and object must not touch


def placed(world: World, file_xy_m: tuple[float, float],
           start_xy_m: tuple[float, float]) -> World:
    """``world`` moved so that its point ``file_xy_m`` (the pair's start in the file's frame,
    m) lands on ``start_xy_m`` (the object's centre where the pair starts, world frame, m):
    the simulated pair starts where its robots do, a room is drawn wherever it likes."""
    dx, dy = start_xy_m[0] - file_xy_m[0], start_xy_m[1] - file_xy_m[1]
    (x0, y0), (x1, y1) = world.bounds
    return World(((x0 + dx, y0 + dy), (x1 + dx, y1 + dy)),
                 tuple(Obstacle(o.name, tuple((x + dx, y + dy) for x, y in o.polygon))
                       for o in world.obstacles))


def world_message(world: World, seq: int, operator: str, revision: int,
                  kind: type[schemas.World] = schemas.World) -> schemas.World:
    """``world`` as a wire message (``schemas.World``, or ``schemas.WorldEdit`` by a console)."""
    (x0, y0), (x1, y1) = world.bounds
    return kind(seq=seq, stamp_s=time.time(), operator=operator,
                bounds=((x0, y0), (x1, y1)), revision=revision,
                obstacles=[schemas.ObstacleShape(name=o.name, polygon=[tuple(p) for p in o.polygon])
                           for o in world.obstacles])


def world_from_message(msg: schemas.World) -> World:
    """The world a message carries, validated as a world file is.

    Raises:
        WorldError: naming the failing field.
    """
    return parse_world({"bounds": [list(msg.bounds[0]), list(msg.bounds[1])],
                        "obstacles": [{"name": o.name, "polygon": [list(p) for p in o.polygon]}
                                      for o in msg.obstacles]})


class WorldLink:
    """The loop's world: holds it, applies edits, drives the path follower, publishes both.

    Args:
        world: the world file's (None: no world; an edit brings one).
        setup: the central modules' setup (the local planner, the footprint).
        post: ``post(key, message)`` queues a message for publishing (the loop's outbox).
        pair: the pair's name (the keys).
    """

    def __init__(self, world: World | None, setup, post: Callable[[str, object], None],
                 pair: str) -> None:
        self.follower = PathFollower(None, setup.planner_params(), follow_params(setup))
        self.world: World | None = None
        self._post, self.pair = post, pair
        self._seq = 0
        self._world_at = -math.inf
        self._path_at = -math.inf
        self._path_key: tuple | None = None
        if world is not None:
            self.follower.set_world(world, None)
            self.world = world

    @property
    def obstacles(self):
        """The local planner's map of the world in use (the last guard)."""
        return self.follower.obstacles

    def edit(self, msg: schemas.WorldEdit, plan: lp.LocalPlan, t_s: float) -> str:
        """Take a console's world; returns what to tell the operator (a refusal says why).

        Args:
            msg: the edit (already schema-checked).
            plan: the local plan now (replanning starts where its next step ends).
            t_s: now (s, the controller's clock).
        """
        try:
            world = world_from_message(msg)
        except WorldError as exc:
            return f"world from {msg.operator} refused: {exc}"
        self.world = world
        self.follower.set_world(world, next_pose(plan, t_s), "the world changed")
        self._world_at = -math.inf                        # published at once
        log.info("world from %s: %d obstacles (revision %d)", msg.operator,
                 len(world.obstacles), self.follower.revision)
        return ""

    def goal(self, goal: schemas.Goal, plan: lp.LocalPlan, t_s: float) -> bool:
        """A pose goal planned through the world; False when there is no world (the local
        planner takes the goal directly) or the goal is a velocity (the path is dropped)."""
        if self.world is None or goal.pose is None:
            self.follower.cancel()
            return False
        self.follower.set_goal(tuple(goal.pose), committed_pose(plan, t_s))
        return True

    def cancel(self, reset: bool = False) -> None:
        """Drop the path; ``reset``: the world restarted with the pair (its drift is gone)."""
        self.follower.cancel()
        if reset:
            self.follower.drift = (0.0, 0.0, 0.0)

    def publish(self, now_s: float) -> None:
        """The world and the path, when changed or due (never raises into the tick); nothing
        without a world (there is no path to follow)."""
        f = self.follower
        if self.world is None:
            return
        if now_s - self._world_at >= WORLD_PERIOD_S:
            self._world_at = now_s
            self._seq += 1
            self._post(topics.world_key(self.pair),
                       world_message(self.world, self._seq, "server", f.revision))
        key = (f.state, f.index, id(f.result), f.path_revision)
        if key != self._path_key or now_s - self._path_at >= PATH_PERIOD_S:
            self._path_key, self._path_at = key, now_s
            self._seq += 1
            self._post(topics.path_key(self.pair),
                       schemas.PathInfo(seq=self._seq, stamp_s=time.time(), **f.summary()))

    def close(self) -> None:
        self.follower.close()
