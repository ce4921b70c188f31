"""The bridge's settings: one frozen :class:`BridgeConfig` per robot (times in s, stiffness 0..1).

The stop's timing budget these defaults meet, and its derivation: docs/safety.md.
"""

from __future__ import annotations

import dataclasses
import math

from robots import fall_detector
from robots.com_reference import WalkerParams


@dataclasses.dataclass(frozen=True)
class BridgeConfig:
    """Bridge settings; times in s, stiffness 0..1."""
    robot: int
    pair: str = "default"
    max_validity_s: float = 0.5          # a command is never trusted longer than this
    stop_ramp_s: float = 0.06            # the arms' stiffness ramp from STOPPING
    stop_lower_s: float = 0.09           # com mode: a foot in the air is lowered over this
    brace_after_s: float = 0.05          # com mode: commands this late brace the walker
    ik_stuck_s: float = 2.0              # com mode: every IK solve failing this long stops it
    arm_safe_stiffness: float = 0.45     # a stop's arm torque cap (× peak): holds a 1 kg object
    server_role: str = "server"          # its liveliness leaving triggers a safe stop
    read_timeout_s: float = 0.1
    reconnect_period_s: float = 0.5
    heading_rad: float | None = None     # com mode: odometry heading (None: robot 1 0, robot 2 π)
    walker: WalkerParams = WalkerParams()
    fall: fall_detector.FallParams = fall_detector.FallParams()

    @property
    def heading(self) -> float:
        """The odometry heading (rad): ``heading_rad``, or 0 for robot 1 and π for robot 2."""
        if self.heading_rad is not None:
            return self.heading_rad
        return 0.0 if self.robot == 1 else math.pi
