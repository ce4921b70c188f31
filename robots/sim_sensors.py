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
import numpy as np

from controller.compiled import kernel
from controller.params import check_ranges
from robots.sim_physics import polygon_distance

ENCODER_COUNT_RAD = 2.0 * math.pi / 4096.0
_NO_DRAWS = np.empty(0)
_AHEAD = 64               # measurements' worth of draws a SensorModel takes from its generator at once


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


@kernel()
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


@kernel("Tuple((f8[:, ::1], f8[::1], f8[::1], f8[::1], f8[::1]))(f8[::1], f8[:, :, ::1], f8[:, ::1], "
        "Array(f8, 1, 'C', readonly=True), f8[::1], f8[::1], b1, f8, f8[::1], f8[::1], f8[::1])")
def measure_pass(zmp: np.ndarray, soles: np.ndarray, centres: np.ndarray, z: np.ndarray,
                 noise: np.ndarray, q: np.ndarray, encode: bool, yaw: float,
                 imu_bias: np.ndarray, force_true: np.ndarray, force_bias: np.ndarray):
    """One robot's measurements of one tick from standard normal draws ``z``, taken in turn
    (numpy's ``normal(0, σ)`` is 0 + σ z) by the FSRs (4), the encoders (25), the IMU (3) and
    the force observer (3) whose 1σ in ``noise`` (m, rad, rad, N) is positive.

    Args:
        zmp, soles, centres: as :func:`fsr_pass`'s.
        q: the joints (rad); ``encode``: quantise them even without encoder noise.
        yaw: the torso's heading (rad; roll and pitch are 0); ``imu_bias`` (2,) rad.
        force_true, force_bias: the true hand force and the observer's bias (3,) N.

    Returns:
        The CoPs (2, 2) and the ZMP (2,) m, the encoders (25,) rad (``q`` itself when neither
        noisy nor ``encode``), the IMU's angles (3,) rad and the force estimate (3,) N.
    """
    k = 0
    cop_noise = np.zeros((2, 2))
    if noise[0] > 0.0:
        for i in range(4):
            cop_noise[i // 2, i % 2] = 0.0 + noise[0] * z[k]
            k += 1
    cop, zmp_meas = fsr_pass(zmp, soles, centres, cop_noise)
    q_meas = q
    if noise[1] > 0.0:
        q_noisy = np.empty(q.shape[0])
        for j in range(q.shape[0]):
            q_noisy[j] = q[j] + (0.0 + noise[1] * z[k])
            k += 1
        q_meas = np.rint(q_noisy / ENCODER_COUNT_RAD) * ENCODER_COUNT_RAD
    elif encode:
        q_meas = np.rint(q / ENCODER_COUNT_RAD) * ENCODER_COUNT_RAD
    imu = np.array([0.0 + imu_bias[0], 0.0 + imu_bias[1], yaw])
    if noise[2] > 0.0:
        for j in range(3):
            imu[j] += 0.0 + noise[2] * z[k]
            k += 1
    force = force_true + force_bias
    if noise[3] > 0.0:
        for j in range(3):
            force[j] += 0.0 + noise[3] * z[k]
            k += 1
    return cop, zmp_meas, q_meas, imu, force


@dataclass
class SensorModel:
    """Draws every measurement from one seeded generator per robot (reproducible runs)."""

    params: SensorParams = field(default_factory=SensorParams)
    robot: int = 0

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng([self.params.seed, self.robot])
        self._consts_of: SensorParams | None = None   # the params _consts were made of
        self._consts: tuple = ()
        self._ahead, self._next = _NO_DRAWS, 0        # draws taken ahead, the next one's index

    def _normals(self, n: int) -> np.ndarray:
        """The generator's next ``n`` standard normal draws (a read-only view): taken
        :data:`_AHEAD` measurements' worth at a time, the stream ``standard_normal(n)`` gives
        call after call."""
        i = self._next
        if i + n > len(self._ahead):
            self._ahead = np.concatenate([self._ahead[i:], self.rng.standard_normal(_AHEAD * n)])
            self._ahead.flags.writeable = False
            i = 0
        self._next = i + n
        return self._ahead[i:i + n]

    def measure(self, zmp: np.ndarray, soles: np.ndarray, centres: np.ndarray, q: np.ndarray,
                q_kept: np.ndarray | None, yaw: float, force_true: np.ndarray
                ) -> tuple[np.ndarray, ...]:
        """:func:`measure_pass` with this model's noise, biases and generator (one draw for
        the tick's noise, the FSRs', the encoders', the IMU's and the force observer's in turn,
        as four draws of ``normal`` would). ``q_kept``: the encoders of these very joints, if
        the caller kept them: they are given again while the encoders draw no noise."""
        p = self.params
        if self._consts_of is not p:
            sigma = (p.fsr_noise_m, p.encoder_noise_counts * ENCODER_COUNT_RAD, p.imu_noise_rad,
                     p.force_noise_n)
            self._consts_of, self._consts = p, (
                np.array(sigma), np.asarray(p.imu_bias_rad, dtype=float),
                np.asarray(p.force_bias_n, dtype=float),
                sum(n for n, v in zip((4, len(q), 3, 3), sigma) if v > 0.0))
        noise, imu_bias, force_bias, draws = self._consts
        z = self._normals(draws) if draws else _NO_DRAWS
        keep = q_kept is not None and not p.encoder_noise_counts > 0.0
        cop, zmp_meas, q_meas, imu, force = measure_pass(
            zmp, soles, centres, z, noise, q, not keep, yaw, imu_bias, force_true, force_bias)
        return cop, zmp_meas, q_kept if keep else q_meas, imu, force

    def reseed(self, seed: int) -> None:
        """Restart the generator from ``seed`` (a sweep's run seed; the robot index is kept)."""
        self.rng = np.random.default_rng([int(seed), self.robot])
        self._ahead, self._next = _NO_DRAWS, 0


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
