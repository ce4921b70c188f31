"""Safety monitors of the simulated robots: ZMP margin, loss of arm compliance, falls.

A kinematic simulator cannot fall: when a robot's true ZMP stays outside its support polygon
for longer than ``fall_time_s`` the monitor latches ``would_have_fallen`` (and the time), and
the simulation goes on so that the run can still be analysed. The arms are at the limit of their
operational space (compliance lost, §6.3) when |hand displacement| ≥ ``arm_limit_m``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from controller.frozen import frozen_from
from controller.params import check_ranges


@dataclass(frozen=True)
class MonitorParams:
    fall_time_s: float = 0.2
    arm_limit_m: float = 0.025

    def __post_init__(self) -> None:
        check_ranges(self, {"fall_time_s": (0.0, 60.0, False), "arm_limit_m": (0.0, 1.0, True)})

    def replace(self, **changes: float) -> "MonitorParams":
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class MonitorState:
    """One robot's monitors. ``zmp_margin_m``: signed distance of the true ZMP to the support
    polygon (> 0 inside); ``min_zmp_margin_m``: its minimum so far; ``outside_s``: how long the
    ZMP has been outside without interruption; ``would_have_fallen`` / ``fell_at_s`` latch;
    ``arm_at_limit`` now and ``arm_limit_ticks`` so far."""

    zmp_margin_m: float = float("inf")
    min_zmp_margin_m: float = float("inf")
    outside_s: float = 0.0
    would_have_fallen: bool = False
    fell_at_s: float | None = None
    arm_at_limit: bool = False
    arm_limit_ticks: int = 0


def update_monitor(state: MonitorState, params: MonitorParams, margin_m: float,
                   hand_disp_m: float, t_s: float, dt_s: float) -> MonitorState:
    """Fold one tick (the state after ``t_s``) into the monitors."""
    outside = state.outside_s + dt_s if margin_m < 0.0 else 0.0
    fallen = state.would_have_fallen or outside > params.fall_time_s + 1e-12
    fell_at = state.fell_at_s if state.would_have_fallen else (t_s if fallen else None)
    at_limit = abs(hand_disp_m) >= params.arm_limit_m - 1e-12
    return frozen_from(MonitorState, {
        "zmp_margin_m": margin_m, "min_zmp_margin_m": min(state.min_zmp_margin_m, margin_m),
        "outside_s": outside, "would_have_fallen": fallen, "fell_at_s": fell_at,
        "arm_at_limit": at_limit, "arm_limit_ticks": state.arm_limit_ticks + int(at_limit)})
