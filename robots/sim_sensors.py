"""The NAO's sensors in the simulator, from the truth and a seeded RNG.

12-bit joint encoders (one count = 2π/4096 rad, §7), FSR centre of pressure per foot (eight
FSRs, four per sole, give each foot's CoP), IMU torso angles, and the force observer of [13]
(§8.2.1–8.2.2): the hand force with noise and a bias (the paper reads 6 N for 5.54 N).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import msgspec
import numba as nb
import numpy as np

from controller.params import check_ranges
from robots.sim_physics import polygon_distance

ENCODER_COUNT_RAD = 2.0 * math.pi / 4096.0


@dataclass(frozen=True)
class SensorParams:
    """Noise levels (1σ) and biases. ``encoder_noise_counts``: extra Gaussian counts before
    quantisation; ``fsr_noise_m``: per-foot CoP noise; ``imu_noise_rad`` / ``imu_bias_rad``;
    ``force_noise_n`` and ``force_bias_n`` (x, y, z; z is the downward load, §8.2.2)."""

    encoder_noise_counts: float = 0.0
    fsr_noise_m: float = 0.003
    imu_noise_rad: float = 0.005
    imu_bias_rad: tuple[float, float] = (0.0, 0.0)
    force_noise_n: float = 0.3
    force_bias_n: tuple[float, float, float] = (0.2, 0.0, 0.46)
    seed: int = 0

    def __post_init__(self) -> None:
        check_ranges(self, {"encoder_noise_counts": (0.0, 100.0, False),
                         "fsr_noise_m": (0.0, 0.1, False),
                         "imu_noise_rad": (0.0, 1.0, False),
                         "force_noise_n": (0.0, 100.0, False)})
        for name, n in (("imu_bias_rad", 2), ("force_bias_n", 3)):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (n,) or not np.all(np.isfinite(v)):
                raise ValueError(f"SensorParams.{name} must be {n} finite numbers")

    def replace(self, **changes: object) -> "SensorParams":
        return dataclasses.replace(self, **changes)


def quantize_encoder(q_rad: np.ndarray) -> np.ndarray:
    """Round joint angles to whole 12-bit encoder counts (rad; half counts to even, as
    ``np.round``)."""
    return np.rint(np.asarray(q_rad, dtype=float) / ENCODER_COUNT_RAD) * ENCODER_COUNT_RAD


def sole_centres(soles: list[np.ndarray | None]) -> np.ndarray:
    """The centre x, y (m) of each sole (left, right): its corners' mean, nan in the air."""
    out = np.full((2, 2), np.nan)
    for i in (0, 1):
        if soles[i] is not None:
            out[i] = soles[i].mean(axis=0)
    return out


