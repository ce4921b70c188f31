"""The physics pair as a bridge backend, exactly like a real NAO: it has joints, the bridge's
:class:`~robots.com_walker.ComWalker` turns com commands into joint targets, and
:meth:`MujocoBackend._write` sets the actuators' targets and torque limits. One
:class:`~robots.backends.sim.SimClock` steps the shared :class:`~robots.physics.pair.PhysicsPair`
(in real time on its thread, or in lockstep by ``step_once``), one backend per robot reads it.

Sensors: 12-bit encoders, the eight FSRs (each sole's contact force split over the NAO's FSR
positions so that their centre is the sole's contact CoP), IMU roll/pitch and gyro, the hands'
force. The CoM and torso pose are the physics' truth (as the kinematic simulator's backend
reports its own), which no real NAO gives.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from controller.compiled import kernel
from robots.backends.base import FSR_POS_LEFT_M, FSR_POS_RIGHT_M, BackendCapabilities, SensorFrame
from robots.backends.sim import ClockedBackend, SimClock, _split_matrix, split_into
from robots.physics.pair import PhysicsPair, PhysicsSnapshot


def robot_frame(snap: PhysicsSnapshot, i: int, stiffness: np.ndarray,
                stamp_s: float) -> SensorFrame:
    """Robot ``i``'s (0 or 1) sensor frame from a physics snapshot (its arrays views of one
    buffer of its own: nothing shared with the snapshot or another frame)."""
    r = snap.robots[i]
    fsr, hand, v = _frame_pass(r.foot_cop_m, r.sole_pose, r.foot_force_n, r.torso_in_world,
                               r.hand_force_n, _SPLITS, r.encoders_rad, stiffness, r.rpy_rad,
                               r.gyro_rad_s, r.com_m, r.com_vel_m_s)
    return SensorFrame(
        stamp_s=stamp_s, joint_pos_rad=v[:25], joint_stiffness=v[25:50], fsr_n=fsr,
        imu_angles_rad=v[50:52], gyro_rad_s=v[52:55], com_pos_m=v[55:57],
        com_vel_m_s=v[57:59], torso_xyz_m=v[59:62], torso_rpy_rad=v[62:65],
        walking=math.hypot(v[57], v[58]) > 1e-3, hand_force_n=hand)


# each sole's least-squares FSR split (left, right), robots.backends.sim.fsr_from_cop's
_SPLITS = np.stack([_split_matrix(FSR_POS_LEFT_M), _split_matrix(FSR_POS_RIGHT_M)])


@kernel("UniTuple(f8[::1], 3)(f8[:, ::1], f8[:, ::1], f8[::1], f8[:, ::1], f8[::1], f8[:, :, ::1], "
        "f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1])")
def _frame_pass(cops: np.ndarray, soles: np.ndarray, forces: np.ndarray, torso: np.ndarray,
                hand_world: np.ndarray, splits: np.ndarray, encoders: np.ndarray,
                stiffness: np.ndarray, rpy: np.ndarray, gyro: np.ndarray, com: np.ndarray,
                com_vel: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The eight FSR forces (N) of a robot's soles' CoPs ``cops`` (2, 2; world, m, nan when
    unloaded), poses ``soles`` (2, 3: x, y m, yaw rad) and forces (2,) N — each sole's
    ``fsr_from_cop`` of its CoP in the ankle frame — the hands' force ``hand_world`` (3,)
    in the torso frame of ``torso`` (4, 4) (N; the products by BLAS as numpy's), and the
    frame's other values copied into one new (65,) array: the 25 ``encoders``, the 25
    ``stiffness`` values, roll and pitch of ``rpy``, ``gyro`` (3,), x, y of ``com`` and of
    ``com_vel``, the torso's position and ``rpy`` (3,)."""
    fsr = np.zeros(8)
    for s in range(2):
        cx, cy = cops[s, 0], cops[s, 1]
        if np.isfinite(cx) and np.isfinite(cy):
            c, sn = math.cos(soles[s, 2]), math.sin(soles[s, 2])
            dx, dy = cx - soles[s, 0], cy - soles[s, 1]
            split_into(fsr[4 * s:4 * s + 4], c * dx + sn * dy, -sn * dx + c * dy, forces[s],
                        splits[s])
    rot = np.ascontiguousarray(torso[:3, :3])
    values = np.empty(65)
    values[:25], values[25:50] = encoders, stiffness
    values[50:52], values[52:55] = rpy[:2], gyro
    values[55:57], values[57:59] = com[:2], com_vel[:2]
    values[59:62], values[62:65] = torso[:3, 3], rpy
    return fsr, np.dot(rot.T, hand_world), values


class MujocoBackend(ClockedBackend):
    """Robot ``robot`` (1 or 2) of a clocked :class:`PhysicsPair`."""

    name = "mujoco"
    capabilities = BackendCapabilities(compliant_grasp=True)   # its arm joints are the K_i (Fig. 15)
    writes_arrays = True                 # the physics takes arrays: no list in between

    def __init__(self, clock: SimClock, robot: int,
                 now: Callable[[], float] = time.monotonic):
        """``now``: the robot side's clock (the bridge's), the time base of the servos'
        target velocities — not the physics', which lags when the computer is late."""
        if not isinstance(clock.sim, PhysicsPair):
            raise ValueError("a MujocoBackend needs a clock stepping a PhysicsPair")
        super().__init__(clock, robot)
        self._stiffness = np.full(25, 0.9)
        self._now = now

    def read(self, timeout_s: float) -> SensorFrame:
        snap = self._next_snapshot(timeout_s)
        frame = robot_frame(snap, self.i, self._stiffness, time.monotonic())
        frame.world_epoch = self._epoch
        return frame

    def _write(self, positions: np.ndarray, stiffness: np.ndarray) -> None:
        if self._stale():
            return                   # targets for the world before a reset: never applied
        with self.clock.lock:
            self.clock.sim.set_targets(self.i, positions, stiffness, self._now())
        self._stiffness = stiffness.copy()
