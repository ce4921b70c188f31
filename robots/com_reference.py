"""The com-mode walker's inputs: its settings (:class:`WalkerParams`), one checked command on
its clock (:class:`ComReference`) and the odometry frame it is anchored in
(:func:`anchor_feet`: the measured posture placed on the floor with its CoM on the first
reference). :mod:`robots.com_walker` walks from them.

Units: m, s, rad; joint vectors are 25 angles in LoLA order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controller.footsteps import Footstep
from controller.frozen import frozen_from
from robots.backends.base import all_finite
from robots.kinematics import Forward, rot_z
from robots.nao_joints import JOINT_LIMITS_RAD, N_JOINTS
from robots.nao_pair import NAO_WALK_COM_HEIGHT_M
from robots.swing import absolute_footsteps
from robots.wire.schemas import MAX_HAND_OFFSET_M, RobotCommand

SIDES = ("left", "right")
_LO = np.array([lo for lo, _ in JOINT_LIMITS_RAD])
_HI = np.array([hi for _, hi in JOINT_LIMITS_RAD])
MAX_ANCHOR_SOLE_DZ_M = 0.01        # a posture to start from has both soles on one floor …
MAX_ANCHOR_SOLE_TILT_RAD = 0.15    # … and level with each other


@dataclass(frozen=True)
class WalkerParams:
    """Walker settings (m, s, rad)."""
    com_height_m: float = NAO_WALK_COM_HEIGHT_M   # CoM above the floor (the pair's z_c)
    height_ramp_s: float = 1.0           # measured → com_height_m, linearly, from the anchor
    step_height_m: float = 0.02          # swing apex (the simulator's default)
    max_extrapolation_s: float = 0.1     # a reference is extrapolated at most this long
    max_err_m: float = 0.005             # an inexact IK solution within these is used …
    # … beyond them it is a failure. A turning step's sole can miss its yaw by ~0.05 rad where
    # the shared HipYawPitch runs out (seen live); a failure holds the legs while the references
    # move on, and the robot fell within 1.4 s in 3 of 3 live turns that began so
    max_rot_err_rad: float = 0.1
    # a hand short of its target (an arm at its limit: the arm compliance and the FSM's
    # business) is used up to this far: the legs must not freeze for it
    max_hand_err_m: float = 0.01

    def accepts(self, res) -> bool:
        """An inexact IK result (``robots.ik.IKResult``) is used: its feet and CoM within
        ``max_err_m`` / ``max_rot_err_rad``, its hands within ``max_hand_err_m``."""
        return (max(*res.foot_pos_err_m, res.com_err_m) <= self.max_err_m
                and max(res.hand_pos_err_m) <= self.max_hand_err_m
                and max(res.foot_rot_err_rad) <= self.max_rot_err_rad)


@dataclass(frozen=True)
class ComReference:
    """One com-mode command, checked, on the walker's clock: CoM (x, y), its velocity and its
    acceleration in the odometry frame, footsteps with absolute times (sorted by lift-off), the
    upper-body joint targets (LoLA order, clamped to the limits; None keeps the posture) and the
    hand offset (3,) in the torso frame (m, added to both hand targets)."""
    t_s: float
    com_pos_m: np.ndarray
    com_vel_m_s: np.ndarray
    footsteps: tuple[Footstep, ...]
    upper_joints_rad: np.ndarray | None = None
    hand_offset_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    heading_rad: float | None = None     # where a walker starting on it anchors (None: its own)
    com_acc_m_s2: np.ndarray = field(default_factory=lambda: np.zeros(2))

    @classmethod
    def from_command(cls, cmd: RobotCommand, t_s: float,
                     hand_offset: bool = True) -> ComReference:
        """The reference of ``cmd`` received at ``t_s``; ValueError if anything is missing
        or non-finite (a command built in-process has not been through ``schemas.decode``).
        ``hand_offset`` False: the command's hand offset is checked but not applied (zeros)."""
        if cmd.com_ref is None:
            raise ValueError("com mode needs com_ref")
        pos = np.asarray(cmd.com_ref.pos_m, dtype=float)
        vel = np.asarray(cmd.com_ref.vel_m_s, dtype=float)
        acc = np.asarray(cmd.com_ref.acc_m_s2, dtype=float)
        if pos.shape != (2,) or vel.shape != (2,) or acc.shape != (2,) \
                or not all_finite(pos.tolist() + vel.tolist() + acc.tolist()):
            raise ValueError(f"com_ref not two finite (x, y): {cmd.com_ref}")
        steps = absolute_footsteps(cmd.footsteps, cmd.robot - 1, t_s)
        for f in steps:
            if not all_finite([f.x_m, f.y_m, f.yaw_rad, f.lift_s, f.land_s]) \
                    or f.land_s <= f.lift_s:
                raise ValueError(f"bad footstep {f}")
        upper = None
        if cmd.joint_pos_rad is not None:
            upper = np.asarray(cmd.joint_pos_rad, dtype=float)
            if upper.shape != (N_JOINTS,) or not all_finite(upper.tolist()):
                raise ValueError("joint_pos_rad not 25 finite angles")
            upper = np.minimum(np.maximum(upper, _LO), _HI)        # np.clip, unwrapped
        hand = np.zeros(3)
        if cmd.hand_offset_m is not None:
            given = np.asarray(cmd.hand_offset_m, dtype=float)
            values = given.tolist() if given.shape == (3,) else []
            if not values or not all_finite(values) \
                    or max(map(abs, values)) > MAX_HAND_OFFSET_M:
                raise ValueError(f"hand_offset_m not 3 finite values within "
                                 f"±{MAX_HAND_OFFSET_M} m: {cmd.hand_offset_m}")
            if hand_offset:
                hand = given
        heading = cmd.com_ref.heading_rad
        if heading is not None and not math.isfinite(heading):
            raise ValueError(f"com_ref.heading_rad not finite: {heading!r}")
        steps.sort(key=lambda f: f.lift_s)
        return frozen_from(cls, {
            "t_s": float(t_s), "com_pos_m": pos, "com_vel_m_s": vel, "footsteps": tuple(steps),
            "upper_joints_rad": upper, "hand_offset_m": hand,
            "heading_rad": None if heading is None else float(heading), "com_acc_m_s2": acc})


