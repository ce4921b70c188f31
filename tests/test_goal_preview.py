"""A goal's preview is the walk the live planner makes, and typed goals land where meant."""

from __future__ import annotations

import math

import pytest

from controller import planner as lp
from controller.goal_preview import preview_goal
from controller.obstacles import relative_pose
from controller.planner_refs import footsteps
from server.console.goal import FRAMES, typed_goal
from server.pair.setup import Setup

PARAMS = Setup().planner_params()
START = (0.4, 0.0, 0.0)


def live_landings(goal: lp.GoalCommand, dt_s: float = 1 / 60, max_s: float = 120.0) -> tuple:
    """The landings of the planner as the server runs it: replanned every tick."""
    plan = lp.initial_plan(PARAMS, START, 0.0)
    seen: dict[int, lp.PairStep] = {}
    t = 0.0
    while t < max_s:
        plan = lp.replan(plan, t, goal, PARAMS)
        seen.update({s.index: s for s in plan.steps if s.t_start_s <= t})
        if plan.status is lp.PlannerStatus.GOAL_REACHED:
            break
        t += dt_s
    steps = tuple(seen[i] for i in sorted(seen))
    return footsteps(lp.LocalPlan(0.0, plan.start, plan.start_zmp_m, 0.0, steps, plan.status))


@pytest.mark.parametrize("goal", [(0.7, 0.0, 0.0), (0.4, 0.0, math.pi / 2),
                                  (0.4, -0.2, 0.0), (0.9, 0.4, -0.8)])
def test_the_preview_is_the_walk_the_server_plans(goal):
    preview = preview_goal(PARAMS, START, lp.GoalCommand(*goal))
    assert preview.reached
    err = relative_pose(preview.final_pose, goal)
    assert math.hypot(err[0], err[1]) <= PARAMS.goal_tolerance_m
    assert abs(err[2]) <= PARAMS.goal_tolerance_rad
    live = live_landings(lp.GoalCommand(*goal))
    assert len(preview.landings) == len(live) == 2 * preview.n_steps
    for a, b in zip(preview.landings, live):
        assert (a.robot, a.side) == (b.robot, b.side)
        assert (a.x_m, a.y_m, a.yaw_rad) == pytest.approx((b.x_m, b.y_m, b.yaw_rad), abs=1e-9)
    assert preview.duration_s == pytest.approx(live[-1].land_s + PARAMS.gait.double_support_s)


def test_a_goal_at_the_start_takes_no_step_and_bad_budgets_are_refused():
    assert preview_goal(PARAMS, START, lp.GoalCommand(*START)).n_steps == 0
    with pytest.raises(ValueError, match="max_s"):
        preview_goal(PARAMS, START, lp.GoalCommand(1.0, 0.0, 0.0), max_s=math.nan)


def test_typed_goals_world_and_relative_to_the_pair():
    assert typed_goal((1.0, 0.5, 90.0), FRAMES[0], None) == pytest.approx((1.0, 0.5, math.pi / 2))
    pair = (2.0, 1.0, math.pi / 2)                 # the pair's axis along the world's +y
    x, y, yaw = typed_goal((0.3, 0.1, 180.0), FRAMES[1], pair)
    assert (x, y) == pytest.approx((2.0 - 0.1, 1.0 + 0.3))
    assert math.cos(yaw) == pytest.approx(math.cos(-math.pi / 2), abs=1e-12)
    with pytest.raises(ValueError, match="not known"):
        typed_goal((0.3, 0.0, 0.0), FRAMES[1], None)
    with pytest.raises(ValueError, match="finite"):
        typed_goal((math.nan, 0.0, 0.0), FRAMES[0], None)
    with pytest.raises(ValueError, match="frame"):
        typed_goal((0.0, 0.0, 0.0), "robot 1", pair)
