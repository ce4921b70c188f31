"""The server's view of each robot link: liveliness and state freshness (issue: halt the pair
within 1 s when a robot disappears or its state is stale beyond 200 ms)."""

from __future__ import annotations

import enum
import threading
from dataclasses import dataclass

from robots.wire import schemas

STALE_AFTER_S = 0.2
STOPPED_SAFETY = ("SAFE", "STOPPING", "DISCONNECTED")     # robot sides that do not walk


class LinkCode(enum.Enum):
    """Why a link stops the pair, in the order :meth:`LinkView.fault` checks them."""

    NO_STATE = "no state"
    FELL = "fell"
    LIVELINESS_LOST = "liveliness lost"
    STALE = "state stale"
    STOPPED = "robot side stopped"        # safety SAFE, STOPPING or DISCONNECTED


@dataclass(frozen=True)
class LinkFault:
    """A link's fault: its code (what the server decides by) and the operator's message."""

    code: LinkCode
    message: str


@dataclass(frozen=True)
class LinkView:
    robot: int
    alive: bool              # liveliness token present (a robot-side role for this robot)
    state: schemas.RobotState | None
    state_age_s: float       # inf when no state has arrived
    fresh: bool

    def fault(self) -> LinkFault | None:
        """What stops the pair on this link (None: nothing); a fall first, as "robot N fell"."""
        r, st = self.robot, self.state
        if st is None:
            return LinkFault(LinkCode.NO_STATE, f"robot {r}: no state received")
        why = f" ({st.stop_reason})" if st.stop_reason else ""
        if st.fallen:
            return LinkFault(LinkCode.FELL, f"robot {r} fell{why}")
        if not self.alive:
            return LinkFault(LinkCode.LIVELINESS_LOST, f"robot {r}: liveliness lost")
        if not self.fresh:
            return LinkFault(LinkCode.STALE,
                             f"robot {r}: state stale ({self.state_age_s * 1000:.0f} ms)")
        if st.safety in STOPPED_SAFETY:
            return LinkFault(LinkCode.STOPPED, f"robot {r}: robot side is {st.safety}{why}")
        return None

    def problem(self) -> str | None:
        """The message of :meth:`fault` (None: nothing stops the pair on this link)."""
        fault = self.fault()
        return None if fault is None else fault.message

    def resume_problem(self) -> str | None:
        """What keeps the pair from resuming on this link (None: nothing). A robot side that is
        SAFE (alive, fresh and upright, or its fault would be another) is no obstacle: the
        resume re-arms it."""
        fault = self.fault()
        if fault is None or (fault.code is LinkCode.STOPPED and self.state.safety == "SAFE"):
            return None
        return fault.message


class LinkMonitor:
    """Thread-safe: Zenoh callbacks call :meth:`on_state` / :meth:`on_liveliness`, the loop reads
    :meth:`view` with its own clock."""

    def __init__(self, stale_after_s: float = STALE_AFTER_S):
        self.stale_after_s = stale_after_s
        self._lock = threading.Lock()
        self._state: dict[int, tuple[schemas.RobotState, float]] = {}
        self._alive_roles: set[str] = set()

    @staticmethod
    def roles_for(robot: int) -> tuple[str, ...]:
        """Liveliness roles that serve robot ``robot``: its bridge, or the simulator."""
        return (f"bridge{robot}", "sim")

    def on_state(self, msg: schemas.RobotState, recv_s: float) -> None:
        with self._lock:
            prev = self._state.get(msg.robot)
            if prev is None or msg.seq >= prev[0].seq or msg.seq == 0:
                self._state[msg.robot] = (msg, recv_s)

    def on_liveliness(self, role: str, alive: bool) -> None:
        with self._lock:
            (self._alive_roles.add if alive else self._alive_roles.discard)(role)

    def view(self, robot: int, now_s: float) -> LinkView:
        with self._lock:
            entry = self._state.get(robot)
            alive = any(r in self._alive_roles for r in self.roles_for(robot))
        if entry is None:
            return LinkView(robot, alive, None, float("inf"), False)
        msg, recv = entry
        age = max(0.0, now_s - recv)
        return LinkView(robot, alive, msg, age, age <= self.stale_after_s)
