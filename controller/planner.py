"""Local footstep planner for the pair (§3.2, §7, Fig. 6): receding pace-gait steps toward an
operator goal pose or along a velocity command, with the synchronization FSM's step changes.

The pair's pose (x, y, yaw) is the carried object's centre; its axis (yaw) points from robot 1
to robot 2. Robot i's torso target is at ``centre + (∓L/2 + o_i) u(yaw)``, robot 1 facing yaw,
robot 2 facing yaw + π, so the robots face each other across the object and a turn pivots the
pair about the object's centre. ``o_i`` is robot i's accumulated FSM offset along the axis (0
unless the FSM lengthened or shortened its steps). Each foot lands relative to its robot's
torso target. Pace gait: the feet on the pair's +y side (robot 1 left, robot 2 right) swing
together, then the −y feet. Lateral motion happens on the steps whose swinging side faces the
motion (the other step brings the trailing foot back to nominal width).

Each :func:`replan` call (every control tick, time given by the caller) keeps the steps whose
double support has begun (``t_start_s <= t``) and regenerates the later ones, a few steps
ahead to cover the MPC preview; the FSM adjustment applies to the first not-yet-started
step(s) only. Every step is clipped to ALMotion's per-step limits relative to the stance foot
(x ∈ [−0.04, 0.08] m, |y| ≤ 0.16 m, |θ| ≤ 0.5 rad, nao-facts.md) and checked against the
obstacle map: a colliding adjusted step is refused (the original is kept), a colliding original
step stops the pair with a closing step; both are reported. The MPC's references (ZMP and
support bounds on the control grid) come from controller.planner_refs.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from controller.footsteps import SOLE_X_M, GaitParams, StepLimits, sole_center
from controller.obstacles import EMPTY_MAP, Collision, ObstacleMap, Pose, compose_pose, relative_pose
from controller.params import check_range
from controller.sync_fsm import NO_ADJUSTMENT, StepAdjustment

SIDES = ("left", "right")
_ANKLE_BEHIND_CENTRE_M = 0.5 * (SOLE_X_M[0] + SOLE_X_M[1])


def _finite(owner: str, **values: float) -> None:
    for name, v in values.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{owner}.{name} must be a finite number; got {v!r}")


@dataclass(frozen=True)
class GoalCommand:
    """Operator goal: the pose of the object's centre in the world (m, rad)."""

    x_m: float
    y_m: float
    yaw_rad: float

    def __post_init__(self) -> None:
        _finite("GoalCommand", x_m=self.x_m, y_m=self.y_m, yaw_rad=self.yaw_rad)


@dataclass(frozen=True)
class VelocityCommand:
    """Pair velocity in the pair frame (x along robot 1 → robot 2), m/s and rad/s."""

    vx_m_s: float
    vy_m_s: float = 0.0
    wz_rad_s: float = 0.0

    def __post_init__(self) -> None:
        _finite("VelocityCommand", vx_m_s=self.vx_m_s, vy_m_s=self.vy_m_s,
                wz_rad_s=self.wz_rad_s)


@dataclass(frozen=True)
class StopCommand:
    """Finish with a closing step and stand."""


Command = GoalCommand | VelocityCommand | StopCommand


