"""Closing a goal on the measured pose: the planner plans in the robots' odometry, which the
soles' creep while turning moves away from the world (docs/omnidirectional.md). Once the pair
stands at a goal by its plan, the measured pose says where it really is; the rest of the way
is planned as a correction, the goal carried into the plan's frame.

With ``D`` the planned-to-measured drift (``measured = D ∘ planned``), a world goal ``g`` lies
at ``D⁻¹ ∘ g`` in the plan's frame; planning to it moves the measured pose onto ``g``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.obstacles import Pose, compose_pose, relative_pose
from controller.params import check_ranges


@dataclass(frozen=True)
class GoalClosureParams:
    """When a reached goal is corrected: a measured error beyond ``tolerance_m`` (m) or
    ``tolerance_rad`` (rad), measured ``settle_s`` (s) after the plan stood at it (the CoM's
    sway of the last steps has died out), at most ``max_corrections`` times per goal."""

    tolerance_m: float = 0.005
    tolerance_rad: float = 0.01
    settle_s: float = 1.0
    max_corrections: int = 3

    def __post_init__(self) -> None:
        check_ranges(self, {"tolerance_m": (1e-4, 1.0, False),
                            "tolerance_rad": (1e-4, 1.0, False), "settle_s": (0.0, 10.0, False)})
        if isinstance(self.max_corrections, bool) or not isinstance(self.max_corrections, int) \
                or not 0 <= self.max_corrections <= 20:
            raise ValueError(f"GoalClosureParams.max_corrections must be an integer in "
                             f"[0, 20]; got {self.max_corrections!r}")


def goal_in_plan_frame(goal: Pose, planned: Pose, measured: Pose) -> Pose:
    """The world ``goal`` where the plan must aim so that the measured pose reaches it.

    Args:
        goal: the operator's goal (world; m, m, rad).
        planned: the pair's pose by the plan (its odometry) now.
        measured: the pair's pose measured now (world).
    Returns:
        ``D⁻¹ ∘ goal`` with ``D = measured ∘ planned⁻¹`` (m, m, rad).
    """
    drift = compose_pose(measured, relative_pose(planned, (0.0, 0.0, 0.0)))
    return relative_pose(drift, goal)


def needs_correction(goal: Pose, measured: Pose, params: GoalClosureParams) -> bool:
    """Whether the measured pose misses ``goal`` by more than the tolerances."""
    ex, ey, eth = relative_pose(measured, goal)
    return math.hypot(ex, ey) > params.tolerance_m or abs(eth) > params.tolerance_rad
