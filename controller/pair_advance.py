"""How far the pair may advance in one step (§3.2, §7): the least lateral distance of a landing
sole from its stance sole at their relative yaw, each robot's sideways budget while its feet
turn, and a wanted advance (dx, dy, dθ in the pair's frame) scaled as one until it fits. The
local planner (:mod:`controller.planner`, which re-exports these) and the global planner's walk
(:mod:`controller.global_planner_walk`) size every step with them.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from controller.footsteps import chord, convex_hull, sole_corners
from controller.obstacles import Pose
from controller.planner_types import PlannerParams

SIDES = ("left", "right")


@functools.lru_cache(maxsize=4096)
def min_separation_m(dx_m: float, dth_rad: float, side: str, clearance_m: float) -> float:
    """The least lateral distance (m, ≥ 0) of a landing ``side`` sole from its stance sole,
    at ``dx_m`` ahead and turned ``dth_rad`` in the stance foot's frame, that leaves
    ``clearance_m`` between the two soles (rectangles of docs/nao-facts.md, the stance one grown by
    the clearance): the landing sole slid along y meets the stance one while the origin lies in
    their Minkowski difference, so the answer is that polygon's extent along y at x = 0.

    Args:
        dx_m: the landing ankle's x in the stance ankle's frame (m).
        dth_rad: its yaw relative to the stance foot (rad).
        side: the landing foot, 'left' (it lands at +y) or 'right'.
        clearance_m: the gap to keep (m).
    Returns:
        |y| of the landing ankle below which the soles come closer than the clearance.
    """
    stance = sole_corners(0.0, 0.0, 0.0, "right" if side == "left" else "left")
    lo, hi = stance.min(axis=0) - clearance_m, stance.max(axis=0) + clearance_m
    grown = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    landing = sole_corners(dx_m, 0.0, dth_rad, side)
    diff = convex_hull((grown[:, None, :] - landing[None, :, :]).reshape(-1, 2))
    y_lo, y_hi = chord(diff, np.zeros((1, 2)), 1)
    if not np.isfinite(y_lo[0]):
        return 0.0                      # apart along x at any y
    return max(0.0, float(y_hi[0]) if side == "left" else -float(y_lo[0]))


def max_pair_turn_rad(p: PlannerParams) -> float:
    """The pair's turn per step in place (rad): ``max_turn_rad``, and no more than moves each
    robot, L/2 from the object's centre, sideways by its lateral budget ((L/2)·dθ each,
    :func:`lateral_budget_m`)."""
    return limit_advance((0.0, 0.0, p.max_turn_rad), p)[2]


def limit_advance(wanted: Pose, p: PlannerParams) -> Pose:
    """The pair's advance per step (dx, dy, dθ in the pair frame): ``wanted`` scaled as one
    (its direction kept) until |dx| ≤ ``max_advance_m``, |dθ| ≤ ``max_turn_rad`` and each
    robot's sideways motion |dy| + (L/2)|dθ| ≤ ``max_lateral_m`` (robot 1's is dy − (L/2)dθ,
    robot 2's −dy − (L/2)dθ, each in its own frame).

    Args:
        wanted: the advance asked for (m, m, rad).
        p: the planner's limits.
    Returns:
        The advance planned (m, m, rad).
    """
    return _limit_advance(tuple(map(float, wanted)), p)


def bound_scale(wanted: Pose, p: PlannerParams) -> tuple[float, float]:
    """The scale (≤ 1) that brings ``wanted`` (m, m, rad) within ``max_advance_m`` and
    ``max_turn_rad``, and each robot's sideways motion |dy| + (L/2)|dθ| at scale 1 (m)."""
    dx, dy, dth = wanted
    scale = 1.0
    for value, bound in ((abs(dx), p.max_advance_m), (abs(dth), p.max_turn_rad)):
        if value > bound:
            scale = min(scale, bound / value)
    return scale, abs(dy) + 0.5 * p.distance_m * abs(dth)


@functools.lru_cache(maxsize=1024)
def _limit_advance(wanted: Pose, p: PlannerParams) -> Pose:
    dx, dy, dth = wanted
    scale, lateral = bound_scale(wanted, p)

    def fits(s: float) -> bool:
        return lateral * s <= lateral_budget_m(s * abs(dth), p) + 1e-12

    if not fits(scale):       # the budget narrows as the feet turn more: bisect the scale
        lo, hi = 0.0, scale
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if fits(mid) else (lo, mid)
        scale = lo
    return (dx * scale, dy * scale, dth * scale)


def lateral_budget_m(turn_rad: float, p: PlannerParams) -> float:
    """How far (m) a robot's torso may move sideways per step while its feet turn by
    ``turn_rad`` per step: ``max_lateral_m``, and half the feet's lateral range at that relative
    yaw (each foot covers the range every other step, so the feet keep up with the torso).

    Args:
        turn_rad: the soles' relative yaw per step (rad; its size counts).
        p: the planner's limits (the feet's range, the clearance).
    Returns:
        The budget (m, ≥ 0).
    """
    turn = math.ceil(abs(turn_rad) * 1e4) / 1e4      # on a 0.1 mrad grid, rounded up: cached
    near = max(p.min_foot_separation_m,
               *(min_separation_m(0.0, s * turn, side, p.foot_clearance_m)
                 for s in (-1.0, 1.0) for side in SIDES))
    far = min(p.max_foot_separation_m, p.step_limits.y_max_m)
    return max(0.0, min(p.max_lateral_m, 0.5 * (far - near)))
