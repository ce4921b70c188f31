"""The global planner's fast first try: follow a 2-D path of the object's centre through the
middle of the passages (:meth:`controller.global_planner_search.CostToGo.guide`) with the
pair's own fastest motions — turn in place to walk along the object's axis, walk straight —
turning only where the whole footprint can turn in place, each leg as long as it keeps the
clearance. Sharp turns in tight corners (§2) are turns in place at the corners.

It finds most paths in a few leg checks; when it cannot (no corner to turn in, a passage
that needs an arc), the hybrid A* searches instead.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

import numpy as np

from controller.obstacles import Pose, relative_pose


class Legs(Protocol):
    """What the guide needs of a planning call (``controller.global_planner._Planning``)."""

    def walk_ok(self, a: Pose, legs: list[Pose]) -> tuple[bool, float]: ...

    def connect(self, pose: Pose) -> list[Pose] | None: ...

    def estimate(self, a: Pose, legs: list[Pose]) -> float: ...


def straighten(guide: np.ndarray, turnable: np.ndarray, room: Callable[[np.ndarray], np.ndarray],
               can_turn: Callable[[np.ndarray], np.ndarray], step_m: float,
               reach_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Where the footprint cannot turn (a door, a corridor), the pair walks straight through
    along the passage: each interior run of guide points that are not ``turnable`` is replaced
    by two corners on the passage's axis through its narrowest point, one each side, the
    nearest where ``can_turn``. The axis is the direction of most room (``room``, m) on both
    sides of the narrowest point, summed out to ``reach_m``.

    Returns:
        The new guide points and their turnable flags.
    """
    pts, flags = [guide[0]], [bool(turnable[0])]
    k, n = 1, len(guide)
    while k < n:
        if turnable[k] or k == n - 1:
            pts.append(guide[k])
            flags.append(bool(turnable[k]))
            k += 1
            continue
        end = k
        while end < n - 1 and not turnable[end]:
            end += 1
        run = guide[k:end]
        mid = run[int(np.argmin(room(run)))]
        angles = np.linspace(0.0, math.pi, 48, endpoint=False)
        u = np.column_stack([np.cos(angles), np.sin(angles)])
        probe = sum(np.minimum(room(mid + r * u), room(mid - r * u))
                    for r in np.linspace(step_m, reach_m, 6))
        axis = u[int(np.argmax(probe))]
        if np.dot(guide[end] - guide[k - 1], axis) < 0:
            axis = -axis
        ts = np.arange(1, int(3.0 * reach_m / step_m) + 2) * step_m
        ends = []
        for sign in (-1.0, 1.0):
            cand = mid + sign * ts[:, None] * axis
            ok = np.flatnonzero(can_turn(cand))
            if not len(ok):
                break
            ends.append(cand[ok[0]])
        if len(ends) == 2:
            pts += ends
            flags += [True, True]
        else:
            pts += list(run)
            flags += [False] * len(run)
        k = end
    return np.array(pts), np.array(flags)


def _walk_legs(q: Pose, x: float, y: float) -> list[list[Pose]]:
    """From ``q`` to (x, y): walk at the current heading, or turn to walk along the axis
    (either way round) and walk."""
    out = [[(x, y, q[2])]]
    heading = math.atan2(y - q[1], x - q[0])
    turns = sorted((relative_pose(q, (q[0], q[1], h))[2] for h in (heading, heading + math.pi)),
                   key=abs)
    for turn in turns:
        yaw = q[2] + turn
        out.append([(q[0], q[1], yaw), (x, y, yaw)])
    return out


def guided_path(run: Legs, start: Pose, guide: np.ndarray, turnable: np.ndarray,
                max_legs: int = 40) -> list[Pose] | None:
    """Waypoints from ``start`` to the goal along ``guide`` ((k, 2) centre points, m, the goal
    last), corners only at points where ``turnable`` ((k,) bool) says a turn in place keeps
    the clearance; None when a leg cannot be found.

    Each leg goes to the farthest corner it reaches (a bisection over the corners ahead, the
    legs' validity being nearly monotone along the guide), and the goal is tried from every
    corner (``run.connect``).
    """
    q, at = start, 0
    way = [start]
    last = len(guide) - 1
    corners = np.flatnonzero(turnable)
    for _ in range(max_legs):
        tail = run.connect(q)
        if tail is not None:
            return way + tail
        ahead = corners[corners > at]
        if not len(ahead):
            return None
        found = None
        lo, hi = 0, len(ahead) - 1
        while lo <= hi:                    # the farthest corner a leg reaches
            mid = (lo + hi) // 2
            legs = _first_ok(run, q, guide[ahead[mid]])
            if legs is not None:
                found, lo = (ahead[mid], legs), mid + 1
            else:
                hi = mid - 1
        if found is None:
            return None
        at, legs = int(found[0]), found[1]
        way += legs
        q = legs[-1]
        if at == last:
            return None                    # at the goal's cell, and connect failed
    return None


def _first_ok(run: Legs, q: Pose, point: np.ndarray) -> list[Pose] | None:
    options = _walk_legs(q, float(point[0]), float(point[1]))
    for legs in sorted(options, key=lambda legs: run.estimate(q, legs)):
        if run.walk_ok(q, legs)[0]:
            return legs
    return None
