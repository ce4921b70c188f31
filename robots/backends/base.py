"""The one small interface every robot backend implements (mock, LoLA, NAOqi).

A backend reads one :class:`SensorFrame` per robot cycle and sends 25 joint targets and
stiffnesses in LoLA order. :meth:`Backend.send` checks sizes and finiteness right before the
backend's own ``_write``, so no non-finite value can ever reach a robot.
"""

from __future__ import annotations

import abc
import dataclasses
import math
import time
from collections.abc import Sequence

import numpy as np

from controller.compiled import kernel
from robots.bridge_kernels import SEND_NON_FINITE, SEND_STIFFNESS, send_fault
from robots.nao_joints import N_JOINTS

# FSR positions (x, y) in m in each ankle frame, order FrontLeft, FrontRight, RearLeft, RearRight
FSR_POS_LEFT_M = np.array([[0.07025, 0.0299], [0.07025, -0.0231],
                           [-0.03025, 0.0299], [-0.02965, -0.0191]])
FSR_POS_RIGHT_M = np.array([[0.07025, 0.0231], [0.07025, -0.0299],
                            [-0.03025, 0.0191], [-0.02965, -0.0299]])
MIN_FOOT_FORCE_N = 1.0       # below this total a foot's CoP is undefined


def all_finite(values: list[float]) -> bool:
    """Whether every one of ``values`` is finite: their sum is when they all are (a sum that
    overflows, or holds a NaN or inf, is checked element by element)."""
    return math.isfinite(sum(values)) or all(map(math.isfinite, values))


class BackendError(Exception):
    """The robot end failed (connection lost, timeout, bad frame, refused value)."""


class NonFiniteTarget(BackendError):
    """A joint target or stiffness to send was not finite: nothing was sent."""


@dataclasses.dataclass
class SensorFrame:
    """One robot cycle of sensors. Arrays are float64 numpy; joints in LoLA order."""
    stamp_s: float                         # time.monotonic() at receipt
    joint_pos_rad: np.ndarray              # (25,)
    joint_stiffness: np.ndarray            # (25,) 0..1
    fsr_n: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(8))  # L FL FR RL RR, R …
    imu_angles_rad: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
    gyro_rad_s: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    accel_m_s2: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    battery: float = 1.0                   # charge 0..1
    com_pos_m: np.ndarray | None = None    # (2,) world x, y, if the backend knows it
    com_vel_m_s: np.ndarray | None = None  # (2,)
    torso_xyz_m: np.ndarray | None = None  # (3,) world
    torso_rpy_rad: np.ndarray | None = None  # (3,)
    walking: bool = False
    hand_force_n: np.ndarray | None = None  # (3,) the object's force on the hands, own torso
    #                                         frame (x forward, z up), if the backend measures it
    world_epoch: int = 0                   # how often the robot's world was reset (a simulator's
    #                                         Reset simulation; 0 on a real robot)


def cop_from_fsr(fsr_n: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None, float, float]:
    """Centre of pressure of each foot in its ankle frame (m) from the 8 FSR forces (N).

    Returns ``(cop_left, cop_right, force_left_n, force_right_n)``; a CoP is None when its foot
    carries less than :data:`MIN_FOOT_FORCE_N` (:func:`cop_floats`' as arrays).
    """
    return cop_arrays(cop_floats(fsr_n))


def cop_arrays(cops: tuple) -> tuple[np.ndarray | None, np.ndarray | None, float, float]:
    """:func:`cop_floats`' answer with its CoPs as arrays (:func:`cop_from_fsr`'s)."""
    cop_l, cop_r, left, right = cops
    return (None if cop_l is None else np.array(cop_l), None if cop_r is None else np.array(cop_r),
            left, right)


def cop_floats(fsr_n: np.ndarray, reading: tuple | None = None
               ) -> tuple[tuple[float, float] | None, tuple[float, float] | None, float, float]:
    """:func:`cop_from_fsr` on Python floats, each CoP an (x, y) tuple (:func:`fsr_reading`'s;
    ``reading``: ``fsr_reading(fsr_n)`` if the caller has it)."""
    _, left, right, lx, ly, rx, ry, _ = fsr_reading(fsr_n) if reading is None else reading
    return ((lx, ly) if left >= MIN_FOOT_FORCE_N else None,
            (rx, ry) if right >= MIN_FOOT_FORCE_N else None, left, right)


_F64 = np.dtype(np.float64)


