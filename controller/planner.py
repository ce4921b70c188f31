"""Local footstep planner for the pair (§3.2, §7, Fig. 6): receding pace-gait steps toward an
operator goal pose or along a velocity command, with the synchronization FSM's step changes.

The pair's pose (x, y, yaw) is the carried object's centre; its axis (yaw) points from robot 1
to robot 2. Robot i's torso target is at ``centre + (∓L/2 + o_i) u(yaw)``, robot 1 facing yaw,
robot 2 facing yaw + π, so the robots face each other across the object and a turn pivots the
pair about the object's centre. ``o_i`` is robot i's accumulated FSM offset along the axis (0
unless the FSM lengthened or shortened its steps). Each foot lands relative to its robot's
torso target. Pace gait: the feet on the pair's +y side (robot 1 left, robot 2 right) swing
together, then the −y feet. Every step moves the pair by the same advance (dx, dy, dθ): a
robot's torso moves sideways on every step, so its feet alternate between the nominal width
plus and minus that, both steps within the feet's lateral range. A turn in place about the
object's centre moves each robot sideways by (L/2)·dθ (both to their own right for dθ > 0), so
the advance is scaled as one until every robot's sideways motion |dy| + (L/2)|dθ| fits
``max_lateral_m`` (:func:`limit_advance`); a velocity command so scaled is reported as clipped
with the velocity actually planned (``LocalPlan.planned_velocity``).

Each :func:`replan` call (every control tick, time given by the caller) keeps the steps whose
double support has begun (``t_start_s <= t``) and regenerates the later ones, a few steps
ahead to cover the MPC preview; the FSM adjustment applies to the first not-yet-started
step(s) only; a standing pair asked for a realignment step (``StepAdjustment.realign_side``)
steps in place, which re-places a slipped robot's feet in its own frame. Every step is
clipped to ALMotion's per-step limits relative to the stance foot (x ∈ [−0.04, 0.08] m,
|y| ≤ 0.16 m, |θ| ≤ 0.5 rad, docs/nao-facts.md), to the feet's lateral range our NAO's
legs reach (``max_foot_separation_m``) and to a sole clearance from the stance sole
at their relative yaw (``foot_clearance_m``), and checked against the
obstacle map: a colliding adjusted step is refused (the original is kept), a colliding original
step stops the pair with a closing step; both are reported. The MPC's references (ZMP and
support bounds on the control grid) come from controller.planner_refs.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from controller.footsteps import (
    SOLE_X_M,
    sole_center,
)
from controller.frozen import frozen_from
from controller.obstacles import EMPTY_MAP, Collision, ObstacleMap, Pose, compose_pose, relative_pose
from controller.pair_advance import (
    SIDES,
    lateral_budget_m,
    limit_advance,
    max_pair_turn_rad,
    min_separation_m,
)
from controller.planner_types import (
    Command,
    GoalCommand,
    LocalPlan,
    PairConfig,
    PairStep,
    PlannerParams,
    PlannerStatus,
    Refusal,
    StopCommand,
    VelocityCommand,
    _finite,
)
from controller.sync_fsm import NO_ADJUSTMENT, StepAdjustment

__all__ = [   # the planner's values (controller.planner_types) and the planning
    "Command", "GoalCommand", "LocalPlan", "PairConfig", "PairStep", "PlannerParams",
    "PlannerStatus", "Refusal", "SIDES", "StopCommand", "VelocityCommand", "feet_pose", "initial_plan",
    "lateral_budget_m", "limit_advance", "max_pair_turn_rad", "min_separation_m", "relative_step",
    "replan", "swing_side", "torso_target"]

_ANKLE_BEHIND_CENTRE_M = 0.5 * (SOLE_X_M[0] + SOLE_X_M[1])
# a first step's landings uneven along the axis by less than this are the turning gait's (the
# feet side by side), not a stance left mid-step's
_UNEVEN_M = 1e-3


# --- geometry ---------------------------------------------------------------------------------
def torso_target(pose: Pose, offset_m: float, robot: int, distance_m: float) -> Pose:
    """Robot ``robot``'s (0/1) torso target for the object pose ``pose``."""
    along = (-0.5 if robot == 0 else 0.5) * distance_m + offset_m
    return compose_pose(pose, (along, 0.0, 0.0 if robot == 0 else math.pi))


