"""The operator's messages to the server and the simulator: parameters, goals, the e-stop and
the simulator's disturbances.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from robots.wire.fields import STRUCT_OPTS, Angle, Message, Meters, Name, ParamValues, Seq, Speed, Stamp, Text

SLIP_DIRECTIONS = ("along", "across")     # a slip in the pair's frame (SimControl.direction)


class Params(Message, **STRUCT_OPTS):
    """Named float parameters from the operator; names and ranges are checked by the receiver."""
    seq: Seq
    stamp_s: Stamp
    operator: Name
    values: ParamValues


class Goal(Message, **STRUCT_OPTS):
    """Operator goal: a pose (x m, y m, yaw rad) in the world, or a velocity (vx, vy, wz)."""
    seq: Seq
    stamp_s: Stamp
    operator: Name
    pose: tuple[Meters, Meters, Angle] | None = None
    velocity: tuple[Speed, Speed, Speed] | None = None


class EStop(Message, **STRUCT_OPTS):
    """Emergency stop: ``engage`` True stops, False releases; ``robot`` 0 means both."""
    seq: Seq
    stamp_s: Stamp
    operator: Name
    engage: bool
    reason: Text = ""
    robot: Literal[0, 1, 2] = 0


class SimControl(Message, **STRUCT_OPTS):
    """Operator request to the kinematic simulator (never reaches a real robot).

    ``slip``: instantaneous position offset of ``robot`` by ``value`` m in the pair's frame,
    ``direction`` ``along`` its axis (+ from robot 1 toward robot 2) or ``across`` it (+ to
    the axis's left); ``step_error``: per-landing step-length error of ``value`` m; ``noise``:
    sensor-noise scale ``value`` (1 = nominal); ``reset``: back to the initial pose.
    """
    seq: Seq
    stamp_s: Stamp
    operator: Name
    action: Literal["slip", "step_error", "noise", "reset"]
    robot: Literal[0, 1, 2] = 0
    value: Annotated[float, msgspec.Meta(ge=-0.2, le=10.0)] = 0.0
    direction: Literal["along", "across"] = "along"
