"""The wire's field types: bounded scalars (a bound also rejects NaN and ±inf), names, ids,
fixed-size joint arrays, and the versioned base every top-level message derives from.

Units: SI throughout (m, s, rad, N); stamps are ``time.time()`` seconds of the sender. Joint arrays
have 25 entries in LoLA order (``robots.nao_joints.LOLA_JOINTS``).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import msgspec

from robots.nao_joints import N_JOINTS

SCHEMA_VERSION = 1
MAX_PAYLOAD_BYTES = 16_384          # any message larger than this is rejected unread
MAX_FOOTSTEPS = 16
MAX_PARAMS = 64

# --- bounded scalar types: a bound also rejects NaN and ±inf -------------------------------------
Meters = Annotated[float, msgspec.Meta(ge=-1e3, le=1e3)]          # positions in a pair's world, m
Speed = Annotated[float, msgspec.Meta(ge=-10.0, le=10.0)]         # m/s or rad/s
Accel = Annotated[float, msgspec.Meta(ge=-100.0, le=100.0)]       # m/s²
Angle = Annotated[float, msgspec.Meta(ge=-2 * math.pi, le=2 * math.pi)]   # rad
Unit = Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]             # stiffness, fractions
Force = Annotated[float, msgspec.Meta(ge=-1e3, le=1e3)]           # N
Stamp = Annotated[float, msgspec.Meta(ge=0.0, le=1e11)]           # s since the epoch
Duration = Annotated[float, msgspec.Meta(ge=0.0, le=1e6)]         # s
Seq = Annotated[int, msgspec.Meta(ge=0, le=2**63 - 1)]
Count = Annotated[int, msgspec.Meta(ge=0, le=2**63 - 1)]
Name = Annotated[str, msgspec.Meta(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.:-]+$")]
Text = Annotated[str, msgspec.Meta(max_length=256)]
RobotId = Literal[1, 2]
Joints = Annotated[list[Angle], msgspec.Meta(min_length=N_JOINTS, max_length=N_JOINTS)]
Stiffness = Annotated[list[Unit], msgspec.Meta(min_length=N_JOINTS, max_length=N_JOINTS)]
SafetyName = Literal["DISCONNECTED", "IDLE", "STANDING", "WALKING", "STOPPING", "SAFE"]
# a robot side that is armed (it takes active commands): not stopped, lost or fallen. IDLE before
# any command, STANDING under commands with its feet planted, WALKING with a step under way or to
# come (robots.safety, docs/safety.md); the one set every check of "armed" uses
ARMED_SAFETY: frozenset[str] = frozenset({"IDLE", "STANDING", "WALKING"})
XY = tuple[Meters, Meters]
ParamValues = Annotated[dict[Name, Annotated[float, msgspec.Meta(ge=-1e9, le=1e9)]],
                        msgspec.Meta(max_length=MAX_PARAMS)]     # named float parameters

STRUCT_OPTS: dict[str, Any] = {"forbid_unknown_fields": True, "kw_only": True}


class Message(msgspec.Struct, **STRUCT_OPTS):
    """The base of every top-level message: its schema version ``v`` (:data:`SCHEMA_VERSION`)."""
    v: int = SCHEMA_VERSION
