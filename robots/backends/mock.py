"""A mock robot whose state tracks commands perfectly (for tests and dry runs).

Measured joints and stiffnesses equal the last ones sent; a walk velocity integrates the torso
pose in the world; a CoM reference is reported back as the measured CoM.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Sequence

import numpy as np

from robots.backends.base import Backend, BackendCapabilities, BackendError, CyclePacer, SensorFrame
from robots.nao_joints import N_JOINTS

NAO_MASS_KG = 5.3
STAND_POSE_RAD = np.array([
    0.0, 0.0, 1.4, 0.2, -1.4, -0.5, 0.0, 0.0, 0.0, -0.45, 0.9, -0.45, 0.0,
    0.0, -0.45, 0.9, -0.45, 0.0, 1.4, -0.2, 1.4, 0.5, 0.0, 0.3, 0.3])


class MockBackend(Backend):
    """Perfect tracking at ``rate_hz``; ``writes`` keeps the last 10 000 sends (positions,
    stiffness) for tests. ``fail_reads`` set True makes :meth:`read` raise (lost robot)."""

    name = "mock"
    capabilities = BackendCapabilities(walk_engine=True)

    def __init__(self, rate_hz: float = 83.3, start_pose: Sequence[float] | None = None) -> None:
        self.rate_hz = rate_hz
        self._lock = threading.Lock()
        self._q = np.array(start_pose if start_pose is not None else STAND_POSE_RAD, dtype=float)
        self._stiff = np.full(N_JOINTS, 0.8)
        self._pose = np.zeros(3)            # torso x m, y m, yaw rad in the world
        self._vel = np.zeros(3)             # commanded vx, vy (robot frame, m/s), wz rad/s
        self._com_ref: tuple[np.ndarray, np.ndarray] | None = None
        self._pacer = CyclePacer(rate_hz)
        self._last_t: float | None = None
        self.writes: deque[tuple[list[float], list[float]]] = deque(maxlen=10_000)
        self.walk_calls: list[tuple[float, float, float]] = []
        self.stop_walk_calls = 0
        self.footstep_calls: list[list[object]] = []
        self.is_open = False
        self.fail_reads = False

    def open(self) -> None:
        self.is_open = True
        self._pacer.reset()

    def close(self) -> None:
        self.is_open = False

    def read(self, timeout_s: float) -> SensorFrame:
        if not self.is_open or self.fail_reads:
            raise BackendError("mock robot is not connected")
        self._pacer.wait(timeout_s)
        now = time.monotonic()
        with self._lock:
            dt = 0.0 if self._last_t is None else now - self._last_t
            self._last_t = now
            yaw = self._pose[2]
            c, s = math.cos(yaw), math.sin(yaw)
            vw = np.array([c * self._vel[0] - s * self._vel[1], s * self._vel[0] + c * self._vel[1]])
            self._pose[:2] += vw * dt
            self._pose[2] = math.remainder(self._pose[2] + self._vel[2] * dt, 2 * math.pi)
            if self._com_ref is not None:
                com, com_vel = self._com_ref[0].copy(), self._com_ref[1].copy()
            else:
                com, com_vel = self._pose[:2].copy(), vw
            return SensorFrame(
                stamp_s=now, joint_pos_rad=self._q.copy(), joint_stiffness=self._stiff.copy(),
                fsr_n=np.full(8, NAO_MASS_KG * 9.81 / 8), com_pos_m=com, com_vel_m_s=com_vel,
                torso_xyz_m=np.array([self._pose[0], self._pose[1], 0.333]),
                torso_rpy_rad=np.array([0.0, 0.0, self._pose[2]]),
                walking=bool(np.any(self._vel != 0.0)))

    def _write(self, positions: list[float], stiffness: list[float]) -> None:
        with self._lock:
            self._q = np.array(positions)
            self._stiff = np.array(stiffness)
            self.writes.append((positions, stiffness))

    def walk(self, vx_m_s: float, vy_m_s: float, wz_rad_s: float) -> None:
        with self._lock:
            self._vel = np.array([vx_m_s, vy_m_s, wz_rad_s], dtype=float)
            self.walk_calls.append((vx_m_s, vy_m_s, wz_rad_s))

    def stop_walk(self) -> None:
        with self._lock:
            self._vel = np.zeros(3)
            self.stop_walk_calls += 1

    def footsteps(self, steps: Sequence[object]) -> None:
        self.footstep_calls.append(list(steps))

    def set_com_ref(self, pos_m: Sequence[float], vel_m_s: Sequence[float]) -> None:
        with self._lock:
            self._com_ref = (np.array(pos_m, dtype=float), np.array(vel_m_s, dtype=float))