@dataclass(frozen=True)
class PlannerParams:
    """Planner geometry and limits. ``max_advance_m`` (pair advance per step) defaults below
    ALMotion's 4 cm backward limit so robot 2, walking backward, has room for the FSM's
    bigger steps; ``adjusted_steps`` is how many upcoming steps an FSM adjustment changes."""

    gait: GaitParams = field(default_factory=GaitParams)
    distance_m: float = 0.20
    preview_s: float = 1.2
    max_advance_m: float = 0.03
    max_lateral_m: float = 0.04
    max_turn_rad: float = 0.15
    goal_tolerance_m: float = 0.002
    goal_tolerance_rad: float = 0.01
    adjusted_steps: int = 1
    step_limits: StepLimits = field(default_factory=StepLimits)
    min_foot_separation_m: float = 0.08
    object_along_m: float = 0.10
    object_across_m: float = 0.60
    check_object: bool = True

    def __post_init__(self) -> None:
        o = "PlannerParams"
        if not isinstance(self.gait, GaitParams):
            raise ValueError(f"{o}.gait must be a GaitParams")
        if not isinstance(self.step_limits, StepLimits):
            raise ValueError(f"{o}.step_limits must be a StepLimits")
        lim = self.step_limits
        for name, lo, hi in (
                ("distance_m", 1e-3, 10.0), ("preview_s", 0.0, 10.0),
                ("max_advance_m", 0.0, min(-lim.x_min_m, lim.x_max_m)),
                ("min_foot_separation_m", 0.0, self.gait.step_width_m),
                ("max_lateral_m", 0.0, lim.y_max_m - self.gait.step_width_m),
                ("max_turn_rad", 0.0, lim.yaw_max_rad),
                ("goal_tolerance_m", 1e-6, 1.0), ("goal_tolerance_rad", 1e-6, 1.0),
                ("object_along_m", 0.0, 10.0), ("object_across_m", 0.0, 10.0)):
            check_range(o, name, getattr(self, name), lo, hi)
        if isinstance(self.adjusted_steps, bool) or not isinstance(self.adjusted_steps, int) \
                or not 0 <= self.adjusted_steps <= 20:
            raise ValueError(f"{o}.adjusted_steps must be an integer in [0, 20]; "
                             f"got {self.adjusted_steps!r}")


class PlannerStatus(Enum):
    """What the pair is doing after a replan."""

    STANDING = "standing"
    WALKING = "walking"
    STOPPING = "stopping"          # the last planned step is the closing step
    GOAL_REACHED = "goal_reached"
    BLOCKED = "blocked"            # the commanded step collides; the pair stops


@dataclass(frozen=True)
class PairConfig:
    """The pair after a step: object pose, FSM offsets (m along the axis), ankle poses
    ``feet[robot][0 left | 1 right]``, the pair side that swung last (+1/−1, 0 none)."""

    pose: Pose
    offsets_m: tuple[float, float]
    feet: tuple[tuple[Pose, Pose], tuple[Pose, Pose]]
    side: int
    standing: bool


@dataclass(frozen=True)
class PairStep:
    """One synchronous step of both robots: double support [t_start, lift], swing
    [lift, land]; ``side`` +1 swings the pair's +y feet (robot 1 left, robot 2 right)."""

    index: int
    t_start_s: float
    lift_s: float
    land_s: float
    side: int
    closing: bool
    before: PairConfig
    after: PairConfig
    adjusted: bool = False


@dataclass(frozen=True)
class Refusal:
    """A step the planner would not take, and why."""

    step_index: int
    reason: str
    collision: Collision


@dataclass(frozen=True)
class LocalPlan:
    """Planner state at ``t_s``: the configuration before ``steps[0]`` (``start``, whose ZMP
    targets are ``start_zmp_m``; a standing start may walk from ``t_ready_s``), the kept and
    regenerated steps, status and refusals of the last replan."""

    t_s: float
    start: PairConfig
    start_zmp_m: np.ndarray        # (2 robots, 2 axes)
    t_ready_s: float
    steps: tuple[PairStep, ...]
    status: PlannerStatus
    refusals: tuple[Refusal, ...] = ()
    next_index: int = 0
    # (command, params, obstacles) of the replan that made a steady walk (see _same_plan)
    made_by: tuple | None = field(default=None, repr=False, compare=False)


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
    dx, dy, dth = relative_pose(stance, landing)
    lim = p.step_limits
    y_lo, y_hi = (p.min_foot_separation_m, lim.y_max_m)
    dy = _clamp(dy, y_lo, y_hi) if side == "left" else _clamp(dy, -y_hi, -y_lo)
    return compose_pose(stance, (_clamp(dx, lim.x_min_m, lim.x_max_m), dy,
                                 _clamp(dth, -lim.yaw_max_rad, lim.yaw_max_rad)))


