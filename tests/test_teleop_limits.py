"""The console offers the speeds the planner plans, and says when it clipped a command."""

from __future__ import annotations

import pytest
from test_estop import Rig

from controller import planner as lp
from server.console.commands import planner_speed_limits
from server.console.controls import planned_markdown
from server.pair.setup import Setup

PARAMS = Setup().planner_params()


def planned(v: tuple[float, float, float]) -> lp.LocalPlan:
    return lp.replan(lp.initial_plan(PARAMS, (0.4, 0.0, 0.0)), 0.0, lp.VelocityCommand(*v),
                     PARAMS)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_each_limit_is_planned_unclipped_and_more_is_clipped(axis):
    limit = planner_speed_limits(PARAMS)[axis]
    assert limit > 0.0
    at = [0.0, 0.0, 0.0]
    at[axis] = 0.999 * limit
    plan = planned(tuple(at))
    assert not plan.command_clipped and plan.planned_velocity[axis] == pytest.approx(at[axis])
    at[axis] = 1.5 * limit
    plan = planned(tuple(at))
    assert plan.command_clipped and plan.planned_velocity[axis] == pytest.approx(limit, rel=1e-6)


def test_the_server_publishes_what_it_plans_and_the_console_shows_the_clip():
    rig = Rig()
    vx = planner_speed_limits(PARAMS)[0]
    rig.goal(velocity=(2.0 * vx, 0.0, 0.0))
    rig.tick(30)
    d = rig.last_diag()
    assert d.command_clipped and d.planned_velocity[0] == pytest.approx(vx, rel=1e-6)
    text = planned_markdown(d)
    assert "clipped" in text and f"{vx:+.3f} m/s" in text
    rig.goal(velocity=(0.5 * vx, 0.0, 0.0))
    rig.tick(30)
    d = rig.last_diag()
    assert not d.command_clipped and d.planned_velocity[0] == pytest.approx(0.5 * vx)
    assert "clipped" not in planned_markdown(d)
