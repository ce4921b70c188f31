"""Versioned wire messages between the server, the robot side and the operator.

Every message is a msgspec ``Struct`` with a ``v`` field equal to :data:`SCHEMA_VERSION`, encoded as
msgpack. :func:`decode` validates on receipt — payload size, schema version, types, array sizes,
ranges (every float field is bounded, so NaN and ±inf are rejected), robot id ∈ {1, 2} and a few
cross-field rules — and raises one exception type, :class:`MessageRejected`. :func:`encode` runs
the very same checks on what it produced, so nothing leaves a process that a receiver would reject.

Units: SI throughout (m, s, rad, N); stamps are ``time.time()`` seconds of the sender. Joint arrays
have 25 entries in LoLA order (``robots.nao_joints.LOLA_JOINTS``).

This module is the one public surface every importer uses; the names live, one concept each, in
``fields`` (bounded field types, the versioned base), ``robot_messages`` (state and command),
``operator_messages`` (params, goal, e-stop, simulator control), ``server_messages`` (status and
diagnostics), ``world_messages`` (world, world edit, path), ``validation`` (:class:`MessageRejected`
and the cross-field rules) and ``codec`` (the :data:`KINDS` registry, encode, decode, JSON Schema).
"""

from __future__ import annotations

from robots.nao_joints import JOINT_LIMITS_RAD, LOLA_JOINTS, N_JOINTS
from robots.wire.codec import KINDS, decode, enc_hook, encode, json_schema, kind_of
from robots.wire.fields import (
    MAX_FOOTSTEPS,
    MAX_PARAMS,
    MAX_PAYLOAD_BYTES,
    SCHEMA_VERSION,
    XY,
    Accel,
    Angle,
    Count,
    Duration,
    Force,
    Joints,
    Message,
    Meters,
    Name,
    ParamValues,
    RobotId,
    SafetyName,
    Seq,
    Speed,
    Stamp,
    Stiffness,
    Text,
    Unit,
)
from robots.wire.operator_messages import SLIP_DIRECTIONS, EStop, Goal, Params, SimControl
from robots.wire.robot_messages import (
    MAX_HAND_OFFSET_M,
    CommandMode,
    ComRef,
    Footstep,
    HandOffset,
    RobotCommand,
    RobotState,
)
from robots.wire.server_messages import MAX_PREVIEW, Diag, LinkInfo, RobotDiag, ServerState, ServerStatus
from robots.wire.validation import JOINT_LIMIT_MARGIN_RAD, MessageRejected, check_params
from robots.wire.world_messages import (
    MAX_OBSTACLES,
    MAX_PATH,
    MAX_POLYGON,
    ObstacleShape,
    PathInfo,
    Pose2,
    World,
    WorldEdit,
)

__all__ = [
    # the NAO's joint table, as the joint arrays are laid out
    "JOINT_LIMITS_RAD", "LOLA_JOINTS", "N_JOINTS",
    # field types and limits
    "SCHEMA_VERSION", "MAX_PAYLOAD_BYTES", "MAX_FOOTSTEPS", "MAX_PARAMS", "MAX_HAND_OFFSET_M",
    "MAX_PREVIEW", "MAX_OBSTACLES", "MAX_POLYGON", "MAX_PATH", "JOINT_LIMIT_MARGIN_RAD",
    "Accel", "Angle", "Count", "Duration", "Force", "HandOffset", "Joints", "Meters", "Name",
    "ParamValues", "Pose2", "RobotId", "SafetyName", "Seq", "Speed", "Stamp", "Stiffness", "Text",
    "Unit", "XY", "CommandMode", "ServerState", "SLIP_DIRECTIONS", "Message",
    # messages
    "ComRef", "Footstep", "RobotCommand", "RobotState",
    "EStop", "Goal", "Params", "SimControl",
    "Diag", "LinkInfo", "RobotDiag", "ServerStatus",
    "ObstacleShape", "PathInfo", "World", "WorldEdit",
    # validation and codec
    "MessageRejected", "check_params", "KINDS", "decode", "enc_hook", "encode", "json_schema",
    "kind_of",
]
