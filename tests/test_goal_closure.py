"""Closing a goal on the measured pose (controller.goal_closure): the correction's geometry,
and the server's pair loop re-aiming at a goal its robots' odometry missed."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from controller.goal_closure import GoalClosureParams, goal_in_plan_frame, needs_correction
from controller.obstacles import compose_pose, relative_pose

poses = st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-math.pi, math.pi))


@given(goal=poses, planned=poses, drift=st.tuples(st.floats(-0.1, 0.1), st.floats(-0.1, 0.1),
                                                  st.floats(-0.3, 0.3)))
def test_planning_to_the_corrected_goal_puts_the_measured_pose_on_the_goal(goal, planned, drift):
    """With measured = D ∘ planned, a plan that reaches goal_in_plan_frame(...) is measured at
    the goal: D ∘ (D⁻¹ ∘ g) = g."""
    measured = compose_pose(drift, planned)
    aim = goal_in_plan_frame(goal, planned, measured)
    reached = compose_pose(drift, aim)
    assert reached[:2] == pytest.approx(goal[:2], abs=1e-9)
    assert math.remainder(reached[2] - goal[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_no_drift_no_correction_and_the_tolerances():
    p = GoalClosureParams()
    goal = (1.0, 0.5, 1.0)
    assert goal_in_plan_frame(goal, (0.3, 0.2, 0.1), (0.3, 0.2, 0.1)) == pytest.approx(goal)
    assert not needs_correction(goal, compose_pose(goal, (0.004, 0.0, 0.009)), p)
    assert needs_correction(goal, compose_pose(goal, (0.0, 0.006, 0.0)), p)
    assert needs_correction(goal, compose_pose(goal, (0.0, 0.0, -0.011)), p)
    assert relative_pose(goal, goal) == pytest.approx((0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="max_corrections"):
        GoalClosureParams(max_corrections=-1)
    with pytest.raises(ValueError, match="tolerance_m"):
        GoalClosureParams(tolerance_m=math.nan)
