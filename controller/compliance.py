r"""Arm compliance: the operational-space impedance law (eq. 1) and NAO's joint-level scheme (Fig. 15).

Both are pure step functions ``step(state, inputs, params, dt_s) -> (new_state, output)``; the
caller owns the clock and passes ``dt_s``. States and outputs are frozen dataclasses.

(a) Eq. 1, F_c = D ẍ_m + B ẋ_m + K x_m with x_m = x − x_r, run as an admittance: the measured
or estimated external force F_c (N, positive along +axis) drives the hand displacement x_m (m)
per axis. Semi-implicit Euler, damping taken implicitly,

    v⁺ = (v + h (F − K x)/D) / (1 + h B/D),    x⁺ = x + h v⁺,

is stable iff h² K/D < 4 + 2 h B/D; each tick is split into n = ⌈dt √(K/D)⌉ sub-steps so that
h² K/D ≤ 1 for any ``dt_s``. With D = 0 the law is first order and solved by backward Euler;
with D = B = 0 it is the static spring x_m = F/K. x_m is saturated at ± the operational-space
limit; a saturated axis has lost its compliance (§6.3) and is flagged.

(b) Fig. 15, along the carrying axis x of one robot (both arms move together):
    q_e = q_d − q            shoulder-pitch position error, a torque proxy (eq. 28)
    e   = dz(q_e − q_e^ref)  deadband ``shoulder_error_deadband_rad``
    Δq  = −K_p1 e dt         shoulder displacement that drives q_d towards q (reduces q_e)
    Δx^h = IK(q_d + Δq) − IK(q_d)   equivalent hand displacement, accumulated
    Δx_2^h = K_p2 dz(F_x)    feedforward from the force observer, deadband ``force_deadband_n``
    x^h = x^h_nom + Σ Δx^h + Δx_2^h, clipped to the operational space and the joint limits.
The planar arm (NAO sagittal plane, ElbowYaw ∓π/2 so that ElbowRoll bends in that plane) has
the upper arm L1 = UpperArmLength and the forearm + hand L2 = LowerArmLength + HandOffsetX.
With shoulder pitch θ (NAO: 0 = arm forward, positive = down) and elbow bend φ = θ the hand
stays parallel to the floor: x^h = L1 cos θ + L2, z^h = −L1 sin θ (shoulder frame). The left
arm's ElbowRoll is −φ, the right arm's +φ.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from controller.frozen import frozen_from
from controller.params import check_range, check_ranges

UPPER_ARM_LENGTH_M = 0.105                # docs/nao-facts.md: UpperArmLength
FOREARM_HAND_LENGTH_M = 0.05595 + 0.05775  # LowerArmLength + HandOffsetX
ELBOW_BEND_LIMITS_RAD = (0.03491, 1.54462)  # |ElbowRoll| range (L: negative, R: positive)


def deadband(value: float, threshold: float) -> float:
    """0 inside [−threshold, threshold], the value itself outside (Fig. 15 thresholds)."""
    return 0.0 if abs(value) <= threshold else value


def _finite(name: str, value: float) -> float:
    if type(value) is float and math.isfinite(value):
        return value                # float(value) of a float is the float itself
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number; got {value!r}")
    return float(value)


def _check_dt(dt_s: float) -> float:
    check_range("step", "dt_s", dt_s, 0.0, 1.0, lo_open=True)
    return float(dt_s)


# ---------------------------------------------------------------- (a) eq. 1 impedance


@dataclass(frozen=True)
class ImpedanceParams:
    """Eq. 1 per axis: stiffness K (N/m, 50 by §8.2.1), damping B (N s/m), inertia D (kg).

    Defaults give a critically damped hand (B = 2√(K D)). ``max_displacement_m`` is the
    operational-space limit |x_m| ≤ max (beyond it the arm is rigid, §6.3).
    """

    stiffness_n_per_m: float = 50.0
    damping_n_s_per_m: float = 2.0 * math.sqrt(50.0 * 0.5)
    inertia_kg: float = 0.5
    max_displacement_m: float = 0.025

    def __post_init__(self) -> None:
        check_ranges(self, {
            "stiffness_n_per_m": (0.0, 1e6, True),
            "damping_n_s_per_m": (0.0, 1e6, False),
            "inertia_kg": (0.0, 1e3, False),
            "max_displacement_m": (0.0, 1.0, True),
        })

    def replace(self, **changes: float) -> "ImpedanceParams":
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class ImpedanceState:
    """x_m (m) and ẋ_m (m/s) per axis, and which axes sit at the operational-space limit."""

    displacement_m: tuple[float, ...]
    velocity_m_s: tuple[float, ...]
    at_limit: tuple[bool, ...]

    @classmethod
    def zero(cls, n_axes: int = 1) -> "ImpedanceState":
        return cls((0.0,) * n_axes, (0.0,) * n_axes, (False,) * n_axes)

    @property
    def any_at_limit(self) -> bool:
        """True when compliance is lost on at least one axis (§6.3)."""
        return any(self.at_limit)


@dataclass(frozen=True)
class ImpedanceOutput:
    """Hand target x = x_r + x_m (m) per axis, and the loss-of-compliance flags."""

    hand_target_m: tuple[float, ...]
    displacement_m: tuple[float, ...]
    at_limit: tuple[bool, ...]


def _vector(name: str, value: object, n: int) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be {n} finite numbers; got {value!r}")
    return arr


def impedance_step(state: ImpedanceState, force_n: object, params: ImpedanceParams, dt_s: float,
                   hand_ref_m: object = None) -> tuple[ImpedanceState, ImpedanceOutput]:
    """Advance eq. 1 by ``dt_s`` under the external force ``force_n`` (N, one per axis).

    ``hand_ref_m`` is x_r per axis (m, default 0): the output hand target is x_r + x_m.
    """
    dt = _check_dt(dt_s)
    n = len(state.displacement_m)
    f = _vector("force_n", force_n, n)
    x_r = np.zeros(n) if hand_ref_m is None else _vector("hand_ref_m", hand_ref_m, n)
    x = _vector("state.displacement_m", state.displacement_m, n)
    v = _vector("state.velocity_m_s", state.velocity_m_s, n)
    k, b, d = params.stiffness_n_per_m, params.damping_n_s_per_m, params.inertia_kg
    if d > 0.0:
        steps = max(1, math.ceil(dt * math.sqrt(k / d)))
        h = dt / steps
        for _ in range(steps):
            v = (v + h * (f - k * x) / d) / (1.0 + h * b / d)
            x = x + h * v
    elif b > 0.0:  # B ẋ + K x = F, backward Euler
        x_new = (b * x + dt * f) / (b + dt * k)
        v, x = (x_new - x) / dt, x_new
    else:          # static spring
        x_new = f / k
        v, x = (x_new - x) / dt, x_new
    lim = params.max_displacement_m
    at_limit = np.abs(x) >= lim
    x = np.clip(x, -lim, lim)
    v = np.where(at_limit & (v * x > 0.0), 0.0, v)  # no velocity into the wall
    new = ImpedanceState(tuple(x.tolist()), tuple(v.tolist()), tuple(bool(a) for a in at_limit))
    return new, ImpedanceOutput(tuple((x_r + x).tolist()), new.displacement_m, new.at_limit)


# ---------------------------------------------------------------- (b) Fig. 15 joint level


def hand_from_shoulder(shoulder_pitch_rad: float) -> tuple[float, float]:
    """Planar FK with the hand kept level (elbow bend = shoulder pitch): (x^h, z^h) in m."""
    return _hand_x(shoulder_pitch_rad), _hand_z(shoulder_pitch_rad)


def _hand_x(shoulder_pitch_rad: float) -> float:
    """x^h of :func:`hand_from_shoulder` (m)."""
    return UPPER_ARM_LENGTH_M * math.cos(shoulder_pitch_rad) + FOREARM_HAND_LENGTH_M


def _hand_z(shoulder_pitch_rad: float) -> float:
    """z^h of :func:`hand_from_shoulder` (m)."""
    return -UPPER_ARM_LENGTH_M * math.sin(shoulder_pitch_rad)


def shoulder_from_hand(hand_x_m: float) -> float:
    """Planar IK: shoulder pitch θ ∈ [0, π] (rad) putting the level hand at ``hand_x_m``."""
    c = (hand_x_m - FOREARM_HAND_LENGTH_M) / UPPER_ARM_LENGTH_M
    if not -1.0 <= c <= 1.0:
        raise ValueError(f"hand_x_m={hand_x_m!r} is out of the arm's reach")
    return math.acos(c)


_HAND_X_RANGE_M = (hand_from_shoulder(ELBOW_BEND_LIMITS_RAD[1])[0],
                   hand_from_shoulder(ELBOW_BEND_LIMITS_RAD[0])[0])


@dataclass(frozen=True)
class ArmComplianceParams:
    """Gains and thresholds of Fig. 15 (the paper gives only the resulting K ≈ 50 N/m).

    ``kp1_per_s``: rate of shoulder displacement per rad of error (K_p1, 1/s);
    ``kp2_m_per_n``: feedforward compliance K_p2 (m/N; 1/50 reproduces §8.2.1's 50 N/m);
    deadbands on e (rad) and F_x (N); ``nominal_shoulder_pitch_rad``: the natural pose. Fig. 1
    has the elbow at 90°, but NAO's |ElbowRoll| stops at 1.5446 rad, so the default 1.25 rad
    leaves the full ± ``max_displacement_m`` of hand travel inside the joint limits.
    """

    kp1_per_s: float = 4.0
    kp2_m_per_n: float = 1.0 / 50.0
    shoulder_error_deadband_rad: float = 0.02
    force_deadband_n: float = 1.0
    nominal_shoulder_pitch_rad: float = 1.25
    max_displacement_m: float = 0.025

    def __post_init__(self) -> None:
        check_ranges(self, {
            "kp1_per_s": (0.0, 1e3, False),
            "kp2_m_per_n": (0.0, 1.0, False),
            "shoulder_error_deadband_rad": (0.0, 0.5, False),
            "force_deadband_n": (0.0, 100.0, False),
            "nominal_shoulder_pitch_rad": ELBOW_BEND_LIMITS_RAD + (False,),
            "max_displacement_m": (0.0, 0.1, True),
        })
        lo, hi = _HAND_X_RANGE_M
        x0 = self.nominal_hand_x_m
        if x0 - self.max_displacement_m < lo or x0 + self.max_displacement_m > hi:
            raise ValueError(
                f"ArmComplianceParams: nominal hand x {x0:.4f} m ± max_displacement_m "
                f"{self.max_displacement_m:g} m must stay in the joint-limited range "
                f"[{lo:.4f}, {hi:.4f}] m")

    @functools.cached_property
    def nominal_hand_x_m(self) -> float:
        """x^h of the natural pose (m)."""
        return _hand_x(self.nominal_shoulder_pitch_rad)

    def replace(self, **changes: float) -> "ArmComplianceParams":
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class ArmComplianceState:
    """Accumulated feedback hand displacement ΣΔx^h (m) and the last shoulder command q_d (rad)."""

    feedback_disp_m: float
    shoulder_cmd_rad: float

    @classmethod
    def initial(cls, params: ArmComplianceParams) -> "ArmComplianceState":
        return cls(0.0, params.nominal_shoulder_pitch_rad)


@dataclass(frozen=True)
class ArmComplianceInputs:
    """Measured shoulder pitch q (rad, mean of L/R), observer force F_x (N, +x pulls the hands
    forward) and the at-rest error reference q_e^ref (rad, e.g. the load's gravity sag)."""

    shoulder_pitch_meas_rad: float
    force_x_n: float = 0.0
    shoulder_error_ref_rad: float = 0.0


@dataclass(frozen=True)
class ArmComplianceOutput:
    """New hand target and the joints realising it (Fig. 15 output).

    hand_x_m / hand_z_m: level hand in the shoulder frame (x forward, z up);
    hand_disp_m: x^h − x^h_nom; shoulder_pitch_rad (both arms); elbow_roll_{left,right}_rad;
    error_rad: e after the deadband; feedforward_disp_m: Δx_2^h; at_limit: hand at the edge
    of its operational space or joint range (compliance lost, §6.3).
    """

    hand_x_m: float
    hand_z_m: float
    hand_disp_m: float
    shoulder_pitch_rad: float
    elbow_roll_left_rad: float
    elbow_roll_right_rad: float
    error_rad: float
    feedforward_disp_m: float
    at_limit: bool


def arm_compliance_step(state: ArmComplianceState, inputs: ArmComplianceInputs,
                        params: ArmComplianceParams, dt_s: float,
                        ) -> tuple[ArmComplianceState, ArmComplianceOutput]:
    """One tick of the Fig. 15 loop; NaN or infinite inputs raise ``ValueError``."""
    dt = _check_dt(dt_s)
    q = _finite("inputs.shoulder_pitch_meas_rad", inputs.shoulder_pitch_meas_rad)
    f_x = _finite("inputs.force_x_n", inputs.force_x_n)
    q_e_ref = _finite("inputs.shoulder_error_ref_rad", inputs.shoulder_error_ref_rad)
    q_d = _finite("state.shoulder_cmd_rad", state.shoulder_cmd_rad)
    fb = _finite("state.feedback_disp_m", state.feedback_disp_m)

    e = deadband((q_d - q) - q_e_ref, params.shoulder_error_deadband_rad)
    lo, hi = ELBOW_BEND_LIMITS_RAD  # the level-hand pose has elbow bend = shoulder pitch
    q_moved = min(max(q_d - params.kp1_per_s * e * dt, lo), hi)
    step = _hand_x(q_moved) - _hand_x(q_d)                              # IK: Δq → Δx^h
    ff = params.kp2_m_per_n * deadband(f_x, params.force_deadband_n)    # Δx_2^h

    x_nom = params.nominal_hand_x_m
    lim = params.max_displacement_m
    # no wind-up, by clamping: the integrator moves the sum at most to ± lim and never away from
    # where it was against the step (a feedforward transient past the limit leaves it as it was)
    if step > 0.0:
        fb = min(fb + step, max(fb, lim - ff))
    elif step < 0.0:
        fb = max(fb + step, min(fb, -lim - ff))
    fb = min(max(fb, -lim), lim)
    disp = fb + ff
    at_limit = abs(disp) >= lim
    if at_limit:
        disp = math.copysign(lim, disp)
    hand_x = x_nom + disp
    theta = shoulder_from_hand(hand_x)
    out = frozen_from(ArmComplianceOutput, {
        "hand_x_m": hand_x, "hand_z_m": _hand_z(theta), "hand_disp_m": disp,
        "shoulder_pitch_rad": theta, "elbow_roll_left_rad": -theta, "elbow_roll_right_rad": theta,
        "error_rad": e, "feedforward_disp_m": ff, "at_limit": at_limit})
    return frozen_from(ArmComplianceState, {"feedback_disp_m": fb, "shoulder_cmd_rad": theta}), out
