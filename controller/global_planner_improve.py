"""The global planner's anytime improvement (:mod:`controller.global_planner`): a first path
made shorter in walking time while the budget lasts, every change kept only when its walk
keeps the clearance — corners cut (a turn in place folded into the walks on either side: the
pair turns while it walks, §3.2's combined steps), runs of waypoints shortcut, and waypoints no
step would reach dropped.
"""

from __future__ import annotations

import math
import time
from typing import Protocol

from controller.global_planner_walk import segment_steps
from controller.obstacles import Pose, relative_pose
from controller.planner_types import PlannerParams


class Run(Protocol):
    """What the improvement needs of a planning call (``global_planner._Planning``)."""

    turn_step: float

    @property
    def planner(self) -> PlannerParams: ...

    def segment_ok(self, a: Pose, b: Pose) -> tuple[bool, int]: ...

    def walk_ok(self, a: Pose, legs: list[Pose]) -> tuple[bool, float]: ...

    def legs(self, a: Pose, b: Pose, direct: bool = True) -> list[list[Pose]]: ...

    def estimate(self, a: Pose, legs: list[Pose]) -> float: ...


def improve(run: Run, path: list[Pose], deadline: float) -> list[Pose]:
    """Corners cut, then shortcuts, until ``deadline`` (s, perf_counter); then the waypoints no
    step reaches dropped."""
    path = cut_corners(run, path, deadline)
    path = shortcut(run, path, deadline)
    return drop_stills(run, path)


def cut_corners(run: Run, path: list[Pose], deadline: float,
                fractions: tuple[float, ...] = (1.0, 0.5, 0.25)) -> list[Pose]:
    """Fold each turn in place between two straight walks (A → B, turn at B to C, C → D)
    into one goal command B' → C' that turns while it walks: B' back along A → B, C' on along
    C → D, each by a fraction of the distance the turn's steps could walk at the step limit
    (so the turn takes no more steps than before), where that keeps the clearance and saves
    walking time."""
    p = run.planner
    k = 1
    while k < len(path) - 2 and time.perf_counter() < deadline:
        a, b, c, d = path[k - 1], path[k], path[k + 1], path[k + 2]
        r_ab, r_bc, r_cd = relative_pose(a, b), relative_pose(b, c), relative_pose(c, d)
        is_turn = math.hypot(r_bc[0], r_bc[1]) < 1e-9 and abs(r_bc[2]) > p.goal_tolerance_rad
        walks = abs(r_ab[2]) < 1e-9 and abs(r_cd[2]) < 1e-9
        if not (is_turn and walks):
            k += 1
            continue
        before = run.walk_ok(a, [b, c, d])[1]
        reach = 0.5 * abs(r_bc[2]) / run.turn_step * p.max_advance_m
        ab, cd = math.dist(a[:2], b[:2]), math.dist(c[:2], d[:2])
        best = None
        for f in fractions:
            back = min(f * reach, 0.9 * ab) / max(ab, 1e-12)
            on = min(f * reach, 0.9 * cd) / max(cd, 1e-12)
            b2 = (b[0] + back * (a[0] - b[0]), b[1] + back * (a[1] - b[1]), b[2])
            c2 = (c[0] + on * (d[0] - c[0]), c[1] + on * (d[1] - c[1]), c[2])
            ok, cost = run.walk_ok(a, [b2, c2, d])
            if ok and cost < before - 1e-9 and (best is None or cost < best[0]):
                best = (cost, b2, c2)
        if best is not None:
            path = path[:k] + [best[1], best[2]] + path[k + 2:]
        k += 1
    return path


def shortcut(run: Run, path: list[Pose], deadline: float, span: int = 4) -> list[Pose]:
    """Replace the waypoints between two of them, at most ``span`` apart, by other legs
    (``run.legs``: one goal command turning while it walks, or pure moves) where they
    keep the clearance and save walking time; sweeps along the path until one saves nothing
    or the ``deadline`` (s, perf_counter) passes."""
    costs = [run.walk_ok(a, [b])[1] for a, b in zip(path[:-1], path[1:])]
    improved = True
    while improved and time.perf_counter() < deadline:
        improved = False
        i = 0
        while i < len(path) - 2 and time.perf_counter() < deadline:
            for j in range(min(len(path) - 1, i + span), i + 1, -1):
                before = sum(costs[i:j])
                options = sorted(run.legs(path[i], path[j]),
                                 key=lambda legs: run.estimate(path[i], legs))
                for legs in options:
                    if run.estimate(path[i], legs) >= before:
                        break                   # the rest are estimated no better
                    ok, cost = run.walk_ok(path[i], legs)
                    if ok and cost < before - 1e-9:
                        leg_costs = [run.walk_ok(u, [v])[1]
                                     for u, v in zip([path[i]] + legs[:-1], legs)]
                        path = path[:i + 1] + legs + path[j + 1:]
                        costs = costs[:i] + leg_costs + costs[j:]
                        improved = True
                        break
                else:
                    continue
                break
            i += 1
    return path


def merge_runs(path: list[Pose]) -> list[Pose]:
    """Drop waypoints between moves in one straight line or one turn in place (the walk of
    the merged goal command is the same)."""
    out = [path[0]]
    for k in range(1, len(path) - 1):
        a, b, c = out[-1], path[k], path[k + 1]
        r1, r2 = relative_pose(a, b), relative_pose(b, c)
        straight = abs(r1[2]) < 1e-9 and abs(r2[2]) < 1e-9 and \
            abs(r1[0] * r2[1] - r1[1] * r2[0]) < 1e-9 and r1[0] * r2[0] + r1[1] * r2[1] > 0
        turn = math.hypot(r1[0], r1[1]) < 1e-9 and math.hypot(r2[0], r2[1]) < 1e-9 and \
            r1[2] * r2[2] > 0 and abs(r1[2] + r2[2]) < math.pi
        if not (straight or turn):
            out.append(b)
    out.append(path[-1])
    return out


def drop_stills(run: Run, path: list[Pose]) -> list[Pose]:
    """Drop a waypoint the local planner would take no step to reach (within its goal
    tolerance of the one before: a follower waiting for a step that lands on it would wait),
    where the walk that then joins its neighbours keeps the clearance."""
    k = 1
    while k < len(path) and len(path) > 2:
        if len(segment_steps(path[k - 1], path[k], run.planner)) > 1:
            k += 1
            continue
        drop = k if k < len(path) - 1 else k - 1      # the start and the goal stay
        if drop == 0 or not run.segment_ok(path[drop - 1], path[drop + 1])[0]:
            k += 1
            continue
        path = path[:drop] + path[drop + 1:]
    return path
