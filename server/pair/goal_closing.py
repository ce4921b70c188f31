"""A goal closed on the measured pose (``controller.goal_closure``): once the plan stands at
the operator's goal and the last steps' sway has died out, the object's measured pose says
where the pair really is; a miss is re-aimed from there, a few times at most.

:class:`GoalCloser` keeps the one goal's state for :class:`~server.pair.controller.
PairController`, which asks it each tick for the command to plan with.
"""

from __future__ import annotations

import math

import numpy as np

from controller import planner as lp
from controller.goal_closure import GoalClosureParams, goal_in_plan_frame, needs_correction
from controller.obstacles import Pose, compose_pose, relative_pose
from robots.sim_estimation import RelativePoseEstimator
from robots.wire import schemas


def measured_object_pose(states: tuple[schemas.RobotState | None, ...],
                         estimator: RelativePoseEstimator) -> Pose | None:
    """The object's pose in the world (m, m, rad): its centre where each robot sees it (its
    torso's reported pose composed with the object in its torso from its arm encoders, eq. 21),
    averaged over both; its heading the axis from robot 1's torso to robot 2's (the arms'
    estimate of the object's yaw carries their compliance); None without both torso poses."""
    if any(st is None or st.torso_xyz_m is None or st.torso_rpy_rad is None for st in states):
        return None
    centres = []
    for i, st in enumerate(states):
        t_ob, _ = estimator.object_in_torso(i, np.asarray(st.joint_pos_rad))
        torso = (st.torso_xyz_m[0], st.torso_xyz_m[1], st.torso_rpy_rad[2])
        centres.append(compose_pose(torso, (float(t_ob[0, 3]), float(t_ob[1, 3]), 0.0))[:2])
    (x1, y1), (x2, y2) = centres
    (t1x, t1y, _), (t2x, t2y, _) = (st.torso_xyz_m for st in states)
    return 0.5 * (x1 + x2), 0.5 * (y1 + y2), math.atan2(t2y - t1y, t2x - t1x)


class GoalCloser:
    """The closing of the current operator goal (None: a velocity command or a stop).

    ``closed`` once the goal needs nothing more; ``missed_by`` then holds the measured error
    (m, rad) if the last correction still left the pair outside the tolerances, else None.
    """

    def __init__(self, goal: lp.GoalCommand | None, params: GoalClosureParams) -> None:
        self.goal = goal
        self.params = params
        self.corrections = 0
        self.closed = goal is None
        self.missed_by: tuple[float, float] | None = None
        self._reached_at: float | None = None      # when the plan last stood at the goal (s)

    def command(self, plan: lp.LocalPlan, states, t_s: float,
                estimator: RelativePoseEstimator) -> lp.GoalCommand | None:
        """A re-aimed goal to plan with now, or None to keep the current command.

        Args:
            plan: the plan of the last tick.
            states: both robots' latest states.
            t_s: now (s, the controller's clock).
            estimator: eq. 21's object-in-torso estimator.
        """
        if self.closed or plan.status is not lp.PlannerStatus.GOAL_REACHED:
            self._reached_at = None
            return None
        if self._reached_at is None:
            self._reached_at = t_s
        if t_s - self._reached_at < self.params.settle_s:
            return None                            # the last steps' sway is still dying out
        measured = measured_object_pose(states, estimator)
        if measured is None:
            self.closed = True                     # no measured pose (the model): the plan's word
            return None
        goal = (self.goal.x_m, self.goal.y_m, self.goal.yaw_rad)
        if not needs_correction(goal, measured, self.params):
            self.closed = True
            return None
        if self.corrections >= self.params.max_corrections:
            self.closed = True                     # out of corrections: say by how much
            ex, ey, eth = relative_pose(measured, goal)
            self.missed_by = (math.hypot(ex, ey), abs(eth))
            return None
        cfg = plan.steps[-1].after if plan.steps else plan.start
        self.corrections += 1
        self._reached_at = None
        return lp.GoalCommand(*goal_in_plan_frame(goal, cfg.pose, measured))
