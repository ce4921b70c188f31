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
    """Robot ``i``'s (0 or 1) sensor frame from a physics snapshot."""
    r = snap.robots[i]
    fsr, hand = _frame_pass(r.foot_cop_m, r.sole_pose, r.foot_force_n, r.torso_in_world,
                            r.hand_force_n, _SPLITS)
    return SensorFrame(
        stamp_s=stamp_s, joint_pos_rad=r.encoders_rad.copy(), joint_stiffness=stiffness.copy(),
        fsr_n=fsr, imu_angles_rad=r.rpy_rad[:2].copy(), gyro_rad_s=r.gyro_rad_s.copy(),
        com_pos_m=r.com_m[:2].copy(), com_vel_m_s=r.com_vel_m_s[:2].copy(),
        torso_xyz_m=r.torso_in_world[:3, 3].copy(), torso_rpy_rad=r.rpy_rad.copy(),
        walking=math.hypot(*r.com_vel_m_s[:2].tolist()) > 1e-3, hand_force_n=hand)


# each sole's least-squares FSR split (left, right), robots.backends.sim.fsr_from_cop's
_SPLITS = np.stack([_split_matrix(FSR_POS_LEFT_M), _split_matrix(FSR_POS_RIGHT_M)])


@kernel("UniTuple(f8[::1], 2)(f8[:, ::1], f8[:, ::1], f8[::1], f8[:, ::1], f8[::1], f8[:, :, ::1])")
def _frame_pass(cops: np.ndarray, soles: np.ndarray, forces: np.ndarray, torso: np.ndarray,
                hand_world: np.ndarray, splits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The eight FSR forces (N) of a robot's soles' CoPs ``cops`` (2, 2; world, m, nan when
    unloaded), poses ``soles`` (2, 3: x, y m, yaw rad) and forces (2,) N — each sole's
    ``fsr_from_cop`` of its CoP in the ankle frame — and the hands' force ``hand_world`` (3,)
    in the torso frame of ``torso`` (4, 4) (N; the products by BLAS as numpy's)."""
    fsr = np.zeros(8)
    for s in range(2):
        cx, cy = cops[s, 0], cops[s, 1]
        if np.isfinite(cx) and np.isfinite(cy):
            c, sn = math.cos(soles[s, 2]), math.sin(soles[s, 2])
            dx, dy = cx - soles[s, 0], cy - soles[s, 1]
            split_into(fsr[4 * s:4 * s + 4], c * dx + sn * dy, -sn * dx + c * dy, forces[s],
                        splits[s])
    rot = np.ascontiguousarray(torso[:3, :3])
    return fsr, np.dot(rot.T, hand_world)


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
            self.clock.sim.set_targets(self.i, np.asarray(positions), np.asarray(stiffness),
                                       self._now())
        self._stiffness = np.array(stiffness, dtype=float)