@nb.njit(cache=True, nogil=True)
def fsr_pass(zmp: np.ndarray, soles: np.ndarray, centres: np.ndarray,
             noise: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The FSRs' per-foot CoPs (2, 2) and the ZMP (2,) they imply (m, world) for the true ZMP.

    The ZMP is split over the soles in contact (lever rule between their ``centres``, (2, 2),
    nan for a sole in the air) and each foot's CoP clipped to its sole (``soles`` (2, 4, 2)
    corners): a CoP cannot leave the foot, the ZMP can (tipping). ``noise`` (2, 2) is added to
    the CoPs (nan in the air); the measured ZMP is their weighted sum, nan with no foot down.
    """
    zx, zy = zmp[0], zmp[1]
    on = (not np.isnan(centres[0, 0]), not np.isnan(centres[1, 0]))
    w = np.zeros(2)
    if on[0] and on[1]:
        ax, ay, bx, by = centres[0, 0], centres[0, 1], centres[1, 0], centres[1, 1]
        ex, ey = bx - ax, by - ay
        t = ((zx - ax) * ex + (zy - ay) * ey) / max(ex * ex + ey * ey, 1e-12)
        t = min(max(t, 0.0), 1.0)
        w[0], w[1] = 1.0 - t, t
    elif on[0] or on[1]:
        w[0 if on[0] else 1] = 1.0
    cop = np.full((2, 2), np.nan)
    if not (on[0] or on[1]):
        return cop + noise, np.full(2, np.nan)
    mx, my = 0.0, 0.0
    for i in range(2):
        if on[i]:
            mx += w[i] * centres[i, 0]
            my += w[i] * centres[i, 1]
    for i in range(2):
        if on[i]:
            _, cop[i, 0], cop[i, 1] = polygon_distance(soles[i], centres[i, 0] + zx - mx,
                                                       centres[i, 1] + zy - my)
    cop = cop + noise
    n, sx, sy = 0, 0.0, 0.0
    for i in range(2):
        if w[i] > 0.0:
            px, py = w[i] * cop[i, 0], w[i] * cop[i, 1]
            sx, sy = (px, py) if n == 0 else (sx + px, sy + py)
            n += 1
    return cop, np.array([sx, sy])


@dataclass
class SensorModel:
    """Draws every measurement from one seeded generator per robot (reproducible runs)."""

    params: SensorParams = field(default_factory=SensorParams)
    robot: int = 0

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng([self.params.seed, self.robot])
        self._bias_of: SensorParams | None = None     # the params _bias was made of
        self._bias = np.zeros(3)

    def encoders(self, q_rad: np.ndarray) -> np.ndarray:
        q = np.asarray(q_rad, dtype=float)
        if self.params.encoder_noise_counts > 0.0:
            q = q + self.rng.normal(0.0, self.params.encoder_noise_counts * ENCODER_COUNT_RAD,
                                    q.shape)
        return quantize_encoder(q)

    def fsr(self, zmp: np.ndarray, soles: np.ndarray, centres: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
        """Measured per-foot CoPs (2, 2) and the measured ZMP (2,) they imply for the true
        ``zmp`` (:func:`fsr_pass` of the soles and their centres)."""
        noise = self.rng.normal(0.0, self.params.fsr_noise_m, (2, 2)) \
            if self.params.fsr_noise_m > 0.0 else np.zeros((2, 2))
        return fsr_pass(zmp, soles, centres, noise)

    def imu(self, roll_pitch_yaw_rad: np.ndarray | tuple[float, float, float]) -> np.ndarray:
        """The IMU's angles (3,) rad for the true ones (roll, pitch, yaw), biased and noisy."""
        rpy = roll_pitch_yaw_rad
        (roll, pitch, yaw), (b_roll, b_pitch) = (
            map(float, rpy) if type(rpy) is tuple else np.asarray(rpy, dtype=float).tolist(),
            self.params.imu_bias_rad)
        out = np.array([roll + b_roll, pitch + b_pitch, yaw])
        if self.params.imu_noise_rad > 0.0:
            out += self.rng.normal(0.0, self.params.imu_noise_rad, 3)
        return out

    def force_observer(self, hand_force_n: np.ndarray) -> np.ndarray:
        """The force observer's estimate (3,) N of the true hand force: biased and noisy."""
        if self._bias_of is not self.params:          # the bias as an array, per params
            self._bias_of, self._bias = self.params, np.asarray(self.params.force_bias_n)
        out = np.asarray(hand_force_n, dtype=float) + self._bias
        if self.params.force_noise_n > 0.0:
            out = out + self.rng.normal(0.0, self.params.force_noise_n, 3)
        return out

    def reseed(self, seed: int) -> None:
        """Restart the generator from ``seed`` (a sweep's run seed; the robot index is kept)."""
        self.rng = np.random.default_rng([int(seed), self.robot])


@dataclass(frozen=True)
class StateNoise:
    """Extra noise and latency on what a robot side reports (any plant, on the wire state):
    ``encoder_noise_counts`` Gaussian counts (1σ) on every joint before re-quantisation to
    12 bits, ``force_noise_n`` (1σ, N) on the downward hand force (eq. 29's F_z) and
    ``latency_s``, how much older (s) the state the server receives is than the robot's."""

    encoder_noise_counts: float = 0.0
    force_noise_n: float = 0.0
    latency_s: float = 0.0

    def __post_init__(self) -> None:
        check_ranges(self, {"encoder_noise_counts": (0.0, 100.0, False),
                         "force_noise_n": (0.0, 100.0, False),
                         "latency_s": (0.0, 1.0, False)})

    @property
    def noisy(self) -> bool:
        return self.encoder_noise_counts > 0.0 or self.force_noise_n > 0.0


def noisy_state(state, noise: StateNoise, rng: np.random.Generator):
    """``state`` (a ``robots.wire.schemas.RobotState``) with ``noise``'s encoder and force noise
    drawn from ``rng``; the same object when ``noise`` adds none.

    Args:
        state: what the robot side reported (joints in rad, forces in N).
        noise: the levels (counts, N).
        rng: the run's generator.

    Returns:
        A new RobotState (joints quantised to whole counts; fields the noise does not touch,
        and a None hand force, unchanged).
    """
    if not noise.noisy:
        return state
    changes: dict[str, object] = {}
    if noise.encoder_noise_counts > 0.0:
        q = np.asarray(state.joint_pos_rad, dtype=float)
        q = q + rng.normal(0.0, noise.encoder_noise_counts * ENCODER_COUNT_RAD, q.shape)
        changes["joint_pos_rad"] = quantize_encoder(q).tolist()
    if noise.force_noise_n > 0.0 and state.hand_force_z_n is not None:
        changes["hand_force_z_n"] = float(state.hand_force_z_n + rng.normal(0.0, noise.force_noise_n))
    return msgspec.structs.replace(state, **changes)
