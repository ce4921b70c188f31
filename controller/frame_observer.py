r"""Observer of the pair's relative frame offset: the MPC's state corrected from the arms (§7).

Each robot tracks its commands in its own odometry. Slips and landing errors move a robot in
the world without moving its odometry, so the two robots' frames drift apart by an offset ô
that no command can see, along the pair's axis or across it. The arms see it: the relative
pose measured from both robots' arm encoders (eq. 21–24) gives robot 2's CoM in robot 1's
torso frame. Turned into the pair's frame by robot 1's torso yaw less the pair's heading (the
mean of both torsos' headings), it is the true spring elongation Δ_meas along the axis and
robot 2's lateral offset ℓ_meas across it: a torso yawed alone (robot 1 twisted by the arms'
pull after robot 2 slipped) would otherwise read as a lateral offset L·sin(yaw), while a pair
that turned less than planned, both torsos behind, still has robot 2 in front of robot 1 and
reads none. The MPC's own state predicts both along the planned heading θ, (Δ_pred, ℓ_pred) =
R(−θ)(c2 − c1) − (L, 0). Their difference is the innovation ν (m).

The controller works in robot 1's frame and attributes the whole relative offset to robot 2
(only the relative position enters the coupled model, eq. 6–9):

* a jump, the innovation changed since the last tick by more than ``jump_threshold_m`` (its
  length, along and across), is a slip (§8.1.2): ô and robot 2's state take the whole
  innovation at once (the state is re-anchored, ``slips`` counts it); a slip is instant,
  while the innovation the robots' tracking lag makes (across the axis in a turn) grows over
  many ticks;
* otherwise ô and the state take the share 1 − exp(−dt/τ) of it (a first-order observer with
  time constant ``time_constant_s`` along the axis, ``lateral_time_constant_s`` across it:
  encoder noise is filtered, a landing error is absorbed within a step; across, slowly (tens
  of seconds): the innovation there is mostly the robots' tracking lag in a turn, which passes,
  and an ô that took it in would push robot 2 aside once it has passed).

ô is kept in the world (robot 2's odometry is translated by its slips, whichever way the pair
turns afterwards). Commands to robot 2 are sent in its own frame, its references minus ô: the
correction moves the MPC's belief (its next plan starts from the measured relative pose) but
never the command itself, and robot 2's next footsteps land where the pair's plan wants them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from controller.frozen import frozen_from
from controller.params import check_ranges

Vec2 = tuple[float, float]


@dataclass(frozen=True)
class FrameObserverParams:
    """``jump_threshold_m``: a larger jump of the innovation from one tick to the next is a slip
    (m); ``time_constant_s``: the observer's filter along the axis (s);
    ``lateral_time_constant_s``: across it (s); ``max_innovation_m``: an innovation longer than
    this is no measurement of the pair (m; below)."""

    jump_threshold_m: float = 0.005
    time_constant_s: float = 0.3
    # across: slow, so that a turn's lateral tracking lag (transient, tens of mm in physics)
    # is not integrated into ô as if it were an offset of robot 2's odometry
    lateral_time_constant_s: float = 30.0
    # the arms measure the relative pose only while both hands hold the object, within their
    # compliant travel (±2.5 cm an arm): an innovation of 15 cm is a measurement of arms gone
    # compliant or off the object (after a stop), not a slip, and moving robot 2 by it would
    # send it metres from where it stands
    max_innovation_m: float = 0.15

    def __post_init__(self) -> None:
        check_ranges(self, {"jump_threshold_m": (1e-4, 0.5, False),
                         "time_constant_s": (1e-3, 100.0, False),
                         "lateral_time_constant_s": (1e-3, 100.0, False),
                         "max_innovation_m": (0.01, 10.0, False)})


@dataclass(frozen=True)
class FrameObserverState:
    """ô in the world (m, x and y: robot 2's odometry frame less where the pair's plan puts
    it), the number of slips detected and the innovation left after the last update (m,
    along and across the axis)."""

    offset_xy_m: Vec2 = (0.0, 0.0)
    slips: int = 0
    residual_m: Vec2 = (0.0, 0.0)
    refused: int = 0                 # updates refused: innovation beyond ``max_innovation_m``

    @property
    def offset_m(self) -> float:
        """ô along world x (m): the offset along the axis of a pair walking along x."""
        return self.offset_xy_m[0]

    def in_pair_frame(self, axis_xy: Vec2) -> Vec2:
        """ô along and across the pair's axis ``axis_xy`` (unit, robot 1 → robot 2), m."""
        return _to_pair(self.offset_xy_m, axis_xy)