def swing_side(robot: int, pair_side: int) -> str:
    """The robot's own foot on pair side ``pair_side`` (+1: robot 1 left, robot 2 right)."""
    return "left" if (robot == 0) == (pair_side > 0) else "right"


def _ankle(torso: Pose, side: str, width_m: float) -> Pose:
    lateral = 0.5 * width_m if side == "left" else -0.5 * width_m
    return compose_pose(torso, (-_ANKLE_BEHIND_CENTRE_M, lateral, 0.0))


def _stand_feet(pose: Pose, offsets: tuple[float, float], params: PlannerParams):
    w = params.gait.step_width_m
    return tuple(tuple(_ankle(torso_target(pose, offsets[i], i, params.distance_m), s, w)
                       for s in SIDES) for i in (0, 1))


def _midpoint_zmp(feet) -> np.ndarray:
    return np.array([0.5 * (sole_center(*feet[i][0], "left") + sole_center(*feet[i][1], "right"))
                     for i in (0, 1)])


def relative_step(step: PairStep, robot: int) -> Pose:
    """The landing foot of ``robot`` in its stance foot's frame (dx, dy, dθ): what ALMotion's
    limits bound."""
    k = SIDES.index(swing_side(robot, step.side))
    return relative_pose(step.before.feet[robot][1 - k], step.after.feet[robot][k])


def _clamp(v: float, lo: float, hi: float) -> float:
    return min(max(v, lo), hi)


def _clip_landing(stance: Pose, landing: Pose, side: str, p: PlannerParams) -> Pose:
    """``landing`` (of the ``side`` foot) clipped in its stance foot's frame: x and θ to
    ALMotion's limits, y to the feet's lateral range, no nearer than the clearance allows at
    the relative yaw (:func:`min_separation_m`)."""
    dx, dy, dth = relative_pose(stance, landing)
    lim = p.step_limits
    dx = _clamp(dx, lim.x_min_m, lim.x_max_m)
    dth = _clamp(dth, -lim.yaw_max_rad, lim.yaw_max_rad)
    y_hi = min(lim.y_max_m, p.max_foot_separation_m)
    y_lo = min(y_hi, max(p.min_foot_separation_m,
                         min_separation_m(dx, dth, side, p.foot_clearance_m)))
    dy = _clamp(dy, y_lo, y_hi) if side == "left" else _clamp(dy, -y_hi, -y_lo)
    return compose_pose(stance, (dx, dy, dth))


# --- one step ---------------------------------------------------------------------------------
@functools.lru_cache(maxsize=1024)
def _make_step(cfg: PairConfig, index: int, t0: float, side: int, advance: Pose, closing: bool,
               along_m: tuple[float, float], p: PlannerParams) -> PairStep:
    """One pair step from ``cfg`` (pure: cached, as a receding planner re-makes the same
    future steps every tick). A step from standing has the longer double support
    ``start_double_support_s``: the ZMP's first shift onto a stance sole was not previewed."""
    g = p.gait
    pose = compose_pose(cfg.pose, advance)
    ux, uy = math.cos(pose[2]), math.sin(pose[2])       # the pair's axis
    offsets = [cfg.offsets_m[0] + along_m[0], cfg.offsets_m[1] + along_m[1]]
    feet = [list(cfg.feet[0]), list(cfg.feet[1])]
    for i in (0, 1):
        name = swing_side(i, side)
        k = SIDES.index(name)
        wanted = _ankle(torso_target(pose, offsets[i], i, p.distance_m), name, g.step_width_m)
        stance = cfg.feet[i][1 - k]
        landing = _clip_landing(stance, wanted, name, p)
        # a forward clip of the FSM's step moves the robot along the axis; any other clip (a
        # stance left uneven by a stop mid-step, a turn) is a lag of this foot that the next
        # steps take up, so the pair keeps its distance
        if along_m[i]:
            clip_x = relative_pose(stance, landing)[0] - relative_pose(stance, wanted)[0]
            offsets[i] += clip_x * (ux * math.cos(stance[2]) + uy * math.sin(stance[2]))
        feet[i][k] = landing
    after = PairConfig(pose, tuple(offsets), (tuple(feet[0]), tuple(feet[1])), side, closing)
    lift = t0 + (max(g.double_support_s, p.start_double_support_s) if cfg.standing
                 else g.double_support_s)
    return PairStep(index, t0, lift, lift + g.single_support_s, side, closing, cfg, after,
                    any(along_m))


