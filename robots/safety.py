"""The bridge's safety state machine: its states, their history, and the inputs that stop it.

::

    DISCONNECTED --first sensor frame--> IDLE --active command--> STANDING
    STANDING --a step lifts or is pending | walk velocity ≠ 0 | footsteps commanded--> WALKING
    WALKING --the last step has landed, none pending, walk velocity 0--> STANDING
    STANDING | WALKING --deadline missed | 'stop' | server lost | e-stop--> STOPPING
    STOPPING --stop done--> SAFE
    IDLE | STANDING | WALKING --fall detected--> STOPPING (the fall is latched: the stop's reason)
    STANDING | WALKING --'hold' command--> IDLE
    SAFE --'hold' command (re-arm, refused while e-stop or a fall is latched)--> IDLE
    any --backend lost--> DISCONNECTED --reconnected--> SAFE

STANDING is armed and commanded with the feet planted: no step in progress or pending. WALKING
is the same with a step under way or to come: com mode's walker (:mod:`robots.com_walker`) has a
foot in the air or steps pending; a walk engine has a non-zero velocity; a backend given
footsteps (its walk engine, or its own motion in com mode) has one not landed yet, by the
commanded landing times. Joint mode never walks: its targets are a posture, however they ramp
(the bridge cannot tell a step in them), so a joints command leaves the robot STANDING. Both are
under the command deadline alike (:data:`COMMANDED`): the watchdog, a lost server and the brace
treat them the same. :meth:`SafetyMachine.settle` moves between the two, once per robot cycle.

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
from robots.wire.fields import ARMED_SAFETY

log = logging.getLogger("tandem.bridge")


class Safety(enum.StrEnum):
    DISCONNECTED = "DISCONNECTED"
    IDLE = "IDLE"
    STANDING = "STANDING"
    WALKING = "WALKING"
    STOPPING = "STOPPING"
    SAFE = "SAFE"


ARMED = frozenset(Safety(s) for s in ARMED_SAFETY)          # takes active commands (IDLE too)
COMMANDED = frozenset({Safety.STANDING, Safety.WALKING})   # under a command and its deadline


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

    def settle(self, walking: str | None) -> None:
        """STANDING ⇄ WALKING by the motion commanded now: ``walking`` says why it walks (None:
        the feet are planted, nothing pending). A no-op in any other state."""
        if self.state is Safety.STANDING and walking is not None:
            self.to(Safety.WALKING, walking)
        elif self.state is Safety.WALKING and walking is None:
            self.to(Safety.STANDING, "feet planted: the last step has landed, none pending")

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
