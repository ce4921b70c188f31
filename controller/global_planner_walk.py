"""How the local planner walks one segment of a global path (§3.2): from a waypoint, a goal
command to the next one moves the object's centre each step by the relative goal pose, scaled
as one to the step limits (:func:`controller.planner.limit_advance`), until it is reached.

The global planner checks, costs and reports exactly these poses (plus their interpolation
within each step), so the path it returns is the one the pair walks. :class:`StepLimit` is
``limit_advance`` with the lateral budget tabulated once on the planner's own 0.1 mrad grid
(the same numbers, ~40 times faster; tests/test_global_planner.py holds them equal).
"""

from __future__ import annotations

import bisect
import functools
import math

import numpy as np

from controller.obstacles import Pose, compose_pose, relative_pose
from controller.pair_advance import bound_scale, lateral_budget_m
from controller.planner_types import PlannerParams

MAX_SEGMENT_STEPS = 2000       # a segment longer than this many steps is refused as a whole
_GRID = 1e4                    # lateral_budget_m's turn grid (per rad)


class StepLimit:
    """The pair's advance per step for a wanted one: :func:`controller.planner.limit_advance`
    for ``planner``, its lateral budget remembered over the turn grid."""

    def __init__(self, planner: PlannerParams) -> None:
        self.p = planner
        self._budget: dict[int, float] = {}     # turn grid index q → budget at q / 1e4
        self._known: list[int] = []             # its keys, sorted

    def lateral_budget(self, turn_rad: float) -> float:
        """``lateral_budget_m(turn_rad, planner)`` (m), each grid value computed once (an
        argument just below q / 1e4 rounds up to q, as ``turn_rad`` does)."""
        return self._at(math.ceil(abs(turn_rad) * _GRID))

    def _at(self, q: int) -> float:
        b = self._budget.get(q)
        if b is None:
            b = self._budget[q] = lateral_budget_m(0.0 if q == 0 else (q - 0.5) / _GRID, self.p)
            bisect.insort(self._known, q)
        return b

    def _fits(self, q: int, need_m: float) -> bool:
        """need_m ≤ budget at grid index q (+1e-12), decided by the budgets already known
        when they tell (the budget does not grow with the turn), else computed."""
        b = self._budget.get(q)
        if b is None:
            i = bisect.bisect_left(self._known, q)
            if i < len(self._known) and need_m <= self._budget[self._known[i]] + 1e-12:
                return True                 # a larger turn's budget already suffices
            if i > 0 and not need_m <= self._budget[self._known[i - 1]] + 1e-12:
                return False                # a smaller turn's budget is already too little
            b = self._at(q)
        return need_m <= b + 1e-12

    def _bound(self, q: int, below: bool) -> float:
        """The budget at grid index q, or a known bound of it: from below the budget of the
        nearest known larger turn, from above that of the nearest known smaller one."""
        b = self._budget.get(q)
        if b is not None:
            return b
        i = bisect.bisect_left(self._known, q)
        if below and i < len(self._known):
            return self._budget[self._known[i]]
        if not below and i > 0:
            return self._budget[self._known[i - 1]]
        return self._at(q)

    def advance(self, wanted: Pose) -> Pose:
        """The advance planned (m, m, rad, pair frame) for ``wanted``."""
        dx, dy, dth = wanted
        scale, lateral = bound_scale(wanted, self.p)
        a = abs(dth)
        if not self._fits(math.ceil(scale * a * _GRID), lateral * scale):
            scale = self._fitting_scale(lateral, a, scale)
        return (dx * scale, dy * scale, dth * scale)

    def _fitting_scale(self, lateral: float, a: float, scale: float) -> float:
        """The largest s ≤ ``scale`` with lateral·s ≤ budget(s·a) (+1e-12): what the
        planner's bisection converges to. The budget does not grow with the turn, so the
        fixed point of s ↦ budget(s·a) / lateral is reached from below, then the grid cells
        between are searched."""
        def fits(s: float) -> bool:
            return self._fits(math.ceil(s * a * _GRID), lateral * s)

        def q_of(s: float) -> int:
            return math.ceil(s * a * _GRID)
        # lo fits (budget(lo·a) ≥ budget(scale·a) ≥ its lower bound); no s above
        # budget(lo·a) / lateral fits, so an upper bound of it bounds the answer
        lo = min(scale, (self._bound(q_of(scale), below=True) + 1e-12) / lateral)
        for _ in range(60):
            hi = min(scale, (self._bound(q_of(lo), below=False) + 1e-12) / lateral)
            if hi <= lo:
                return lo
            if fits(hi):
                lo = hi
                continue
            # the largest fitting s lies in (lo, hi): on each grid cell between them the budget
            # is constant; the cells with a fitting s come first (the budget does not grow),
            # so the last of them is found by bisection over the cells
            if a == 0.0:
                return lo
            g = a * _GRID
            q_lo, q_hi = math.ceil(lo * g), math.ceil(hi * g)
            while q_hi - q_lo > 1:
                mid = (q_lo + q_hi) // 2
                if not self._fits(mid, lateral * (mid - 1) / g):     # no fitting s in it
                    q_hi = mid
                else:
                    q_lo = mid
            best = lo
            for q in (q_lo, q_hi):
                s = min(hi, q / g)
                if not self._fits(q, lateral * s):
                    s = (self._at(q) + 1e-12) / lateral
                while s > best and not fits(s):
                    s = math.nextafter(s, 0.0)      # the cell's edge, rounded inside it
                best = max(best, s)
            return best
        return lo