def _collision(step: PairStep, obstacles: ObstacleMap, p: PlannerParams) -> Collision | None:
    if not obstacles.polygons:          # nothing to hit (the common case, checked every tick)
        return None
    for i in (0, 1):
        name = swing_side(i, step.side)
        hit = obstacles.sole_hit(i, name, *step.after.feet[i][SIDES.index(name)])
        if hit:
            return hit
    if p.check_object:
        t1, t2 = (torso_target(step.after.pose, step.after.offsets_m[i], i, p.distance_m)
                  for i in (0, 1))
        return obstacles.object_hit(0.5 * (t1[0] + t2[0]), 0.5 * (t1[1] + t2[1]),
                                    step.after.pose[2], p.object_along_m, p.object_across_m)
    return None


def _at_goal(cfg: PairConfig, goal: GoalCommand, p: PlannerParams) -> bool:
    ex, ey, eth = relative_pose(cfg.pose, (goal.x_m, goal.y_m, goal.yaw_rad))
    return math.hypot(ex, ey) <= p.goal_tolerance_m and abs(eth) <= p.goal_tolerance_rad


def _wanted(command: Command, cfg: PairConfig, p: PlannerParams) -> Pose | None:
    """Desired (dx, dy, dθ) per step in the pair frame, before the limits; None: stop."""
    if isinstance(command, StopCommand):
        return None
    if isinstance(command, GoalCommand):
        return None if _at_goal(cfg, command, p) else \
            relative_pose(cfg.pose, (command.x_m, command.y_m, command.yaw_rad))
    t = p.gait.step_period_s
    v = (command.vx_m_s * t, command.vy_m_s * t, command.wz_rad_s * t)
    return None if v == (0.0, 0.0, 0.0) else v


def _uneven_m(step: PairStep, p: PlannerParams) -> float:
    """How far one robot's landing in ``step`` falls short of the pair's plan along its axis
    more than the other's (m): the spring elongation Δ the step asks of the pair until the
    next step takes the shortfall up (0 if the step limits clip neither landing, or both
    alike)."""
    ux, uy = math.cos(step.after.pose[2]), math.sin(step.after.pose[2])
    short = []
    for i in (0, 1):
        name = swing_side(i, step.side)
        wanted = _ankle(torso_target(step.after.pose, step.after.offsets_m[i], i, p.distance_m),
                        name, p.gait.step_width_m)
        landing = step.after.feet[i][SIDES.index(name)]
        short.append((wanted[0] - landing[0]) * ux + (wanted[1] - landing[1]) * uy)
    return abs(short[0] - short[1])


def _first_side(cfg: PairConfig, index: int, t0: float, wanted: Pose, adv: Pose,
                p: PlannerParams) -> int:
    """The pair side that steps first from standing: the side of the lateral advance, unless
    the step limits clip its landings unevenly along the axis and the other side's less (a
    stop mid-step leaves one side's feet ahead, and stepping them further ahead asks the
    robot walking backward for more than its backward limit: it lags the other, and the
    pair's Δ with it, until its next step)."""
    side = -1 if wanted[1] < 0 else 1
    uneven = _uneven_m(_make_step(cfg, index, t0, side, adv, False, (0.0, 0.0), p), p)
    if uneven > _UNEVEN_M and \
            _uneven_m(_make_step(cfg, index, t0, -side, adv, False, (0.0, 0.0), p), p) < uneven:
        return -side
    return side


# --- planning ---------------------------------------------------------------------------------
def feet_pose(feet: tuple[tuple[Pose, Pose], tuple[Pose, Pose]], yaw_rad: float) -> Pose:
    """The object centre a pair standing on ``feet`` stands for, heading ``yaw_rad``: midway
    between the two torsos over the middle of each robot's ankles (for feet side by side, the
    inverse of :func:`initial_plan`'s default feet).

    Args:
        feet: the ankles ``feet[robot][0 left | 1 right]`` (x m, y m, yaw rad).
        yaw_rad: the pair's heading (rad; robot 2 faces the other way).

    Returns:
        (x m, y m, yaw rad).
    """
    torsos = []
    for robot, (left, right) in enumerate(feet):
        middle = (0.5 * (left[0] + right[0]), 0.5 * (left[1] + right[1]),
                  yaw_rad + (0.0 if robot == 0 else math.pi))
        torsos.append(compose_pose(middle, (_ANKLE_BEHIND_CENTRE_M, 0.0, 0.0)))
    return (0.5 * (torsos[0][0] + torsos[1][0]), 0.5 * (torsos[0][1] + torsos[1][1]), float(yaw_rad))