# --- one step ---------------------------------------------------------------------------------
@functools.lru_cache(maxsize=1024)
def _make_step(cfg: PairConfig, index: int, t0: float, side: int, advance: Pose, closing: bool,
               along_m: tuple[float, float], p: PlannerParams) -> PairStep:
    """One pair step from ``cfg`` (pure: cached, as a receding planner re-makes the same
    future steps every tick)."""
    g = p.gait
    pose = compose_pose(cfg.pose, advance)
    ux, uy = math.cos(pose[2]), math.sin(pose[2])       # the pair's axis
    offsets = [cfg.offsets_m[0] + along_m[0], cfg.offsets_m[1] + along_m[1]]
    feet = [list(cfg.feet[0]), list(cfg.feet[1])]
    for i in (0, 1):
        name = swing_side(i, side)
        k = SIDES.index(name)
        wanted = _ankle(torso_target(pose, offsets[i], i, p.distance_m), name, g.step_width_m)
        landing = _clip_landing(cfg.feet[i][1 - k], wanted, name, p)
        offsets[i] += ux * (landing[0] - wanted[0]) + uy * (landing[1] - wanted[1])
        feet[i][k] = landing
    after = PairConfig(pose, tuple(offsets), (tuple(feet[0]), tuple(feet[1])), side, closing)
    lift = t0 + g.double_support_s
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
    """Desired (dx, dy, dθ) per step in the pair frame before the side rule; None: stop."""
    if isinstance(command, StopCommand):
        return None
    if isinstance(command, GoalCommand):
        return None if _at_goal(cfg, command, p) else \
            relative_pose(cfg.pose, (command.x_m, command.y_m, command.yaw_rad))
    t = p.gait.step_period_s
    v = (command.vx_m_s * t, 2.0 * command.vy_m_s * t, command.wz_rad_s * t)
    return None if v == (0.0, 0.0, 0.0) else v


def max_pair_turn_rad(p: PlannerParams) -> float:
    """The pair's turn per step (rad): ``max_turn_rad``, and no more than moves each robot,
    L/2 from the object's centre, sideways by half the lateral step budget (a turn of dθ moves
    them (L/2)·dθ each way, beyond what one step's clip keeps in formation)."""
    return min(p.max_turn_rad, p.max_lateral_m / p.distance_m)


def _advance(wanted: Pose, side: int, p: PlannerParams) -> Pose:
    """Per-step advance clipped to the planner's limits; lateral only toward ``side``."""
    dy = _clamp(wanted[1], -p.max_lateral_m, p.max_lateral_m) if wanted[1] * side > 0 else 0.0
    turn = max_pair_turn_rad(p)
    return (_clamp(wanted[0], -p.max_advance_m, p.max_advance_m), dy,
            _clamp(wanted[2], -turn, turn))


# --- planning ---------------------------------------------------------------------------------
def initial_plan(params: PlannerParams, pose: Pose, t_s: float = 0.0) -> LocalPlan:
    """The pair standing with its object at ``pose`` (feet side by side)."""
    _finite("initial_plan", x_m=pose[0], y_m=pose[1], yaw_rad=pose[2], t_s=t_s)
    feet = _stand_feet(pose, (0.0, 0.0), params)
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
        return LocalPlan(t_s, plan.start, plan.start_zmp_m, plan.t_ready_s, plan.steps,
                         plan.status, (), plan.next_index, plan.made_by)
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
    while not (future and (future[-1].closing or future[-1].land_s >= horizon_end)):
        wanted = _wanted(command, cfg, params)
        if wanted is None and cfg.standing:
            break
        side = -cfg.side if not cfg.standing else (-1 if wanted[1] < 0 else 1)
        closing = wanted is None
        adv = (0.0, 0.0, 0.0) if closing else _advance(wanted, side, params)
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
    return LocalPlan(t_s, start, start_zmp, t_ready, steps, status, tuple(refusals), index,
                     (command, params, obstacles) if made_steady else None)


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
