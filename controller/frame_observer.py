r"""Observer of the pair's relative frame offset: the MPC's state corrected from the arms (§7).

Each robot tracks its commands in its own odometry. Slips and landing errors move a robot in
the world without moving its odometry, so the two robots' frames drift apart by an offset ô
along the pair's axis that no command can see. The arms see it: the relative displacement
measured from both robots' arm encoders (eq. 21–24), Δ_meas, is the true spring elongation,
while the MPC's own state predicts Δ_pred = x_c2 − x_c1 − L. Their difference is the
innovation ν = Δ_meas − Δ_pred.

The controller works in robot 1's frame and attributes the whole relative offset to robot 2
(only the relative position enters the coupled model, eq. 6–9):

* a jump |ν| > ``jump_threshold_m`` is a slip (§8.1.2): ô and robot 2's state take the whole
  innovation at once (the state is re-anchored, ``slips`` counts it);
* otherwise ô and the state take the share 1 − exp(−dt/τ) of it (a first-order observer with
  time constant ``time_constant_s``: encoder noise is filtered, a landing error is absorbed
  within a step).

Commands to robot 2 are sent in its own frame, its references minus ô: the correction moves
the MPC's belief (its next plan starts from the measured spring elongation) but never the
command itself, and robot 2's next footsteps land where the pair's plan wants them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.params import check_ranges


@dataclass(frozen=True)
class FrameObserverParams:
    """``jump_threshold_m``: a larger innovation is a slip (m); ``time_constant_s``: the
    observer's filter (s)."""

    jump_threshold_m: float = 0.005
    time_constant_s: float = 0.3

    def __post_init__(self) -> None:
        check_ranges(self, {"jump_threshold_m": (1e-4, 0.5, False),
                         "time_constant_s": (1e-3, 100.0, False)})


@dataclass(frozen=True)
class FrameObserverState:
    """ô (m, along the pair's axis, + robot 2 further from robot 1 than its odometry says)
    and the number of slips detected."""

    offset_m: float = 0.0
    slips: int = 0


def observe(state: FrameObserverState, measured_rel_disp_m: float, predicted_rel_disp_m: float,
            params: FrameObserverParams, dt_s: float) -> tuple[FrameObserverState, float, bool]:
    """One observer update: (new state, correction applied to ô and to robot 2's state along
    the axis (m), whether a slip was detected). Non-finite inputs raise ValueError."""
    for name, v in (("measured_rel_disp_m", measured_rel_disp_m),
                    ("predicted_rel_disp_m", predicted_rel_disp_m), ("dt_s", dt_s)):
        if not math.isfinite(v):
            raise ValueError(f"observe: {name} must be finite; got {v!r}")
    if dt_s <= 0.0:
        raise ValueError(f"observe: dt_s must be positive; got {dt_s!r}")
    innovation = measured_rel_disp_m - predicted_rel_disp_m
    slip = abs(innovation) > params.jump_threshold_m
    gain = 1.0 if slip else 1.0 - math.exp(-dt_s / params.time_constant_s)
    corr = gain * innovation
    return FrameObserverState(state.offset_m + corr, state.slips + int(slip)), corr, slip