def initial_plan(params: PlannerParams, pose: Pose, t_s: float = 0.0,
                 feet: tuple[tuple[Pose, Pose], tuple[Pose, Pose]] | None = None) -> LocalPlan:
    """The pair standing with its object at ``pose``.

    Args:
        params: the planner's parameters.
        pose: the object centre (x m, y m, yaw rad).
        t_s: the plan's time (s).
        feet: the ankles ``feet[robot][0 left | 1 right]`` (x m, y m, yaw rad) where the robots
            stand (a stop mid-step leaves a foot where it came down); default side by side.
    """
    _finite("initial_plan", x_m=pose[0], y_m=pose[1], yaw_rad=pose[2], t_s=t_s)
    if feet is None:
        feet = _stand_feet(pose, (0.0, 0.0), params)
    else:
        feet = tuple(tuple(tuple(map(float, f)) for f in robot) for robot in feet)
        if len(feet) != 2 or any(len(r) != 2 or any(len(f) != 3 or not all(map(math.isfinite, f))
                                                     for f in r) for r in feet):
            raise ValueError(f"initial_plan: feet must be 2 × 2 finite (x, y, yaw); got {feet!r}")
    cfg = PairConfig(tuple(map(float, pose)), (0.0, 0.0), feet, 0, True)
    return LocalPlan(t_s, cfg, _midpoint_zmp(feet), t_s, (), PlannerStatus.STANDING)


