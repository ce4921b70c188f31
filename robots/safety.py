"""The bridge's safety state machine: its states, their history, and the inputs that stop it.

::

    DISCONNECTED --first sensor frame--> IDLE --active command--> WALKING
    WALKING --deadline missed | 'stop' | server lost | e-stop--> STOPPING --stop done--> SAFE
    IDLE | WALKING --fall detected--> STOPPING (the fall is latched, and is the stop's reason)
    SAFE --'hold' command (re-arm, refused while e-stop or a fall is latched)--> IDLE
    any --backend lost--> DISCONNECTED --reconnected--> SAFE

The e-stop and the server's liveliness arrive on Zenoh threads; they are latched here and taken
by the robot cycle (:class:`~robots.bridge.Bridge`), which alone changes the state. The fall
latch is the robot cycle's own (:mod:`robots.fall_detector`, from each sensor frame): it clears
only once the robot is upright on its feet again (stood up, or a simulation reset).
"""

from __future__ import annotations

import enum
import logging
import threading
from typing import Callable

from robots.wire import schemas

log = logging.getLogger("tandem.bridge")


class Safety(enum.StrEnum):
    DISCONNECTED = "DISCONNECTED"
    IDLE = "IDLE"
    WALKING = "WALKING"
    STOPPING = "STOPPING"
    SAFE = "SAFE"


class SafetyMachine:
    """Robot ``robot``'s safety state; ``clock`` (s) stamps :attr:`transitions`."""

    def __init__(self, robot: int, clock: Callable[[], float]) -> None:
        self.robot = robot
        self.clock = clock
        self.state = Safety.DISCONNECTED
        self.transitions: list[tuple[float, Safety, str]] = []   # (clock s, state, reason)
        self.stop_reason = ""
        self.estop_latched = False
        self._lock = threading.Lock()
        self._estop_pending: schemas.EStop | None = None
        self._server_lost = False

    def to(self, new: Safety, reason: str) -> None:
        """Enter ``new`` (logged and recorded; a no-op if already there)."""
        if new is not self.state:
            self.state = new
            self.transitions.append((self.clock(), new, reason))
            log.info("robot %d: %s (%s)", self.robot, new, reason)

    @property
    def was_connected(self) -> bool:
        """True once any state but DISCONNECTED was entered (a new frame is a reconnect)."""
        return any(s is not Safety.DISCONNECTED for _, s, _ in self.transitions)

    # --- inputs from other threads -----------------------------------------------------------
    def post_estop(self, msg: schemas.EStop) -> None:
        with self._lock:
            self._estop_pending = msg

    def take_estop(self) -> schemas.EStop | None:
        """The e-stop message received since the last call (None), latching an engage."""
        with self._lock:
            msg, self._estop_pending = self._estop_pending, None
        if msg is not None:
            self.estop_latched = msg.engage
        return msg

    def post_server_lost(self) -> None:
        self._server_lost = True

    def take_server_lost(self) -> bool:
        lost, self._server_lost = self._server_lost, False
        return lost
