"""The world the server plans in and the global path it follows: :class:`World` (and a
console's :class:`WorldEdit` of it) with its obstacles (:class:`ObstacleShape`), and
:class:`PathInfo`.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from robots.wire.fields import (
    STRUCT_OPTS,
    XY,
    Angle,
    Count,
    Duration,
    Message,
    Meters,
    Name,
    Seq,
    Stamp,
    Text,
)

MAX_OBSTACLES = 32
MAX_POLYGON = 16                   # vertices per obstacle
MAX_PATH = 128                     # poses of a published path
Pose2 = tuple[Meters, Meters, Angle]                # x m, y m, yaw rad


class ObstacleShape(msgspec.Struct, **STRUCT_OPTS):
    """One obstacle of a world: a name and its polygon's vertices (world frame, m)."""
    name: Name
    polygon: Annotated[list[XY], msgspec.Meta(min_length=3, max_length=MAX_POLYGON)]


class World(Message, **STRUCT_OPTS):
    """The world the server plans in (``server/world``, latest wins): the bounds' corners
    ((xmin, ymin), (xmax, ymax)) and the obstacles, as in a world file (``controller.world``,
    which the receiver also validates it with); ``revision`` counts the server's changes."""
    seq: Seq
    stamp_s: Stamp
    operator: Name
    bounds: tuple[XY, XY]
    obstacles: Annotated[list[ObstacleShape], msgspec.Meta(max_length=MAX_OBSTACLES)] = []
    revision: Count = 0


class WorldEdit(World, **STRUCT_OPTS):
    """A console's edited world for the server (``server/world_edit``; control holder only)."""


class PathInfo(Message, **STRUCT_OPTS):
    """The global path the server follows (``server/path``): its poses of the object's centre,
    the figures of the plan, the waypoint walked to now and what the follower does.

    ``state``: ``idle`` (no goal on a world), ``planning``, ``following``, ``blocked`` (the
    pair stopped in front of an obstacle, replanning), ``no_path`` (``reason`` says why),
    ``reached``."""
    seq: Seq
    stamp_s: Stamp
    state: Literal["idle", "planning", "following", "blocked", "no_path", "reached"]
    goal_pose: Pose2 | None = None
    found: bool = False
    poses: Annotated[list[Pose2], msgspec.Meta(max_length=MAX_PATH)] = []
    length_m: Annotated[float, msgspec.Meta(ge=0.0, le=1e4)] = 0.0
    turn_rad: Annotated[float, msgspec.Meta(ge=0.0, le=1e4)] = 0.0
    plan_time_s: Duration = 0.0
    min_clearance_m: Meters | None = None
    waypoint: Count = 0
    reason: Text = ""
    world_revision: Count = 0          # the world revision the path was planned in