def replan(plan: LocalPlan, t_s: float, command: Command, params: PlannerParams,
           adjustment: StepAdjustment = NO_ADJUSTMENT,
           obstacles: ObstacleMap = EMPTY_MAP) -> LocalPlan:
    """Re-plan at time ``t_s`` (s, ≥ plan.t_s): keep started steps, regenerate the rest."""
    _finite("replan", t_s=t_s)
    if t_s < plan.t_s:
        raise ValueError(f"replan time {t_s} is before the plan's time {plan.t_s}")
    if not isinstance(command, (GoalCommand, VelocityCommand, StopCommand)):
        raise ValueError(f"unknown command {command!r}")
    t_ds = params.gait.double_support_s
    steady = _steady(plan, t_s, command, params, adjustment, obstacles)
    if steady and _same_plan(plan, t_s, params, t_ds):
        return frozen_from(LocalPlan, {
            "t_s": t_s, "start": plan.start, "start_zmp_m": plan.start_zmp_m,
            "t_ready_s": plan.t_ready_s, "steps": plan.steps, "status": plan.status,
            "refusals": (), "next_index": plan.next_index, "made_by": plan.made_by,
            "planned_velocity": plan.planned_velocity, "command_clipped": plan.command_clipped})
    kept = [s for s in plan.steps if s.t_start_s <= t_s]
    # a steady walk's planned steps are what their regeneration gives: only add to them
    future: list[PairStep] = list(plan.steps[len(kept):]) if steady else []
    start, start_zmp, t_ready = plan.start, plan.start_zmp_m, plan.t_ready_s
    while kept and kept[0].land_s + t_ds <= t_s and (kept[0].closing or len(kept) > 1):
        s = kept.pop(0)
        start = s.after
        if s.closing:
            start_zmp, t_ready = _midpoint_zmp(s.after.feet), s.land_s + t_ds
        else:
            start_zmp = np.array([sole_center(*s.before.feet[i][1 - k], SIDES[1 - k])
                                  for i in (0, 1)
                                  for k in [SIDES.index(swing_side(i, s.side))]])
    last = future or kept
    cfg = last[-1].after if last else start
    index = last[-1].index + 1 if last else plan.next_index
    if cfg.standing:
        t0 = max(t_s, kept[-1].land_s + t_ds if kept else t_ready)
    else:
        t0 = last[-1].land_s if last else t_s
    refusals: list[Refusal] = []
    blocked = False
    horizon_end = t_s + params.preview_s + t_ds
    planned, clipped = (plan.planned_velocity, plan.command_clipped) if steady else \
        ((0.0, 0.0, 0.0), False)
    while not (future and (future[-1].closing or future[-1].land_s >= horizon_end)):
        wanted = _wanted(command, cfg, params)
        realign = wanted is None and cfg.standing and adjustment.realign_side != 0 and not future
        if wanted is None and cfg.standing and not realign:
            break
        if realign:                 # the FSM's realignment step: the pair steps in place
            wanted = (0.0, 0.0, 0.0)
        closing = wanted is None
        adv = (0.0, 0.0, 0.0) if closing else limit_advance(wanted, params)
        if realign:
            side = adjustment.realign_side
        elif not cfg.standing:
            side = -cfg.side
        else:
            side = _first_side(cfg, index, t0, wanted, adv, params)
        if not closing:
            period = params.gait.step_period_s
            planned = (adv[0] / period, adv[1] / period, adv[2] / period)
            clipped = isinstance(command, VelocityCommand) and any(
                abs(a - w) > 1e-12 for a, w in zip(adv, wanted))
        step = _make_step(cfg, index, t0, side, adv, closing, (0.0, 0.0), params)
        if not closing and not adjustment.is_null and len(future) < params.adjusted_steps:
            along = tuple(-adv[0] if adjustment.stops(i) else adjustment.delta_m(i)
                          for i in (0, 1))
            changed = _make_step(cfg, index, t0, side, adv, False, along, params)
            hit = _collision(changed, obstacles, params)
            if hit:
                refusals.append(Refusal(index, f"FSM-adjusted step {index}: {hit.what} hits "
                                        f"obstacle {hit.obstacle}; original step kept", hit))
            else:
                step = changed
        hit = None if closing else _collision(step, obstacles, params)
        if hit:
            blocked = True
            refusals.append(Refusal(index, f"step {index}: {hit.what} hits obstacle "
                                    f"{hit.obstacle}; stopping the pair", hit))
            if cfg.standing:
                break
            step = _make_step(cfg, index, t0, side, (0.0, 0.0, 0.0), True, (0.0, 0.0), params)
        future.append(step)
        cfg, t0, index = step.after, step.land_s, index + 1
    steps = tuple(kept + future)
    if blocked:
        status = PlannerStatus.BLOCKED
    elif not steps or (steps[-1].closing and steps[-1].land_s + t_ds <= t_s):
        status = PlannerStatus.GOAL_REACHED if isinstance(command, GoalCommand) and \
            _at_goal(cfg, command, params) else PlannerStatus.STANDING
    elif steps[-1].closing:
        status = PlannerStatus.STOPPING
    else:
        status = PlannerStatus.WALKING
    made_steady = (status is PlannerStatus.WALKING and adjustment.is_null and not refusals
                   and not any(s.closing for s in steps))
    if status in (PlannerStatus.STANDING, PlannerStatus.GOAL_REACHED):
        planned, clipped = (0.0, 0.0, 0.0), False
    return LocalPlan(t_s, start, start_zmp, t_ready, steps, status, tuple(refusals), index,
                     (command, params, obstacles) if made_steady else None, planned, clipped)


def _steady(plan: LocalPlan, t_s: float, command: Command, params: PlannerParams,
            adjustment: StepAdjustment, obstacles: ObstacleMap) -> bool:
    """Whether ``plan`` is a steady walk (``plan.made_by``: walking, no closing step, made
    with no FSM adjustment or refusal) re-planned at ``t_s`` with the same command, parameters
    and obstacle map, again with no adjustment, and with its first step begun. Then its
    planned steps are exactly what :func:`replan` would regenerate (from a kept step's
    outcome, the same pure :func:`_make_step` calls; no step stands, so no start time moves
    with ``t_s``): they are kept as they are, and only steps past the last one are made."""
    made = plan.made_by
    return (made is not None and made[0] is command and made[1] is params
            and made[2] is obstacles and adjustment.is_null and plan.steps[0].t_start_s <= t_s)


def _same_plan(plan: LocalPlan, t_s: float, params: PlannerParams, t_ds: float) -> bool:
    """Whether a :func:`_steady` plan is its own replan at ``t_s`` (but for its time): no step
    leaves it (landed for good) and its last step still reaches past the preview; then so are
    the status and the next index. Most ticks of a walk re-plan nothing."""
    steps = plan.steps
    if steps[-1].t_start_s <= t_s:
        return False                              # all begun: a step must be added
    if len(steps) > 1 and steps[1].t_start_s <= t_s and steps[0].land_s + t_ds <= t_s:
        return False                              # the first step leaves the plan
    return steps[-1].land_s >= t_s + params.preview_s + t_ds
