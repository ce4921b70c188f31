"""Receipt checks beyond the types: the one exception a bad message raises
(:class:`MessageRejected`) and the cross-field rules a struct's types cannot say.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from robots.nao_joints import JOINT_LIMITS_RAD, LOLA_JOINTS
from robots.wire.fields import ARMED_SAFETY
from robots.wire.operator_messages import Goal, Params
from robots.wire.robot_messages import RobotCommand, RobotState
from robots.wire.world_messages import World

JOINT_LIMIT_MARGIN_RAD = 0.02       # commanded targets may exceed a limit by this much (then clamped)


class MessageRejected(Exception):
    """A received (or about to be sent) message failed validation; it must change nothing.

    ``code`` is a short category for counters (``size``, ``version``, ``decode``, ``nonfinite``,
    ``invalid``, ``robot``, ``params``, ``kind``); ``reason`` is ``"code: detail"`` for logs.
    """

    def __init__(self, code: str, detail: str = "") -> None:
        self.code = code
        self.detail = detail
        self.reason = f"{code}: {detail}" if detail else code
        super().__init__(self.reason)


def has_nonfinite(obj: Any) -> bool:
    """Whether a decoded msgpack value (numbers, lists, dicts) holds a NaN or ±inf anywhere."""
    if isinstance(obj, float):
        return not math.isfinite(obj)
    if isinstance(obj, dict):
        return any(has_nonfinite(x) for x in obj.values())
    if isinstance(obj, (list, tuple)):
        return any(has_nonfinite(x) for x in obj)
    return False


def check_rules(msg: Any, expect_robot: int | None) -> None:
    """Raise :class:`MessageRejected` when ``msg`` breaks a cross-field rule.

    Args:
        msg: a decoded, type-checked wire message.
        expect_robot: the robot id of the topic it came on (None: any); a message for the
            other robot is rejected, robot 0 (both) passes.
    """
    robot = getattr(msg, "robot", None)
    if expect_robot is not None and robot is not None and robot not in (0, expect_robot):
        raise MessageRejected("robot", f"robot {robot} on robot {expect_robot}'s topic")
    if isinstance(msg, RobotState) and msg.fallen and msg.safety in ARMED_SAFETY:
        raise MessageRejected("invalid", f"a fallen robot side cannot be {msg.safety}")
    if isinstance(msg, RobotCommand):
        if msg.valid_until_s <= msg.stamp_s:
            raise MessageRejected("invalid", "valid_until_s must be after stamp_s")
        if msg.joint_pos_rad is not None:
            for name, q, (lo, hi) in zip(LOLA_JOINTS, msg.joint_pos_rad, JOINT_LIMITS_RAD):
                if not lo - JOINT_LIMIT_MARGIN_RAD <= q <= hi + JOINT_LIMIT_MARGIN_RAD:
                    raise MessageRejected("invalid", f"{name} target {q:.4f} outside [{lo}, {hi}]")
        if msg.mode == "walk" and msg.walk_vel is None and not msg.footsteps:
            raise MessageRejected("invalid", "walk mode needs walk_vel or footsteps")
        if msg.mode == "joints" and msg.joint_pos_rad is None:
            raise MessageRejected("invalid", "joints mode needs joint_pos_rad")
        if msg.mode == "com" and msg.com_ref is None:
            raise MessageRejected("invalid", "com mode needs com_ref")
    elif isinstance(msg, Goal) and (msg.pose is None) == (msg.velocity is None):
        raise MessageRejected("invalid", "a goal has exactly one of pose, velocity")
    elif isinstance(msg, World):
        (x0, y0), (x1, y1) = msg.bounds
        if not (x0 < x1 and y0 < y1):
            raise MessageRejected("invalid", "world bounds must be ((xmin, ymin), (xmax, ymax)) "
                                  "with xmin < xmax and ymin < ymax")


def check_params(msg: Params, ranges: Mapping[str, tuple[float, float]]) -> None:
    """Reject a :class:`Params` whose names are not in ``ranges`` or whose values fall outside."""
    for name, value in msg.values.items():
        if name not in ranges:
            raise MessageRejected("params", f"unknown parameter {name!r}")
        lo, hi = ranges[name]
        if not lo <= value <= hi:
            raise MessageRejected("params", f"{name}={value} outside [{lo}, {hi}]")