def anchor_feet(fk: Forward, com_xy_m: np.ndarray, heading_rad: float
                ) -> tuple[dict[str, np.ndarray], float]:
    """The feet (x, y, yaw) in the odometry frame and the CoM height (m) of the posture
    ``fk`` placed on the floor with its CoM above ``com_xy_m``, its feet heading ``heading_rad``.
    The floor is the soles' mean plane; ValueError if the soles are not on one level floor."""
    soles = [fk.pose("l_sole"), fk.pose("r_sole")]
    z = soles[0][:3, 2] + soles[1][:3, 2]
    z /= np.linalg.norm(z)
    x = soles[0][:3, 0] + soles[1][:3, 0]
    x -= (x @ z) * z
    x /= np.linalg.norm(x)
    floor = np.column_stack([x, np.cross(z, x), z])            # floor axes in the torso frame
    origin = 0.5 * (soles[0][:3, 3] + soles[1][:3, 3])
    tilt = math.acos(min(1.0, float(soles[0][:3, 2] @ soles[1][:3, 2])))
    dz = abs(float((soles[0][:3, 3] - soles[1][:3, 3]) @ z))
    if dz > MAX_ANCHOR_SOLE_DZ_M or tilt > MAX_ANCHOR_SOLE_TILT_RAD:
        raise ValueError(f"not standing on both feet: soles {dz * 1e3:.1f} mm apart in "
                         f"height, {tilt:.2f} rad apart in tilt")
    com = floor.T @ (fk.com_in_torso_m - origin)
    rot = rot_z(heading_rad)[:2, :2]
    feet = {}
    for side, T in zip(SIDES, soles):
        p, ax = floor.T @ (T[:3, 3] - origin), floor.T @ T[:3, 0]
        xy = np.asarray(com_xy_m, dtype=float) + rot @ (p[:2] - com[:2])
        feet[side] = np.array([xy[0], xy[1], heading_rad + math.atan2(ax[1], ax[0])])
    if not all(np.isfinite(f).all() for f in feet.values()) or not math.isfinite(com[2]):
        raise ValueError("the measured posture gives no floor frame")
    return feet, float(com[2])
