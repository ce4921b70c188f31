"""The footsteps a goal pose would take, before it is sent: the receding planner (§3.2) run
ahead from the pair standing at its pose, with no feedback (no FSM change, no slip).

The console shows this preview when the operator drops the goal gizmo or types a goal; the
walk starts only when the operator confirms it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller import planner as lp
from controller.obstacles import EMPTY_MAP, ObstacleMap, Pose
from controller.planner_refs import footsteps

MAX_PREVIEW_S = 300.0        # a goal further than this (walking time, s) is previewed in part


@dataclass(frozen=True)
class GoalPreview:
    """What a goal would do: every landing of both robots (``controller.footsteps.Footstep``,
    time from the start), the number of pair steps, the walking time (s), the object pose at
    the end (m, m, rad), and the planner's last status (``goal_reached`` when it gets there;
    ``blocked`` by an obstacle; ``walking`` when MAX_PREVIEW_S ran out first)."""

    landings: tuple
    n_steps: int
    duration_s: float
    final_pose: Pose
    status: lp.PlannerStatus

    @property
    def reached(self) -> bool:
        return self.status is lp.PlannerStatus.GOAL_REACHED


def preview_goal(params: lp.PlannerParams, start: Pose, goal: lp.GoalCommand,
                 obstacles: ObstacleMap = EMPTY_MAP, max_s: float = MAX_PREVIEW_S) -> GoalPreview:
    """Plan the walk from the pair standing with its object at ``start`` to ``goal``.

    Args:
        params: the planner's geometry and step limits.
        start: the object centre now (x m, y m, yaw rad).
        goal: the goal pose of the object centre.
        obstacles: the obstacle map the live planner checks.
        max_s: how far ahead to plan (s of walking).

    Returns:
        The :class:`GoalPreview`.
    """
    if not (math.isfinite(max_s) and 0.0 < max_s <= MAX_PREVIEW_S):
        raise ValueError(f"preview_goal max_s must be in (0, {MAX_PREVIEW_S}] s; got {max_s!r}")
    plan = lp.initial_plan(params, start, 0.0)
    done: dict[int, lp.PairStep] = {}
    t, dt = 0.0, 0.5 * params.gait.step_period_s
    while t <= max_s:
        plan = lp.replan(plan, t, goal, params, obstacles=obstacles)
        for step in plan.steps:
            if step.t_start_s <= t:          # begun: the live planner keeps it as it is
                done[step.index] = step
        if plan.status in (lp.PlannerStatus.GOAL_REACHED, lp.PlannerStatus.BLOCKED,
                           lp.PlannerStatus.STANDING):
            break
        t += dt
    steps = tuple(done[i] for i in sorted(done))
    for step in plan.steps:                  # a closing step not yet begun at the budget's end
        if step.index not in done:
            steps += (step,)
    final = steps[-1].after.pose if steps else plan.start.pose
    duration = steps[-1].land_s + params.gait.double_support_s if steps else 0.0
    walk = lp.LocalPlan(0.0, plan.start, plan.start_zmp_m, 0.0, steps, plan.status)
    return GoalPreview(footsteps(walk), len(steps), duration, final, plan.status)
