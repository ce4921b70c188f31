"""The robot link's messages: what a robot side reports (:class:`RobotState`) and what the
server commands it (:class:`RobotCommand`, with its :class:`ComRef` and :class:`Footstep`).
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from robots.wire.fields import (
    MAX_FOOTSTEPS,
    STRUCT_OPTS,
    Accel,
    Angle,
    Count,
    Force,
    Joints,
    Message,
    Meters,
    Name,
    RobotId,
    SafetyName,
    Seq,
    Speed,
    Stamp,
    Stiffness,
    Text,
    Unit,
)

MAX_HAND_OFFSET_M = 0.1             # |component| bound of RobotCommand.hand_offset_m
HandOffset = Annotated[float, msgspec.Meta(ge=-MAX_HAND_OFFSET_M, le=MAX_HAND_OFFSET_M)]   # m
CommandMode = Literal["hold", "joints", "walk", "com", "stop"]


class Footstep(msgspec.Struct, **STRUCT_OPTS):
    """One planned footprint in the pair's world frame (ankle x, y, yaw); ``t_s`` is its
    landing time from now, ``lift_t_s`` its lift-off time from now (None: the robot decides)."""
    side: Literal["L", "R"]
    x_m: Meters
    y_m: Meters
    yaw_rad: Angle
    t_s: Annotated[float, msgspec.Meta(ge=0.0, le=60.0)]
    lift_t_s: Annotated[float, msgspec.Meta(ge=0.0, le=60.0)] | None = None


class ComRef(msgspec.Struct, **STRUCT_OPTS):
    """CoM reference in the world frame: position m, velocity m/s, acceleration m/s² (x, y);
    ``heading_rad``: the robot's heading in that frame where the plan stands it (rad), on which
    a walker that starts with this command anchors its feet (None: its configured heading)."""
    pos_m: tuple[Meters, Meters]
    vel_m_s: tuple[Speed, Speed] = (0.0, 0.0)
    acc_m_s2: tuple[Accel, Accel] = (0.0, 0.0)
    heading_rad: Angle | None = None


class RobotState(Message, **STRUCT_OPTS):
    """What one robot side (bridge or simulator) reports every sensor cycle."""
    robot: RobotId
    seq: Seq
    stamp_s: Stamp
    joint_pos_rad: Joints                              # measured, LoLA order
    joint_stiffness: Stiffness
    safety: SafetyName
    # what the robot side last commanded its motors (LoLA order; None: no motors, e.g. the
    # simulator): with joint_pos_rad each motor's position error, Fig. 15's force sensor
    joint_target_rad: Joints | None = None
    backend: Name = "mock"
    com_pos_m: tuple[Meters, Meters] | None = None     # world x, y (None: backend can't tell)
    com_vel_m_s: tuple[Speed, Speed] | None = None
    torso_xyz_m: tuple[Meters, Meters, Meters] | None = None
    torso_rpy_rad: tuple[Angle, Angle, Angle] | None = None
    imu_angles_rad: tuple[Angle, Angle] = (0.0, 0.0)   # AngleX (roll), AngleY (pitch)
    gyro_rad_s: tuple[Speed, Speed, Speed] = (0.0, 0.0, 0.0)
    cop_left_m: tuple[Meters, Meters] | None = None    # FSR CoP in the left ankle frame
    cop_right_m: tuple[Meters, Meters] | None = None
    foot_force_n: tuple[Force, Force] = (0.0, 0.0)     # FSR total per foot (left, right)
    hand_force_n: tuple[Force, Force] | None = None    # object force on the hands, own torso x, y
    # downward force of the carried object on the hands (N, + down; eq. 29's F_z), from the
    # robot side's force observer (§8.2.1); None: the robot side can't tell
    hand_force_z_n: Force | None = None
    walking: bool = False
    estop: bool = False                                # e-stop latched on this robot side
    # how often this robot's world was reset (the simulator's Reset simulation; 0 on a NAO):
    # a change tells the server the pair restarted at its start pose
    world_epoch: Count = 0
    battery: Unit = 1.0
    last_cmd_seq: int = -1
    cmd_rejected: Count = 0
    cmd_overflow: Count = 0
    stop_reason: Text = ""
    # a fall is latched on this robot side (robots.fall_detector): it is stopped (STOPPING, SAFE
    # or DISCONNECTED, never IDLE, STANDING or WALKING) and 'hold' cannot re-arm it until it is up
    fallen: bool = False


class RobotCommand(Message, **STRUCT_OPTS):
    """One server command to one robot; it must not be executed after ``valid_until_s``.

    Modes: ``hold`` (hold posture; re-arms a bridge from SAFE to IDLE), ``joints`` (track
    ``joint_pos_rad``), ``walk`` (walk engine at ``walk_vel``), ``com`` (CoM references and
    footsteps, the robot side's whole-body IK turns them into joints; ``joint_pos_rad``
    optional), ``stop`` (safe stop now).

    ``hand_offset_m`` (com mode; other modes ignore it): the arm compliance's hand displacement
    (Fig. 15) in the robot's own torso frame (x forward, y left, z up; m, each component within
    ± :data:`MAX_HAND_OFFSET_M`), added by the robot side's IK to both hand targets until the
    next command; None is no displacement.
    """
    robot: RobotId
    seq: Seq
    stamp_s: Stamp
    valid_until_s: Stamp
    mode: CommandMode
    joint_pos_rad: Joints | None = None
    stiffness: Stiffness | None = None
    com_ref: ComRef | None = None
    footsteps: Annotated[list[Footstep], msgspec.Meta(max_length=MAX_FOOTSTEPS)] = []
    walk_vel: tuple[Speed, Speed, Speed] | None = None     # vx m/s, vy m/s, wz rad/s
    hand_offset_m: tuple[HandOffset, HandOffset, HandOffset] | None = None  # own torso x, y, z
