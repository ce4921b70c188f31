"""The server's view of each robot link: liveliness and state freshness (issue: halt the pair
within 1 s when a robot disappears or its state is stale beyond 200 ms)."""

from __future__ import annotations

import threading
from dataclasses import dataclass

from robots.wire import schemas

STALE_AFTER_S = 0.2
STOPPED_SAFETY = ("SAFE", "STOPPING", "DISCONNECTED")     # robot sides that do not walk


@dataclass(frozen=True)
class LinkView:
    robot: int
    alive: bool              # liveliness token present (a robot-side role for this robot)
    state: schemas.RobotState | None
    state_age_s: float       # inf when no state has arrived
    fresh: bool

    def problem(self) -> str | None:
        """What stops the pair on this link (None: nothing); a fall first, as "robot N fell"."""
        if self.state is None:
            return f"robot {self.robot}: no state received"
        if self.state.fallen:
            return f"robot {self.robot} fell" + (
                f" ({self.state.stop_reason})" if self.state.stop_reason else "")
        if not self.alive:
            return f"robot {self.robot}: liveliness lost"
        if not self.fresh:
            return f"robot {self.robot}: state stale ({self.state_age_s * 1000:.0f} ms)"
        if self.state.safety in STOPPED_SAFETY:
            return f"robot {self.robot}: robot side is {self.state.safety}" + (
                f" ({self.state.stop_reason})" if self.state.stop_reason else "")
        return None

    def resume_problem(self) -> str | None:
        """What keeps the pair from resuming on this link (None: nothing). A robot side that is
        SAFE, alive, fresh and upright is no obstacle: the resume re-arms it."""
        problem = self.problem()
        if problem is not None and self.state is not None and self.alive and self.fresh \
                and self.state.safety == "SAFE" and not self.state.fallen:
            return None
        return problem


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
