"""The plan's heading as the pair's tick reads it (:func:`controller.pair_frame.planned_yaw`):
whether the plan turns at all, and its heading now and at the horizon's samples, each made once
for the plan (its start and steps) and the tick's time."""

from __future__ import annotations

import math

import numpy as np

from controller import planner as lp
from controller.pair_frame import planned_yaw, sole_turns


def turned(plan: lp.LocalPlan) -> bool:
    """Whether the plan's heading is anything but 0 (then the tick runs in the pair frame)."""
    return plan.start.pose[2] != 0.0 or any(st.after.pose[2] != 0.0 for st in plan.steps)


class PlannedHeading:
    """The plan's heading, remade only when the plan's start or steps, or the time, change
    (a tick asks for it several times, before and after it re-plans)."""

    def __init__(self) -> None:
        self._turned: tuple = (None, None, False)       # the plan's start, steps, turned()
        self._turns: tuple = (None, None)               # the plan's steps, their sole_turns
        self._samples: tuple = (None, None)     # (T, N), the horizon samples' times from now (s)
        self._yaws: tuple = (None,) * 5       # _made's: t_s, the plan's start, steps, yaws, axis

    def turned(self, plan: lp.LocalPlan) -> bool:
        """:func:`turned` of ``plan``."""
        cache = self._turned
        if cache[0] is not plan.start or cache[1] is not plan.steps:
            cache = self._turned = (plan.start, plan.steps, turned(plan))
        return cache[2]

    def horizon(self, plan: lp.LocalPlan, t_s: float, sample_period_s: float,
                horizon_steps: int) -> np.ndarray:
        """planned_yaw of ``plan`` at ``t_s`` and at the N = ``horizon_steps`` samples after it
        (rad, (N + 1,); read it, do not change it)."""
        return self._made(plan, t_s, sample_period_s, horizon_steps)[3]

    def axis(self, plan: lp.LocalPlan, t_s: float, sample_period_s: float,
             horizon_steps: int) -> tuple[float, float]:
        """The unit vector (cos, sin) of the heading at ``t_s`` (the horizon's first)."""
        return self._made(plan, t_s, sample_period_s, horizon_steps)[4]

    def _made(self, plan: lp.LocalPlan, t_s: float, sample_period_s: float,
              horizon_steps: int) -> tuple:
        """(t_s, the plan's start, its steps, the horizon's yaws, the axis now), remade when
        the time, the start or the steps are not those it was made for."""
        made = self._yaws
        if made[0] != t_s or made[1] is not plan.start or made[2] is not plan.steps:
            if self._turns[0] is not plan.steps:
                self._turns = (plan.steps, sole_turns(plan.steps))
            grid = (sample_period_s, horizon_steps)
            if self._samples[0] != grid:
                self._samples = (grid, sample_period_s * np.arange(0, horizon_steps + 1))
            yaws = planned_yaw(plan, t_s + self._samples[1], self._turns[1])
            now = float(yaws[0])
            made = self._yaws = (t_s, plan.start, plan.steps, yaws, (math.cos(now), math.sin(now)))
        return made
