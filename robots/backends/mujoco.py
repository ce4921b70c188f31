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

from robots.backends.base import FSR_POS_LEFT_M, FSR_POS_RIGHT_M, BackendCapabilities, SensorFrame
from robots.backends.sim import ClockedBackend, SimClock, fsr_from_cop
from robots.physics.pair import PhysicsPair, PhysicsSnapshot


def robot_frame(snap: PhysicsSnapshot, i: int, stiffness: np.ndarray,
                stamp_s: float) -> SensorFrame:
    """Robot ``i``'s (0 or 1) sensor frame from a physics snapshot."""
    r = snap.robots[i]
    fsr = np.zeros(8)
    cops, soles, forces = r.foot_cop_m.tolist(), r.sole_pose.tolist(), r.foot_force_n.tolist()
    for s, pos in enumerate((FSR_POS_LEFT_M, FSR_POS_RIGHT_M)):
        cx, cy = cops[s]
        if math.isfinite(cx) and math.isfinite(cy):
            x, y, yaw = soles[s]
            c, sn = math.cos(yaw), math.sin(yaw)
            dx, dy = cx - x, cy - y
            fsr[4 * s:4 * s + 4] = fsr_from_cop((c * dx + sn * dy, -sn * dx + c * dy),
                                                float(forces[s]), pos)
    rot = r.torso_in_world[:3, :3]
    return SensorFrame(
        stamp_s=stamp_s, joint_pos_rad=r.encoders_rad.copy(), joint_stiffness=stiffness.copy(),
        fsr_n=fsr, imu_angles_rad=r.rpy_rad[:2].copy(), gyro_rad_s=r.gyro_rad_s.copy(),
        com_pos_m=r.com_m[:2].copy(), com_vel_m_s=r.com_vel_m_s[:2].copy(),
        torso_xyz_m=r.torso_in_world[:3, 3].copy(), torso_rpy_rad=r.rpy_rad.copy(),
        walking=math.hypot(*r.com_vel_m_s[:2].tolist()) > 1e-3,
        hand_force_n=rot.T @ r.hand_force_n)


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
