"""Fall detection from what a NAO measures: torso tilt and its rate, the feet's load, the torso height.

A pure update over a small latched state, one call per sensor frame. A robot has *fallen* when
one of these holds for ``confirm_s`` without a break:

* **tilt**: the torso's tilt from the vertical, from the IMU's AngleX (roll) and AngleY (pitch),
  ``acos(cos roll · cos pitch)``, beyond ``tilt_limit_rad``;
* **topple**: a tilt beyond ``falling_tilt_rad`` that still grows faster than
  ``tilt_rate_limit_rad_s`` (the gyro's x, y norm) while the FSR total has dropped below
  ``fsr_loss_fraction`` of the robot's weight (the feet are leaving the floor);
* **height**: the torso (or CoM) height above the floor, where the backend knows it, below
  ``min_torso_height_m``.

The latch clears only once the robot is up again: tilt within ``upright_tilt_rad``, the FSRs
carrying at least ``upright_fsr_fraction`` of its weight and the height (if known) back above
the limit, all for ``clear_after_s`` — a robot stood up, or a simulation reset. The NAO's
sensors behind these (the IMU's angles and gyro, the FSRs, the sole-to-torso height) are in
docs/nao-facts.md; the thresholds' reasons and the margins measured against them in
docs/fall-detection.md.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from controller.frozen import frozen_from
from controller.params import check_ranges
from robots.backends.base import fsr_total_n


@dataclasses.dataclass(frozen=True)
class FallParams:
    """Thresholds of :func:`update`: angles in rad, rates in rad/s, heights in m, times in s,
    FSR fractions of the robot's weight."""

    tilt_limit_rad: float = 0.5
    falling_tilt_rad: float = 0.3
    tilt_rate_limit_rad_s: float = 1.0
    fsr_loss_fraction: float = 0.3
    min_torso_height_m: float = 0.20
    confirm_s: float = 0.02
    upright_tilt_rad: float = 0.2
    upright_fsr_fraction: float = 0.6
    clear_after_s: float = 1.0

    def __post_init__(self) -> None:
        check_ranges(self, {
            "tilt_limit_rad": (0.0, math.pi, True), "falling_tilt_rad": (0.0, math.pi, True),
            "tilt_rate_limit_rad_s": (0.0, 100.0, True), "fsr_loss_fraction": (0.0, 1.0, False),
            "min_torso_height_m": (0.0, 1.0, False), "confirm_s": (0.0, 1.0, False),
            "upright_tilt_rad": (0.0, math.pi, True), "upright_fsr_fraction": (0.0, 2.0, False),
            "clear_after_s": (0.0, 60.0, False)})
        if self.upright_tilt_rad >= self.falling_tilt_rad:
            raise ValueError("FallParams.upright_tilt_rad must be below falling_tilt_rad; got "
                             f"{self.upright_tilt_rad!r} >= {self.falling_tilt_rad!r}")


@dataclasses.dataclass(frozen=True)
class FallSample:
    """One sensor frame as the detector sees it (time s, IMU rad and rad/s, FSR N, height m)."""

    t_s: float
    imu_angles_rad: tuple[float, float]          # AngleX (roll), AngleY (pitch)
    gyro_rad_s: tuple[float, float, float]       # torso frame x, y, z
    fsr_total_n: float                           # all eight FSRs
    torso_height_m: float | None = None          # above the floor; None: not known


@dataclasses.dataclass(frozen=True)
class FallState:
    """The latch and its timers: ``fallen`` and why (``reason``), when it latched
    (``fell_at_s``), and since when a fall condition (``pending_s``) or the upright posture
    (``upright_s``) has held without a break (None: not now)."""

    fallen: bool = False
    reason: str = ""
    fell_at_s: float | None = None
    pending_s: float | None = None
    upright_s: float | None = None


def tilt_rad(imu_angles_rad: tuple[float, float]) -> float:
    """The torso's angle from the vertical (rad) for IMU roll and pitch (rad).

    Args:
        imu_angles_rad: AngleX (roll) and AngleY (pitch), rad.

    Returns:
        ``acos(cos roll · cos pitch)`` in [0, π].
    """
    roll, pitch = imu_angles_rad
    return math.acos(max(-1.0, min(1.0, math.cos(roll) * math.cos(pitch))))