def _eight_floats(a: object) -> bool:
    """Whether ``a`` is an array of 8 contiguous float64 values (:func:`fsr_sums`' argument)."""
    return type(a) is np.ndarray and a.shape == (8,) and a.dtype == _F64 and a.flags.c_contiguous


def fsr_reading(fsr_n: np.ndarray) -> tuple[float, float, float, float, float, float, float,
                                            bool]:
    """:func:`fsr_sums` of the first eight of ``fsr_n`` (N; ValueError if there are fewer)."""
    if _eight_floats(fsr_n):
        return fsr_sums(fsr_n)
    f = np.ascontiguousarray(np.asarray(fsr_n, dtype=float)[:8])
    if f.shape != (8,):
        raise ValueError(f"need the 8 FSR forces; got shape {f.shape}")
    return fsr_sums(f)


@kernel()
def _at_least_zero(v: float) -> float:
    """``np.maximum(v, 0.0)``: a NaN kept, −0.0 made 0.0."""
    return v if v > 0.0 or v != v else 0.0


@kernel()
def _cop_axis(a: float, b: float, c: float, d: float, total: float, pos: np.ndarray,
              axis: int) -> float:
    """``np.array([a, b, c, d]) @ pos[:, axis] / total`` of one foot's four forces (N) and
    their FSR positions ``pos`` (4 × [x, y], m): numpy's pairwise sums of the products."""
    return ((a * pos[0, axis] + b * pos[1, axis]) + (c * pos[2, axis] + d * pos[3, axis])) / total


@kernel("Tuple((f8, f8, f8, f8, f8, f8, f8, b1))(f8[::1])")
def fsr_sums(f: np.ndarray) -> tuple[float, float, float, float, float, float, float, bool]:
    """The eight FSR forces ``f`` (N; left FL FR RL RR, right …) clipped at 0 as
    ``np.maximum(f, 0.0)``, summed as numpy sums them.

    Returns:
        Their total (numpy's pairwise order: its unrolled block of eight), the left and right
        foot's (four in order, as ``f[:4].sum()``), each foot's CoP x, y in its ankle frame
        (m; :func:`cop_from_fsr`'s, 0.0 when the foot carries less than
        :data:`MIN_FOOT_FORCE_N`), and whether all eight readings are finite.
    """
    a, b, c, d = (_at_least_zero(f[0]), _at_least_zero(f[1]), _at_least_zero(f[2]),
                  _at_least_zero(f[3]))
    e, g, h, i = (_at_least_zero(f[4]), _at_least_zero(f[5]), _at_least_zero(f[6]),
                  _at_least_zero(f[7]))
    finite = True
    for j in range(8):
        finite = finite and math.isfinite(f[j])
    left, right = a + b + c + d, e + g + h + i
    lx = ly = rx = ry = 0.0
    if left >= MIN_FOOT_FORCE_N:
        lx, ly = (_cop_axis(a, b, c, d, left, FSR_POS_LEFT_M, 0),
                  _cop_axis(a, b, c, d, left, FSR_POS_LEFT_M, 1))
    if right >= MIN_FOOT_FORCE_N:
        rx, ry = (_cop_axis(e, g, h, i, right, FSR_POS_RIGHT_M, 0),
                  _cop_axis(e, g, h, i, right, FSR_POS_RIGHT_M, 1))
    return ((a + b) + (c + d)) + ((e + g) + (h + i)), left, right, lx, ly, rx, ry, finite


def fsr_total_n(fsr_n: np.ndarray) -> float:
    """The FSRs' total force (N), negative readings as 0: ``np.clip(fsr_n, 0, None).sum()``
    (eight contiguous float64 readings: :func:`fsr_sums`' total)."""
    if _eight_floats(fsr_n):
        return fsr_sums(fsr_n)[0]
    return float(np.add.reduce(np.maximum(fsr_n, 0.0)))


@dataclasses.dataclass(frozen=True)
class BackendCapabilities:
    """What a robot end can do, for the bridge to choose its path by (never by name).

    ``walk_engine``: it walks itself at a velocity or along footsteps (ALMotion, the mock).
    ``compliant_grasp``: the hands hold the object through springs that already are the arm
    compliance of eq. 1 — a com command's ``hand_offset_m`` is then not applied (it would count
    the compliance twice). ``own_motion``: it turns a com command's CoM reference and footsteps
    into the robot's motion itself (the kinematic simulator's own IK): no walker, its joint
    targets are not reported (they are not what moves it)."""
    walk_engine: bool = False
    compliant_grasp: bool = False
    own_motion: bool = False


