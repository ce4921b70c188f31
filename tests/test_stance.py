"""The pair restarts where it stands (server.pair.stance): each robot's feet where its measured
legs put them around its commanded CoM, the object centre the feet stand for; the planner steps
on from those feet, and refuses malformed ones."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from controller import planner as lp
from robots.backends.mock import STAND_POSE_RAD
from robots.wire import schemas
from server.pair.setup import Setup
from server.pair.stance import com_pose, measured_feet

# LoLA order: the left leg's HipPitch, KneePitch, AnklePitch (8–11 with HipYawPitch at 7 ...)
L_HIP_PITCH, L_KNEE, L_ANKLE = 9, 10, 11


def _state(robot: int, q, com=None) -> schemas.RobotState:
    return schemas.RobotState(robot=robot, seq=1, stamp_s=time.time(), joint_pos_rad=list(q),
                              joint_stiffness=[0.8] * 25, safety="SAFE", com_pos_m=com)


def test_the_restart_pose_is_between_the_coms() -> None:
    assert com_pose((1.0, 2.0), (1.0, 2.6), 0.3) == pytest.approx((1.0, 2.3, 0.3))


def test_a_foot_left_forward_is_where_the_plan_steps_on_from() -> None:
    """Robot 1's left leg reaching forward (hip flexed, knee and ankle to keep the sole flat)
    puts its measured left ankle ahead of the right one; the plan restarted from the measured
    feet keeps them, and its first step leaves from them."""
    setup = Setup()
    params = setup.planner_params()
    pose = (0.5, -0.2, 0.0)
    coms = tuple(lp.torso_target(pose, 0.0, i, setup.pair.distance_m)[:2] for i in (0, 1))
    q1 = np.array(STAND_POSE_RAD, dtype=float)
    q1[L_HIP_PITCH] -= 0.25
    q1[L_ANKLE] += 0.25                          # the sole stays parallel to the floor
    states = (_state(1, q1), _state(2, STAND_POSE_RAD))
    feet = measured_feet(states, coms, pose[2])
    assert feet is not None
    (l1, r1), (l2, r2) = feet
    assert l1[0] - r1[0] > 0.02                  # robot 1 faces +x: its left foot is ahead
    assert abs(l2[0] - r2[0]) < 0.005            # robot 2 stands side by side
    assert l1[1] > r1[1] and l2[1] < r2[1]       # left is +y for robot 1, −y for robot 2
    plan = lp.initial_plan(params, pose, 0.0, feet)
    assert np.allclose(plan.start.feet, feet)
    plan = lp.replan(plan, 0.0, lp.VelocityCommand(0.05), params)
    assert plan.steps and np.allclose(plan.steps[0].before.feet, feet)
    assert measured_feet((states[0], None), coms, pose[2]) is None


def test_malformed_feet_are_refused() -> None:
    params = Setup().planner_params()
    good = lp.initial_plan(params, (0.0, 0.0, 0.0)).start.feet
    bad = ((good[0][0], (math.nan, 0.0, 0.0)), good[1])
    with pytest.raises(ValueError, match="finite"):
        lp.initial_plan(params, (0.0, 0.0, 0.0), 0.0, bad)
    with pytest.raises(ValueError, match="2 × 2"):
        lp.initial_plan(params, (0.0, 0.0, 0.0), 0.0, (good[0],))


def test_the_pose_the_feet_stand_for_inverts_the_plans_stand() -> None:
    """A restart's object centre comes from the feet (the CoMs may have swayed over one foot
    when the stop came): for feet side by side it is the pose that placed them."""
    setup = Setup()
    params = setup.planner_params()
    for pose in ((0.5, -0.2, 0.0), (1.0, 2.0, 2.5), (-0.3, 0.1, -1.2)):
        feet = lp.initial_plan(params, pose).start.feet
        assert lp.feet_pose(feet, pose[2]) == pytest.approx(pose, abs=1e-12)
        moved = tuple(tuple((f[0] + 0.01, f[1] - 0.02, f[2]) for f in robot) for robot in feet)
        assert lp.feet_pose(moved, pose[2]) == pytest.approx((pose[0] + 0.01, pose[1] - 0.02,
                                                               pose[2]), abs=1e-12)


def test_a_stance_left_mid_step_steps_off_with_its_trailing_feet() -> None:
    """A stop mid-step left the pair's +y feet 3 cm ahead: a walk forward steps the -y feet
    first. The +y feet first would ask robot 2 (walking backward) for a step back past its
    4 cm limit, and it would lag robot 1 by the clip (7 mm of Δ) until its next step."""
    params = Setup().planner_params()
    pi = math.pi
    feet = (((0.0052, 0.0463, 0.0), (-0.0251, -0.0538, 0.0)),
            ((0.8206, -0.0543, pi), (0.8520, 0.0461, pi)))
    for stance, first in ((feet, -1), (None, 1)):      # side by side: the default side
        plan = lp.initial_plan(params, (0.4152, -0.0009, 0.0), 0.0, stance)
        step = lp.replan(plan, 0.0, lp.VelocityCommand(0.05), params).steps[0]
        assert step.side == first
        back = lp.relative_step(step, 1)[0]             # robot 2's step, in its own frame
        assert back > params.step_limits.x_min_m + 0.005, back
