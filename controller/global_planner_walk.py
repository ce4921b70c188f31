"""How the local planner walks one segment of a global path (§3.2): from a waypoint, a goal
command to the next one moves the object's centre each step by the relative goal pose, scaled
as one to the step limits (:func:`controller.planner.limit_advance`), until it is reached.

The global planner checks, costs and reports exactly these poses (plus their interpolation
within each step), so the path it returns is the one the pair walks.
"""

from __future__ import annotations

import math

import numpy as np

from controller.obstacles import Pose, compose_pose, relative_pose
from controller.planner import limit_advance
from controller.planner_types import PlannerParams

MAX_SEGMENT_STEPS = 2000       # a segment longer than this many steps is refused as a whole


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
    for _ in range(MAX_SEGMENT_STEPS):
        rel = relative_pose(pose, goal)
        if math.hypot(rel[0], rel[1]) <= tol_m and abs(rel[2]) <= tol_rad:
            if len(out) > 1:
                out[-1] = tuple(map(float, goal))
            return np.array(out)
        pose = compose_pose(pose, limit_advance(rel, planner))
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
    out = [poses[:1]]
    for a, b in zip(poses[:-1], poses[1:]):
        dx, dy, dth = relative_pose(tuple(a), tuple(b))
        move = math.hypot(dx, dy) + reach_m * abs(dth)
        n = max(1, math.ceil(move / max_move_m))
        s = np.arange(1, n + 1)[:, None] / n
        local = s * np.array([dx, dy, dth])
        c, si = math.cos(a[2]), math.sin(a[2])
        out.append(np.column_stack([a[0] + c * local[:, 0] - si * local[:, 1],
                                    a[1] + si * local[:, 0] + c * local[:, 1],
                                    a[2] + local[:, 2]]))
    return np.concatenate(out)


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
