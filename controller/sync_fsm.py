"""Synchronization FSM of the local planner (§7, Fig. 7(a)).

Sign convention: ``RP_err = (x_c2 − x_c1) − L``, the measured distance between the robots'
torsos along the pair's axis (robot 1 → robot 2) minus the reference distance L. Positive means
the robots are too far apart, negative too close. Thresholds are ordered
ε2 < ε1 < 0 < ε3 < ε4 (the paper calls the far-limit threshold both ε4 and ε5; here it is ε4).

States (numbered as in §7):

1. |RP_err| small: no compensation.
2. RP_err < ε1 (too close): the leading robot takes bigger steps, the other smaller ones.
3. RP_err < ε2 (arms near their limit): the leading robot takes bigger steps, the other stops.
4. RP_err > ε3 (too far): the leading robot takes smaller steps, the other bigger ones.
5. RP_err > ε4 (arms fully extended): the leading robot stops, the other walks faster.

The leading robot is robot 2 in the paper (the pair walks along +x, robot 2 backward in front).
Adjustments are signed displacements *along the pair's axis* (toward robot 2), so "bigger step"
of the leading robot 2 is +δ and "smaller step" of the trailing robot 1 is −δ; when the pair
walks the other way (robot 1 leading) the same signs still increase or decrease the distance.
Entering a state happens at its threshold; leaving it toward state 1 needs the error to come
back by ``hysteresis_m`` past the threshold, so noise at a threshold cannot chatter.

Across the axis (and for a pair that stands, along it too) step lengths cannot help: a robot
whose feet are more than ``realign_m`` from where the plan wants them, a slip of a standing
robot, takes a realignment step (:func:`realignment`): the pair steps in place, which in the
offset robot's own frame is a step back under the plan, the foot on the side it moves to
first (the feet part before they close).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

from controller.footsteps import StepLimits
from controller.params import check_range


class SyncState(IntEnum):
    """The five states of Fig. 7(a), numbered as in §7."""

    NOMINAL = 1
    TOO_CLOSE = 2
    ARMS_COMPRESSED = 3
    TOO_FAR = 4
    ARMS_EXTENDED = 5


# Signed depth of each state: side (−1 close, 0 nominal, +1 far) times level (0, 1, 2).
_DEPTH = {SyncState.ARMS_COMPRESSED: -2, SyncState.TOO_CLOSE: -1, SyncState.NOMINAL: 0,
          SyncState.TOO_FAR: 1, SyncState.ARMS_EXTENDED: 2}
_BY_DEPTH = {d: s for s, d in _DEPTH.items()}


@dataclass(frozen=True)
class SyncParams:
    """Thresholds (m, on RP_err), hysteresis and step changes of the FSM (§7).

    ``step_gain`` converts |RP_err| into a step-length change δ = gain·|RP_err| (m per m of
    error), capped at ``max_step_change_m``. ``step_limits`` is ALMotion's clip on a step (its
    forward length in the robot's own frame is what the FSM changes), the planner's too.
    ``realign_m``: the feet's distance from where the plan wants them (m) beyond which a
    standing pair takes a realignment step.
    """

    eps1_m: float = -0.01
    eps2_m: float = -0.02
    eps3_m: float = 0.01
    eps4_m: float = 0.02
    hysteresis_m: float = 0.002
    step_gain: float = 0.5
    max_step_change_m: float = 0.01
    step_limits: StepLimits = field(default_factory=StepLimits)
    realign_m: float = 0.01

    def __post_init__(self) -> None:
        o = "SyncParams"
        check_range(o, "eps1_m", self.eps1_m, -0.5, 0.0)
        check_range(o, "eps2_m", self.eps2_m, -0.5, 0.0)
        check_range(o, "eps3_m", self.eps3_m, 0.0, 0.5)
        check_range(o, "eps4_m", self.eps4_m, 0.0, 0.5)
        if not self.eps2_m < self.eps1_m < 0.0 < self.eps3_m < self.eps4_m:
            raise ValueError(f"SyncParams thresholds must satisfy eps2_m < eps1_m < 0 < eps3_m "
                             f"< eps4_m; got eps1_m={self.eps1_m}, eps2_m={self.eps2_m}, "
                             f"eps3_m={self.eps3_m}, eps4_m={self.eps4_m}")
        gap = min(-self.eps1_m, self.eps3_m, self.eps1_m - self.eps2_m,
                  self.eps4_m - self.eps3_m)
        check_range(o, "hysteresis_m", self.hysteresis_m, 0.0, 0.5)
        if self.hysteresis_m >= gap:
            raise ValueError(f"SyncParams.hysteresis_m must be smaller than the smallest gap "
                             f"between thresholds ({gap:g} m); got {self.hysteresis_m}")
        check_range(o, "step_gain", self.step_gain, 0.0, 10.0)
        check_range(o, "max_step_change_m", self.max_step_change_m, 0.0, 0.1)
        check_range(o, "realign_m", self.realign_m, 1e-3, 0.1)
        if not isinstance(self.step_limits, StepLimits):
            raise ValueError(f"{o}.step_limits must be a StepLimits")


@dataclass(frozen=True)
class StepAdjustment:
    """What the FSM asks of the next steps (§7): per robot a signed change of its step's
    displacement along the pair axis (m, + toward robot 2's side) and whether it stops
    (steps in place along the axis); ``realign_side``: a standing pair takes a realignment
    step, its pair side ±1 first (0: none; :func:`realignment`)."""

    robot1_delta_m: float = 0.0
    robot2_delta_m: float = 0.0
    robot1_stop: bool = False
    robot2_stop: bool = False
    realign_side: int = 0

    def delta_m(self, robot: int) -> float:
        """Change for robot 0 or 1 (indices as in footsteps.py)."""
        return self.robot1_delta_m if robot == 0 else self.robot2_delta_m

    def stops(self, robot: int) -> bool:
        return self.robot1_stop if robot == 0 else self.robot2_stop

    @property
    def is_null(self) -> bool:
        return not (self.robot1_delta_m or self.robot2_delta_m or self.robot1_stop
                    or self.robot2_stop or self.realign_side)

    def step_along_axis_m(self, robot: int, nominal_m: float, params: SyncParams) -> float:
        """Robot's adjusted step along the pair axis, clipped to ALMotion's forward limits in
        its own frame (robot 2 faces −axis, so its own x is minus the along-axis step)."""
        along = 0.0 if self.stops(robot) else nominal_m + self.delta_m(robot)
        own = along if robot == 0 else -along
        lim = params.step_limits
        own = min(max(own, lim.x_min_m), lim.x_max_m)
        return own if robot == 0 else -own


NO_ADJUSTMENT = StepAdjustment()


def classify(rp_err_m: float, params: SyncParams) -> SyncState:
    """The state for ``rp_err_m`` ignoring hysteresis (the thresholds of §7)."""
    if rp_err_m < params.eps2_m:
        return SyncState.ARMS_COMPRESSED
    if rp_err_m < params.eps1_m:
        return SyncState.TOO_CLOSE
    if rp_err_m > params.eps4_m:
        return SyncState.ARMS_EXTENDED
    if rp_err_m > params.eps3_m:
        return SyncState.TOO_FAR
    return SyncState.NOMINAL


def next_state(state: SyncState, rp_err_m: float, params: SyncParams) -> SyncState:
    """Transition of Fig. 7(a) with hysteresis: moving away from state 1 happens at the
    threshold, moving back toward it only once the error is ``hysteresis_m`` inside it."""
    if not isinstance(rp_err_m, (int, float)) or isinstance(rp_err_m, bool) \
            or not math.isfinite(rp_err_m):
        raise ValueError(f"rp_err_m must be a finite number; got {rp_err_m!r}")
    plain = classify(rp_err_m, params)
    d_now, d_new = _DEPTH[SyncState(state)], _DEPTH[plain]
    if d_now * d_new < 0 or abs(d_new) >= abs(d_now):
        return plain
    h = params.hysteresis_m
    shrunk = SyncParams(params.eps1_m + h, params.eps2_m + h, params.eps3_m - h,
                        params.eps4_m - h, 0.0)
    return classify(rp_err_m, shrunk)


def adjustment(state: SyncState, rp_err_m: float, params: SyncParams,
               leading_robot: int = 2) -> StepAdjustment:
    """The step changes of state ``state`` (§7). ``leading_robot`` (1 or 2) is the robot in
    front in the walking direction; the paper's pair walks with robot 2 leading."""
    if leading_robot not in (1, 2):
        raise ValueError(f"leading_robot must be 1 or 2; got {leading_robot!r}")
    d = min(params.step_gain * abs(rp_err_m), params.max_step_change_m)
    # lead/trail deltas in the walking direction: +d = bigger step, −d = smaller step.
    lead, trail, lead_stop, trail_stop = {
        SyncState.NOMINAL: (0.0, 0.0, False, False),
        SyncState.TOO_CLOSE: (d, -d, False, False),
        SyncState.ARMS_COMPRESSED: (d, 0.0, False, True),
        SyncState.TOO_FAR: (-d, d, False, False),
        SyncState.ARMS_EXTENDED: (0.0, d, True, False),
    }[SyncState(state)]
    walk_sign = 1.0 if leading_robot == 2 else -1.0   # walking direction along the pair axis
    if leading_robot == 2:
        return StepAdjustment(walk_sign * trail, walk_sign * lead, trail_stop, lead_stop)
    return StepAdjustment(walk_sign * lead, walk_sign * trail, lead_stop, trail_stop)


def realignment(feet_error_m: tuple[float, float], params: SyncParams) -> int:
    """The realignment step a standing pair takes (0: none), from robot 2's feet error.

    Args:
        feet_error_m: where robot 2's feet are less where the plan wants them, along and
            across the pair's axis (m; + toward robot 2 and to the axis's left).
        params: ``realign_m``, the error beyond which the pair steps.
    Returns:
        The pair side (±1, +1 the +y feet: robot 1's left, robot 2's right) whose feet step
        first: the side robot 2 moves to, so its feet part before they close; 0 if the error
        is within ``realign_m``.
    Raises:
        ValueError: a non-finite error.
    """
    along, across = (float(v) for v in feet_error_m)
    if not (math.isfinite(along) and math.isfinite(across)):
        raise ValueError(f"feet_error_m must be finite; got {feet_error_m!r}")
    if math.hypot(along, across) <= params.realign_m:
        return 0
    return 1 if across <= 0.0 else -1


def update(state: SyncState, rp_err_m: float, params: SyncParams,
           leading_robot: int = 2) -> tuple[SyncState, StepAdjustment]:
    """One FSM tick (Fig. 7): the new state and the step adjustment it commands."""
    new = next_state(state, rp_err_m, params)
    return new, adjustment(new, rp_err_m, params, leading_robot)