def _check(s: FallSample, weight_n: float) -> None:
    if len(s.imu_angles_rad) != 2 or len(s.gyro_rad_s) != 3:
        raise ValueError("a FallSample needs 2 IMU angles and 3 gyro rates")
    total = s.t_s + sum(s.imu_angles_rad) + sum(s.gyro_rad_s) + s.fsr_total_n + weight_n + (
        0.0 if s.torso_height_m is None else s.torso_height_m)
    if not math.isfinite(total):          # a nan or inf anywhere makes the sum one
        raise ValueError(f"a FallSample must be finite; got {s!r}")
    if not weight_n > 0.0:
        raise ValueError(f"weight_n must be > 0; got {weight_n!r}")


def fall_condition(s: FallSample, p: FallParams, weight_n: float) -> str:
    """Which fall condition ``s`` meets now ("" for none), said with its values.

    Args:
        s: the sensor frame.
        p: the thresholds.
        weight_n: the robot's weight (N), the FSR fractions' unit.

    Returns:
        "tilt …", "topple …", "height …" or "".
    """
    tilt = tilt_rad(s.imu_angles_rad)
    rate = math.hypot(s.gyro_rad_s[0], s.gyro_rad_s[1])
    if tilt > p.tilt_limit_rad:
        return f"tilt {tilt:.2f} rad > {p.tilt_limit_rad:.2f} rad"
    if (tilt > p.falling_tilt_rad and rate > p.tilt_rate_limit_rad_s
            and s.fsr_total_n < p.fsr_loss_fraction * weight_n):
        return (f"topple: tilt {tilt:.2f} rad at {rate:.1f} rad/s, feet carry "
                f"{s.fsr_total_n:.0f} N of {weight_n:.0f} N")
    if s.torso_height_m is not None and s.torso_height_m < p.min_torso_height_m:
        return f"height {s.torso_height_m:.2f} m < {p.min_torso_height_m:.2f} m"
    return ""


def upright(s: FallSample, p: FallParams, weight_n: float) -> bool:
    """True when ``s`` is a robot standing on its feet (the posture that clears a fall)."""
    return (tilt_rad(s.imu_angles_rad) <= p.upright_tilt_rad
            and s.fsr_total_n >= p.upright_fsr_fraction * weight_n
            and (s.torso_height_m is None or s.torso_height_m >= p.min_torso_height_m))


def update(state: FallState, s: FallSample, p: FallParams, weight_n: float) -> FallState:
    """The fall latch after sensor frame ``s``.

    Args:
        state: the latch after the previous frame (``FallState()`` at start).
        s: this frame (finite; its ``t_s`` not before the previous one's).
        p: the thresholds.
        weight_n: the robot's weight (N).

    Returns:
        The new state; ``fallen`` turns True once a condition held for ``p.confirm_s`` and
        False once the robot was upright for ``p.clear_after_s``.

    Raises:
        ValueError: a non-finite or ill-shaped sample, or a non-positive weight (the state
        is then unchanged: it is immutable).
    """
    _check(s, weight_n)
    if not state.fallen:
        why = fall_condition(s, p, weight_n)
        if not why:
            return state if state.pending_s is None else FallState()
        since = s.t_s if state.pending_s is None else state.pending_s
        if s.t_s - since + 1e-9 < p.confirm_s:
            return FallState(pending_s=since)
        return FallState(fallen=True, reason=f"fall: {why}", fell_at_s=s.t_s)
    if not upright(s, p, weight_n):
        return dataclasses.replace(state, upright_s=None)
    since = s.t_s if state.upright_s is None else state.upright_s
    if s.t_s - since + 1e-9 < p.clear_after_s:
        return dataclasses.replace(state, upright_s=since)
    return FallState()


def sample_of(t_s: float, imu_angles_rad: np.ndarray, gyro_rad_s: np.ndarray,
              fsr_n: np.ndarray, torso_xyz_m: np.ndarray | None) -> FallSample:
    """A :class:`FallSample` from a sensor frame's arrays (rad, rad/s, the 8 FSRs in N, the
    torso's world position in m or None)."""
    imu = np.asarray(imu_angles_rad, dtype=float).tolist()
    gyro = np.asarray(gyro_rad_s, dtype=float).tolist()
    return frozen_from(FallSample, {
        "t_s": float(t_s), "imu_angles_rad": (imu[0], imu[1]),
        "gyro_rad_s": (gyro[0], gyro[1], gyro[2]), "fsr_total_n": fsr_total_n(fsr_n),
        "torso_height_m": None if torso_xyz_m is None else float(torso_xyz_m[2])})