def _to_pair(v: Vec2, axis: Vec2) -> Vec2:
    return (v[0] * axis[0] + v[1] * axis[1], -v[0] * axis[1] + v[1] * axis[0])


def _finite(**values: float) -> None:
    for name, v in values.items():
        if not math.isfinite(v):
            raise ValueError(f"observe: {name} must be finite; got {v!r}")


def observe_planar(state: FrameObserverState, measured_m: Vec2, predicted_m: Vec2,
                   axis_xy: Vec2, params: FrameObserverParams, dt_s: float
                   ) -> tuple[FrameObserverState, Vec2, bool]:
    """One observer update on the relative pose along and across the pair's axis (§7).

    Args:
        state: the observer so far.
        measured_m: (Δ_meas, ℓ_meas), m: the spring elongation along the axis and robot 2's
            lateral offset (+ to the left of it), from the arms (eq. 21–24).
        predicted_m: (Δ_pred, ℓ_pred), m: the same from the MPC's state.
        axis_xy: the pair's axis in the world (unit vector, robot 1 → robot 2).
        params: threshold and time constant.
        dt_s: the tick (s, > 0).
    Returns:
        The new state, the correction applied to ô and to robot 2's state (world x, y, m),
        and whether a slip was detected. An innovation longer than ``max_innovation_m``
        changes nothing but the count of refused updates.
    Raises:
        ValueError: a non-finite input or a non-positive ``dt_s`` (nothing changes).
    """
    (m_a, m_c), (p_a, p_c), (ux, uy) = measured_m, predicted_m, axis_xy
    if not math.isfinite(m_a + m_c + p_a + p_c + ux + uy + dt_s):    # (or an overflow)
        _finite(measured_along_m=m_a, measured_across_m=m_c, predicted_along_m=p_a,
                predicted_across_m=p_c, axis_x=ux, axis_y=uy, dt_s=dt_s)
    if dt_s <= 0.0:
        raise ValueError(f"observe: dt_s must be positive; got {dt_s!r}")
    nu_a, nu_c = m_a - p_a, m_c - p_c
    if math.hypot(nu_a, nu_c) > params.max_innovation_m:     # no measurement of the pair
        return replace(state, refused=state.refused + 1), (0.0, 0.0), False
    slip = math.hypot(nu_a - state.residual_m[0], nu_c - state.residual_m[1]) \
        > params.jump_threshold_m
    c_a, c_c = (nu_a, nu_c) if slip else \
        (nu_a * (1.0 - math.exp(-dt_s / params.time_constant_s)),
         nu_c * (1.0 - math.exp(-dt_s / params.lateral_time_constant_s)))
    corr = (c_a * ux - c_c * uy, c_a * uy + c_c * ux)
    off = state.offset_xy_m
    return (frozen_from(FrameObserverState, {
        "offset_xy_m": (off[0] + corr[0], off[1] + corr[1]), "slips": state.slips + int(slip),
        "residual_m": (nu_a - c_a, nu_c - c_c), "refused": state.refused}), corr, slip)


def observe(state: FrameObserverState, measured_rel_disp_m: float, predicted_rel_disp_m: float,
            params: FrameObserverParams, dt_s: float) -> tuple[FrameObserverState, float, bool]:
    """:func:`observe_planar` of a pair along world x with no lateral offset: (new state,
    correction along the axis (m), whether a slip was detected). Non-finite inputs raise
    ValueError."""
    new, corr, slip = observe_planar(state, (measured_rel_disp_m, 0.0),
                                     (predicted_rel_disp_m, 0.0), (1.0, 0.0), params, dt_s)
    return new, corr[0], slip
