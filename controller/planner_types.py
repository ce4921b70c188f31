"""The local planner's values (§3.2, §7): the operator's commands, the planner's parameters,
and what a plan is made of — the pair's configuration after a step, a step, a refusal, the plan
and its status. Frozen dataclasses; the planning itself is :mod:`controller.planner`, which
also re-exports all of these."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from controller.footsteps import GaitParams, StepLimits
from controller.obstacles import Collision, Pose
from controller.params import check_range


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
    """Planner geometry and limits (m, rad, s).

    ``max_advance_m`` (pair advance per step) is ALMotion's 4 cm backward limit: the robot
    walking backward takes that step (the FSM's bigger steps are clipped to it too).
    ``max_lateral_m`` bounds each robot's sideways torso motion per step, its own |dy| plus
    (L/2)|dθ| of the pair's turn: at most half the feet's lateral range (each foot moves that
    range every other step; the leading foot's clip leaves a constant few millimetres' lag),
    from ``min_foot_separation_m``
    (soles side by side, 4 mm apart) to ``max_foot_separation_m`` (what the whole-body IK
    reaches with the swinging leg level and the CoM over the stance sole; ALMotion's own walk
    allows 0.16 m, our legs at the CoM height 0.26 m reach less). ``foot_clearance_m``: the
    least gap between a landing sole and the stance sole at their relative yaw.
    ``start_double_support_s``: the double support of a step from standing, long enough for the
    ZMP's first shift onto a stance sole, which no preview saw coming. ``adjusted_steps`` is
    how many upcoming steps an FSM adjustment changes."""

    gait: GaitParams = field(default_factory=GaitParams)
    distance_m: float = 0.20
    preview_s: float = 1.2
    max_advance_m: float = 0.04
    max_lateral_m: float = 0.015
    max_turn_rad: float = 0.15
    goal_tolerance_m: float = 0.002
    goal_tolerance_rad: float = 0.01
    start_double_support_s: float = 0.6
    adjusted_steps: int = 1
    step_limits: StepLimits = field(default_factory=StepLimits)
    min_foot_separation_m: float = 0.08
    max_foot_separation_m: float = 0.11
    foot_clearance_m: float = 0.004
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
                ("max_foot_separation_m", self.gait.step_width_m, lim.y_max_m),
                ("foot_clearance_m", 0.0, 0.05),
                ("max_lateral_m", 0.0,
                 0.5 * (self.max_foot_separation_m - self.min_foot_separation_m)),
                ("max_turn_rad", 0.0, lim.yaw_max_rad),
                ("goal_tolerance_m", 1e-6, 1.0), ("goal_tolerance_rad", 1e-6, 1.0),
                ("start_double_support_s", 0.0, 5.0),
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

    @functools.cached_property
    def sole_yaws_rad(self) -> np.ndarray:
        """(2 robots, 2 sides) the soles' yaws (rad; read-only)."""
        yaws = np.array([[float(self.feet[r][k][2]) for k in (0, 1)] for r in (0, 1)])
        yaws.flags.writeable = False
        return yaws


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

    @functools.cached_property
    def sole_turn_rad(self) -> tuple[np.ndarray, np.ndarray]:
        """(2 robots, 2 sides, 1) each sole's yaw before the step and its turn by the landing,
        the shorter way (rad; read-only)."""
        y0, y1 = self.before.sole_yaws_rad, self.after.sole_yaws_rad
        y1 = y0 + np.remainder(y1 - y0 + np.pi, 2.0 * np.pi) - np.pi
        out = y0[..., None], (y1 - y0)[..., None]
        for a in out:
            a.flags.writeable = False
        return out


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
    regenerated steps, status and refusals of the last replan; ``planned_velocity`` (m/s, m/s,
    rad/s in the pair frame): the advance of the newest planned step over the step period, what
    the pair walks at; ``command_clipped``: a velocity command was more than the limits allow
    (:func:`limit_advance`), so ``planned_velocity`` is less than it."""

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
    # the pair velocity its newest step makes (vx m/s, vy m/s, wz rad/s, pair frame), and
    # whether the limits cut a velocity command down to it
    planned_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    command_clipped: bool = False