class CyclePacer:
    """Paces a backend's reads at ``rate_hz`` on the monotonic clock: :meth:`wait` sleeps until
    the next cycle (at most ``timeout_s``); a late cycle starts the schedule anew (no catching
    up with a burst of reads)."""

    def __init__(self, rate_hz: float) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0; got {rate_hz!r}")
        self.period_s = 1.0 / rate_hz
        self._next = time.monotonic()

    def reset(self) -> None:
        """Start the schedule now (at open)."""
        self._next = time.monotonic()

    def wait(self, timeout_s: float) -> None:
        self._next += self.period_s
        now = time.monotonic()
        if self._next > now:
            time.sleep(min(self._next - now, timeout_s))
        else:
            self._next = now


class Backend(abc.ABC):
    """A robot end. Subclasses set ``name``, ``rate_hz`` and ``capabilities``; one whose
    ``_write`` takes the checked float64 arrays rather than lists sets ``writes_arrays``."""

    name: str = "base"
    rate_hz: float = 83.3
    capabilities: BackendCapabilities = BackendCapabilities()
    writes_arrays: bool = False

    @abc.abstractmethod
    def open(self) -> None:
        """Connect to the robot end (raises BackendError)."""

    @abc.abstractmethod
    def close(self) -> None:
        """Disconnect; never raises."""

    @abc.abstractmethod
    def read(self, timeout_s: float) -> SensorFrame:
        """Block until the next robot cycle's sensors (at most ``timeout_s``; BackendError)."""

    @abc.abstractmethod
    def _write(self, positions: list[float], stiffness: list[float]) -> None:
        """Send checked joint targets (rad) and stiffnesses (0..1), LoLA order (lists, or the
        float64 arrays with ``writes_arrays``)."""

    def send(self, positions: Sequence[float] | np.ndarray,
             stiffness: Sequence[float] | np.ndarray) -> None:
        """Check sizes and finiteness, then send. Raises BackendError and sends nothing if a
        value is non-finite (:class:`NonFiniteTarget`) or a stiffness is outside 0..1."""
        pos = np.ascontiguousarray(positions, dtype=float)
        stiff = np.ascontiguousarray(stiffness, dtype=float)
        if pos.shape != (N_JOINTS,) or stiff.shape != (N_JOINTS,):
            raise BackendError(f"need {N_JOINTS} positions and stiffnesses")
        fault = send_fault(pos, stiff)
        if fault == SEND_NON_FINITE:
            raise NonFiniteTarget("refusing to send a non-finite value")
        if fault == SEND_STIFFNESS:
            raise BackendError("stiffness outside 0..1")
        if self.writes_arrays:
            self._write(pos, stiff)
        else:
            self._write(pos.tolist(), stiff.tolist())

    def walk(self, vx_m_s: float, vy_m_s: float, wz_rad_s: float) -> None:
        """Walk at a velocity with the robot's own engine (only with ``walk_engine``)."""
        raise BackendError(f"backend {self.name} has no walk engine")

    def stop_walk(self) -> None:
        """Stop walking in place; a no-op without a walk engine. May raise BackendError."""

    def footsteps(self, steps: Sequence[object]) -> None:
        """Hand planned footsteps to the robot's walk engine (default: not supported)."""
        raise BackendError(f"backend {self.name} does not take footsteps")

    def anchor_com(self, pos_m: Sequence[float]) -> None:
        """A com walk starts on this CoM reference (x, y, m; ``own_motion`` backends): the
        robot's odometry is re-anchored on it where the robot stands, as a walker anchors on
        its first command (default: nothing to do)."""

    def set_com_ref(self, pos_m: Sequence[float], vel_m_s: Sequence[float]) -> None:
        """A CoM reference (world x, y); only the mock uses it (it tracks it perfectly)."""

    def motion(self, steps: Sequence[object] | None, pos_m: Sequence[float] | None,
               vel_m_s: Sequence[float] | None) -> None:
        """One com command's motion: its footsteps (``steps``, None: none given), then its CoM
        reference (world x, y, m and m/s; None: none). A backend that takes both at once (the
        simulator: one command) overrides it; this one calls :meth:`footsteps` and
        :meth:`set_com_ref` in turn."""
        if steps is not None:
            self.footsteps(steps)
        if pos_m is not None and vel_m_s is not None:
            self.set_com_ref(pos_m, vel_m_s)
