"""The goal an operator is composing, shared by every page: the gizmo's pose or a typed one,
its footstep preview (:func:`controller.goal_preview.preview_goal`), and whether a drag is
under way. Nothing here sends a goal: *Start walking to goal* does, from the panel.

While no goal is being composed the gizmo snaps back to the pair (:func:`pair_pose`), so it is
where the operator looks when the next drag begins.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

from controller import planner as lp
from controller.goal_preview import GoalPreview, preview_goal
from controller.obstacles import Pose
from server.console.feed import Snapshot

FRAMES = ("world", "relative to the pair")


def pair_pose(snap: Snapshot) -> Pose | None:
    """The object centre (m) and the pair's heading (rad, robot 1 → robot 2) from both
    robots' reported torso (or CoM) positions; None before both have reported one."""
    xy = []
    for rid in (1, 2):
        rec = snap.states.get(rid)
        p = None if rec is None else (rec.msg.torso_xyz_m if rec.msg.torso_xyz_m is not None
                                      else rec.msg.com_pos_m)
        if p is None:
            return None
        xy.append((float(p[0]), float(p[1])))
    (x1, y1), (x2, y2) = xy
    return 0.5 * (x1 + x2), 0.5 * (y1 + y2), math.atan2(y2 - y1, x2 - x1)


def typed_goal(values: tuple[float, float, float], frame: str, pair: Pose | None) -> Pose:
    """The world goal pose of a typed (x m, y m, yaw deg) in ``frame`` (one of FRAMES).

    Raises:
        ValueError: a value is not finite, the frame is unknown, or the pair's pose is not
            known for a relative goal.
    """
    x, y, yaw_deg = values
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"the typed goal must be finite numbers; got {values!r}")
    yaw = math.remainder(math.radians(yaw_deg), 2 * math.pi)
    if frame == FRAMES[0]:
        return x, y, yaw
    if frame != FRAMES[1]:
        raise ValueError(f"goal frame must be one of {FRAMES}; got {frame!r}")
    if pair is None:
        raise ValueError("the pair's pose is not known yet: no robot state received")
    c, s = math.cos(pair[2]), math.sin(pair[2])
    return (pair[0] + c * x - s * y, pair[1] + s * x + c * y,
            math.remainder(pair[2] + yaw, 2 * math.pi))


def floor_goal(ray_origin: tuple[float, float, float], ray_direction: tuple[float, float, float],
               pair: Pose | None) -> Pose:
    """The goal of a click on the floor: where the click's ray meets the floor (z = 0, m), at
    the pair's heading (rad; 0 before the pair's pose is known).

    Args:
        ray_origin: the ray's origin in the world (m), from the page's camera.
        ray_direction: its direction (any length).
        pair: the pair's pose (:func:`pair_pose`).

    Raises:
        ValueError: the ray is not finite or does not go down to the floor (the click was on
            the sky).
    """
    (ox, oy, oz), (dx, dy, dz) = ray_origin, ray_direction
    if not all(math.isfinite(v) for v in (ox, oy, oz, dx, dy, dz)):
        raise ValueError("the click's ray is not finite")
    if dz >= -1e-9 or oz <= 0.0:
        raise ValueError("the click did not point at the floor")
    t = -oz / dz
    return ox + t * dx, oy + t * dy, 0.0 if pair is None else pair[2]


class GoalDraft:
    """The goal being composed and its preview; ``on_change(preview, pose)`` runs after each
    change (both None: nothing composed, the gizmo may snap back to the pair)."""

    def __init__(self, params: lp.PlannerParams,
                 on_change: Callable[[GoalPreview | None, Pose | None], None]) -> None:
        self.params = params
        self._on_change = on_change
        self._lock = threading.Lock()
        self._pose: Pose | None = None
        self._preview: GoalPreview | None = None
        self.dragging = False

    @property
    def pose(self) -> Pose | None:
        with self._lock:
            return self._pose

    @property
    def preview(self) -> GoalPreview | None:
        with self._lock:
            return self._preview

    def propose(self, goal: Pose, start: Pose | None) -> GoalPreview | None:
        """Compose ``goal`` (world pose); preview its walk from ``start`` (the pair now; None:
        unknown, no preview)."""
        preview = None if start is None else preview_goal(self.params, start,
                                                          lp.GoalCommand(*goal))
        with self._lock:
            self._pose, self._preview = goal, preview
        self._on_change(preview, goal)
        return preview

    def clear(self) -> None:
        with self._lock:
            self._pose, self._preview = None, None
        self._on_change(None, None)


def describe(preview: GoalPreview | None, goal: Pose) -> str:
    """One line for the operator: where the goal is and what the walk there takes."""
    where = f"({goal[0]:+.2f} m, {goal[1]:+.2f} m, {math.degrees(goal[2]):+.0f}°)"
    if preview is None:
        return f"goal {where}: no preview (the pair's pose is not known yet)"
    how = {lp.PlannerStatus.GOAL_REACHED: "reaches it",
           lp.PlannerStatus.BLOCKED: "**blocked** by an obstacle",
           lp.PlannerStatus.STANDING: "already there"}.get(preview.status, "**not reached** "
                                                             "within the preview")
    return (f"goal {where}: {preview.n_steps} steps, {preview.duration_s:.1f} s, {how} — "
            f"press *Start walking to goal*")