@functools.lru_cache(maxsize=8)
def step_limit(planner: PlannerParams) -> StepLimit:
    """The :class:`StepLimit` of ``planner`` (built once)."""
    return StepLimit(planner)


def segment_steps(start: Pose, goal: Pose, planner: PlannerParams) -> np.ndarray:
    """The object-centre poses after each step of a goal command from ``start`` to ``goal``.

    Args:
        start: where the pair stands (x m, y m, yaw rad).
        goal: the goal pose.
        planner: the local planner's step limits and goal tolerance.
    Returns:
        (n + 1, 3) poses, ``start`` first and ``goal`` last (just ``start`` when it is within
        the planner's goal tolerance of ``goal``).
    Raises:
        ValueError: the segment needs more than MAX_SEGMENT_STEPS steps.
    """
    out = [tuple(map(float, start))]
    pose = out[0]
    tol_m, tol_rad = planner.goal_tolerance_m, planner.goal_tolerance_rad
    limit = step_limit(planner)
    for _ in range(MAX_SEGMENT_STEPS):
        rel = relative_pose(pose, goal)
        if math.hypot(rel[0], rel[1]) <= tol_m and abs(rel[2]) <= tol_rad:
            if len(out) > 1:
                out[-1] = tuple(map(float, goal))
            return np.array(out)
        pose = compose_pose(pose, limit.advance(rel))
        out.append(pose)
    raise ValueError(f"segment from {start} to {goal} needs more than {MAX_SEGMENT_STEPS} steps")


def step_count(poses: np.ndarray) -> int:
    """The steps a segment's poses (:func:`segment_steps`) take."""
    return len(poses) - 1


def interpolate(poses: np.ndarray, max_move_m: float, reach_m: float) -> np.ndarray:
    """Poses between consecutive ``poses`` (linear in the earlier one's frame) so that no point
    of a footprint reaching ``reach_m`` from the centre moves more than ``max_move_m`` from one
    to the next.

    Args:
        poses: (n, 3) poses (m, m, rad).
        max_move_m: the largest motion of any footprint point between two samples (m).
        reach_m: how far the footprint reaches from the object's centre (m).
    Returns:
        (k, 3) poses, the given ones included, in order.
    """
    poses = np.asarray(poses, dtype=float)
    if len(poses) < 2:
        return poses.reshape(-1, 3)
    a, b = poses[:-1], poses[1:]
    c, si = np.cos(a[:, 2]), np.sin(a[:, 2])
    ddx, ddy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    rel = np.column_stack([c * ddx + si * ddy, -si * ddx + c * ddy,
                           np.arctan2(np.sin(b[:, 2] - a[:, 2]), np.cos(b[:, 2] - a[:, 2]))])
    move = np.hypot(rel[:, 0], rel[:, 1]) + reach_m * np.abs(rel[:, 2])
    n = np.maximum(1, np.ceil(move / max_move_m).astype(int))
    seg = np.repeat(np.arange(len(n)), n)                   # which step each sample is in
    frac = (np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n) + 1) / np.repeat(n, n)
    local = frac[:, None] * rel[seg]
    out = np.column_stack([a[seg, 0] + c[seg] * local[:, 0] - si[seg] * local[:, 1],
                           a[seg, 1] + si[seg] * local[:, 0] + c[seg] * local[:, 1],
                           a[seg, 2] + local[:, 2]])
    return np.concatenate([poses[:1], out])


def path_walk(path: tuple[Pose, ...] | np.ndarray, planner: PlannerParams) -> np.ndarray:
    """The step poses of a whole path walked waypoint after waypoint: (n, 3)."""
    parts = [segment_steps(tuple(a), tuple(b), planner)
             for a, b in zip(path[:-1], path[1:])]
    if not parts:
        return np.asarray(path, dtype=float).reshape(-1, 3)
    return np.concatenate([parts[0]] + [p[1:] for p in parts[1:]])


def length_and_turn(poses: np.ndarray) -> tuple[float, float]:
    """The object centre's path length (m) and its total turn (rad, absolute) over ``poses``."""
    poses = np.asarray(poses, dtype=float)
    if len(poses) < 2:
        return 0.0, 0.0
    d = np.diff(poses, axis=0)
    turn = np.abs(np.arctan2(np.sin(d[:, 2]), np.cos(d[:, 2])))
    return float(np.hypot(d[:, 0], d[:, 1]).sum()), float(turn.sum())
