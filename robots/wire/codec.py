"""The message registry and its codec: :data:`KINDS` (kind name → struct), msgpack
:func:`encode` / :func:`decode` with every receipt check, and each kind's JSON Schema.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import msgspec

from robots.wire.fields import MAX_PAYLOAD_BYTES, SCHEMA_VERSION
from robots.wire.operator_messages import EStop, Goal, Params, SimControl
from robots.wire.robot_messages import RobotCommand, RobotState
from robots.wire.server_messages import Diag, ServerStatus
from robots.wire.validation import MessageRejected, check_params, check_rules, has_nonfinite
from robots.wire.world_messages import PathInfo, World, WorldEdit

KINDS: dict[str, type[msgspec.Struct]] = {
    "state": RobotState, "cmd": RobotCommand, "params": Params, "goal": Goal,
    "estop": EStop, "status": ServerStatus, "diag": Diag, "simctl": SimControl,
    "world": World, "world_edit": WorldEdit, "path": PathInfo}


class _Version(msgspec.Struct):
    v: Any = None


def enc_hook(obj: Any) -> Any:
    """numpy scalars and arrays (anything with ``tolist``) encode as Python numbers/lists."""
    if hasattr(obj, "tolist"):
        return obj.tolist()
    raise NotImplementedError(f"cannot encode {type(obj).__name__}")


_ENCODER = msgspec.msgpack.Encoder(enc_hook=enc_hook)
_DECODERS = {k: msgspec.msgpack.Decoder(t) for k, t in KINDS.items()}
_VERSION = msgspec.msgpack.Decoder(_Version)


def kind_of(msg: msgspec.Struct) -> str:
    """The kind name (key of :data:`KINDS`) of a message instance."""
    for name, typ in KINDS.items():
        if type(msg) is typ:
            return name
    raise MessageRejected("kind", f"not a wire message: {type(msg).__name__}")


def decode(kind: str, payload: bytes, *, expect_robot: int | None = None,
           param_ranges: Mapping[str, tuple[float, float]] | None = None) -> Any:
    """Decode and validate one message of ``kind`` or raise :class:`MessageRejected`.

    ``expect_robot``: the robot id of the topic it came on (a message for another robot is
    rejected; an e-stop for robot 0 = both passes). ``param_ranges``: allowed (lo, hi) per
    parameter name for ``params`` messages (None: names not checked).
    """
    dec = _DECODERS.get(kind)
    if dec is None:
        raise MessageRejected("kind", f"unknown kind {kind!r}")
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise MessageRejected("size", f"{len(payload)} bytes > {MAX_PAYLOAD_BYTES}")
    try:
        version = _VERSION.decode(payload).v
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise MessageRejected("decode", str(exc)) from None
    if version != SCHEMA_VERSION:
        raise MessageRejected("version", f"v={version!r}, expected {SCHEMA_VERSION}")
    try:
        msg = dec.decode(payload)
    except msgspec.ValidationError as exc:
        try:
            nonfinite = has_nonfinite(msgspec.msgpack.decode(payload))
        except Exception:      # noqa: BLE001 - only classifies an already rejected payload
            nonfinite = False
        raise MessageRejected("nonfinite" if nonfinite else "invalid", str(exc)) from None
    except msgspec.DecodeError as exc:
        raise MessageRejected("decode", str(exc)) from None
    check_rules(msg, expect_robot)
    if param_ranges is not None and isinstance(msg, Params):
        check_params(msg, param_ranges)
    return msg


def encode(msg: msgspec.Struct) -> bytes:
    """Encode as msgpack after checking the result decodes and validates (else MessageRejected)."""
    kind = kind_of(msg)
    try:
        data = _ENCODER.encode(msg)
    except (TypeError, OverflowError, msgspec.EncodeError) as exc:
        raise MessageRejected("invalid", f"cannot encode: {exc}") from None
    decode(kind, data)
    return data


def json_schema(kind: str) -> dict[str, Any]:
    """The JSON Schema of one message kind (for the recorder's MCAP channels)."""
    if kind not in KINDS:
        raise MessageRejected("kind", f"unknown kind {kind!r}")
    return msgspec.json.schema(KINDS[kind])
