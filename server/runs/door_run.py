"""``tandem scenario door``: the table carried through the demo room's door and around its
bench to a goal on the far side (issue 21), through the server's own pair loop
(:func:`server.runs.pair_loop.drive_pair`) over a plant, the path planned by the global planner
and followed waypoint by waypoint as the live server does (:class:`~server.pair.path_following.
PathFollower`; the local planner's obstacle check on, the world's map).

The room is placed so that the pair's start in it (:data:`START_IN_ROOM`) is where the
simulated pair stands (``Setup.start_pose``). Each tick the true footprint — both robots'
bodies at their true torso poses and the table at its true pose, from the plant — is measured
against the obstacles and the walls: ``min_true_clearance_m`` is the least of it over the run.
The physics has the obstacles as static geoms (``robots.physics.world_bodies``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

import numpy as np
import shapely

from controller.footprint import FootprintParams, penetration_m, wall_clearance
from controller.obstacles import Pose, rectangle, relative_pose, wrap_angle
from controller.world import World
from server.app.world_file import DEMO_ROOM, load_world
from server.live.world_link import placed
from server.pair.controller import PairController
from server.pair.path_following import PathFollower, follow_params
from server.pair.setup import Setup
from server.runs.pair_loop import drive_pair, scenario_setup
from server.runs.plants import Plant, Truth, make_plant
from server.runs.run_trace import RunTrace, ends_on_fall, object_pose, run_metrics

START_IN_ROOM = (1.5, 2.5)            # the object's centre at the start, room frame (m)
GOAL_IN_ROOM = (7.0, 2.5, 0.0)        # beyond the door and the bench (m, m, rad)
STAND_S = 1.0
SETTLE_S = 1.0
BUDGET_SLACK = 1.5                    # the run may take this times the plan's walking time …
BUDGET_MIN_S = 30.0                   # … and at least this long after the start
TARGETS = {"centre_err_m": 0.02, "yaw_err_rad": 0.05, "min_true_clearance_m": 0.03}


def true_footprint(truth: Truth, fp: FootprintParams) -> tuple[np.ndarray, ...]:
    """The pair's true footprint now: each robot's body (``fp``'s depth × width) at its true
    torso pose, the table at its true pose ((4, 2) world points each, m)."""
    torsos = truth.torsos_in_world
    polys = [rectangle(float(t[0, 3]), float(t[1, 3]), math.atan2(t[1, 0], t[0, 0]),
                       fp.body_depth_m, fp.body_width_m) for t in torsos]
    x, y, yaw = object_pose(truth)
    polys.append(rectangle(x, y, yaw, fp.object_along_m, fp.object_across_m))
    return tuple(polys)


def clearance_m(world: World, polys: tuple[np.ndarray, ...]) -> float:
    """The least distance (m) of ``polys`` to an obstacle or a wall; negative inside one."""
    best = wall_clearance(world, np.concatenate(polys))
    shape = shapely.union_all(shapely.polygons(np.stack(polys)))
    for ob in world.obstacles:
        g = ob.geometry
        best = min(best, -penetration_m(shape, g) if g.intersects(shape)
                   else float(shapely.distance(shape, g)))
    return float(best)


def make_door_plant(plant: str, setup: Setup, world: World) -> Plant:
    """The plant (:func:`make_plant`), the physics with the world's obstacles as static geoms."""
    if plant != "mujoco":
        return make_plant(plant, setup)
    from robots.physics.model import PhysicsParams
    obstacles = tuple(tuple(map(tuple, poly.tolist())) for poly in world.obstacle_map().polygons)
    return make_plant(plant, setup, params=PhysicsParams(pair=setup.pair, obstacles=obstacles))


def run_door(plant: str = "sim", world_path: str | Path = DEMO_ROOM,
             goal_in_room: Pose = GOAL_IN_ROOM, start_in_room: tuple[float, float] = START_IN_ROOM,
             progress: Callable[[int, int], None] | None = None) -> dict:
    """Carry the table from ``start_in_room`` to ``goal_in_room`` through ``plant``.

    Args:
        plant: ``sim`` or ``mujoco``.
        world_path: the room (a world file).
        goal_in_room: the goal (object centre, room frame: m, m, rad).
        start_in_room: where the pair starts in the room (m, m).
        progress: ``progress(done, total)`` ticks.
    Returns:
        ``reached``, ``centre_err_m``, ``yaw_err_rad``, ``fell``, ``min_true_clearance_m``,
        ``duration_s``, the path's figures (``path_found``, ``path_length_m``,
        ``path_turn_rad``, ``plan_time_s``, ``path_min_clearance_m``, ``waypoints``,
        ``replans``), the goal suite's safety figures and the ``trace``.
    """
    if plant not in ("sim", "mujoco"):
        raise ValueError(f"door: --plant must be sim or mujoco; got {plant!r}")
    setup = scenario_setup(plant)
    start = tuple(setup.start_pose)
    world = placed(load_world(world_path), start_in_room, start[:2])
    dx, dy = start[0] - start_in_room[0], start[1] - start_in_room[1]
    goal = (goal_in_room[0] + dx, goal_in_room[1] + dy, wrap_angle(goal_in_room[2]))
    p = make_door_plant(plant, setup, world)
    ctrl = PairController(setup)
    follower = PathFollower(world, ctrl.pparams, follow_params(setup))
    ctrl.obstacles = follower.obstacles
    fp = follower.params.footprint
    follower.set_goal(goal, start)
    follower.wait_idle()
    plan = follower.planned()           # the first plan sizes the run's time budget
    walk_s = getattr(plan, "walk_time_s", math.nan)
    budget = max(BUDGET_MIN_S, BUDGET_SLACK * walk_s) if math.isfinite(walk_s) else BUDGET_MIN_S
    period = p.period_s
    k_total = int(math.ceil((STAND_S + budget + SETTLE_S) / period))
    trace = RunTrace()
    state = {"t": 0.0, "reached_s": None, "clear": math.inf, "clear_at": None}
    stop_on_fall = ends_on_fall(p)

    def schedule(t_s: float, c: PairController):
        state["t"] = t_s
        if t_s < STAND_S:
            return None
        follower.wait_idle()        # in-process: a replan is there at once (live: ~0.1 s)
        follower.steer(c, p.states(), t_s)            # as the live loop does
        return None

    def observe(pl: Plant, truth: Truth) -> bool:
        t_s = state["t"] + period
        trace.record(truth, ctrl, t_s)
        cl = clearance_m(world, true_footprint(truth, fp))
        if cl < state["clear"]:
            state["clear"], state["clear_at"] = cl, t_s
        if stop_on_fall and trace.fell:
            return True
        if state["reached_s"] is None and follower.state == "reached" and ctrl.goal_reached:
            state["reached_s"] = t_s
        if state["reached_s"] is not None:
            return t_s >= state["reached_s"] + SETTLE_S
        return follower.state == "no_path" or t_s >= STAND_S + budget

    run = drive_pair(p, ctrl, k_total, schedule, observe, progress)
    follower.close()
    truth = p.truth()
    pose = object_pose(truth)
    centre_err = math.hypot(pose[0] - goal[0], pose[1] - goal[1])
    yaw_err = abs(relative_pose(goal, pose)[2])
    m = run_metrics(p, run, trace)
    reached = state["reached_s"] is not None and centre_err <= TARGETS["centre_err_m"] \
        and yaw_err <= TARGETS["yaw_err_rad"]
    out = {
        "scenario": "door", "plant": plant, "reached": reached,
        "centre_err_m": centre_err, "yaw_err_rad": yaw_err,
        "fell": m["fell"], "min_true_clearance_m": state["clear"],
        "min_true_clearance_at_s": state["clear_at"],
        "duration_s": float(run.t_s[-1]) if len(run.t_s) else 0.0,
        "time_s": None if state["reached_s"] is None else state["reached_s"] - STAND_S,
        "path_found": bool(getattr(plan, "found", False)),
        "path_length_m": getattr(plan, "length_m", None),
        "path_turn_rad": getattr(plan, "turn_rad", None),
        "plan_time_s": getattr(plan, "plan_time_s", None),
        "path_walk_time_s": walk_s if math.isfinite(walk_s) else None,
        "path_min_clearance_m": getattr(plan, "min_clearance_m", None),
        "path_reason": getattr(plan, "reason", ""),
        "waypoints": len(getattr(plan, "path", ())), "replans": follower.replans,
        "follower_state": follower.state, "follower_reason": follower.reason,
        "planner_status": ctrl.plan.status.value,
        "refusals": [r.reason for r in ctrl.plan.refusals],
        **{k: m[k] for k in ("max_abs_rel_disp_true_m", "min_zmp_margin_m",
                             "zmp_inside_support_ratio", "ik_failures", "arm_limit_ticks")},
        "ended_by": run.ended_by, "error": run.error, "sim_wall_s": run.wall_s,
        "goal_pose": list(goal), "final_pose": list(pose),
        "world_offset_m": [dx, dy],
        "path": [list(q) for q in getattr(plan, "path", ())],
        "trace": trace.as_dict(),
    }
    out["targets_met"] = bool(reached and not out["fell"]
                              and out["min_true_clearance_m"] >= TARGETS["min_true_clearance_m"])
    return out
