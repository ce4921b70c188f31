"""The bridge's command intake: sequence numbers, deadlines and the command stream's lateness.

A command's deadline is ``receipt + (valid_until_s - stamp_s)`` on the bridge's monotonic
clock (robust to clock offsets between machines), capped at ``max_validity_s``. A command whose
seq is not newer than the last one taken is stale; one that arrives past its deadline is
expired; both are refused (:class:`~robots.wire.schemas.MessageRejected`) before anything changes.
"""

from __future__ import annotations

import math

from robots.wire import schemas


class CommandIntake:
    """Seq and deadline bookkeeping of one robot's command stream (times in s)."""

    def __init__(self, max_validity_s: float) -> None:
        self.max_validity_s = max_validity_s
        self.last_seq = -1
        self.deadline_s = 0.0             # the active command's deadline
        self.period_s = 1.0 / 60.0        # the stream's period (smoothed, 5–50 ms)
        self.last_recv_s: float | None = None

    def deadline_of(self, cmd: schemas.RobotCommand, recv_s: float, now_s: float) -> float:
        """``cmd``'s deadline; MessageRejected if it is stale or already expired."""
        if cmd.seq <= self.last_seq:
            raise schemas.MessageRejected("stale", f"seq {cmd.seq} <= {self.last_seq}")
        deadline = recv_s + min(cmd.valid_until_s - cmd.stamp_s, self.max_validity_s)
        if deadline <= now_s:
            raise schemas.MessageRejected("expired", f"seq {cmd.seq} arrived past its deadline")
        return deadline

    def take_seq(self, cmd: schemas.RobotCommand) -> None:
        """A command was acted on ('stop', 'hold'): later ones must be newer."""
        self.last_seq = cmd.seq

    def take(self, cmd: schemas.RobotCommand, recv_s: float, deadline_s: float) -> None:
        """An active command was taken: its seq, deadline and receipt (the stream's period)."""
        self.last_seq = cmd.seq
        if self.last_recv_s is not None:
            period_s = 0.8 * self.period_s + 0.2 * (recv_s - self.last_recv_s)
            self.period_s = min(max(float(period_s), 0.005), 0.05)
        self.last_recv_s = recv_s
        self.deadline_s = deadline_s

    def late_s(self, now_s: float) -> float:
        """Time since the last active command was received (inf before the first)."""
        return math.inf if self.last_recv_s is None else now_s - self.last_recv_s

    def expired(self, now_s: float) -> bool:
        return now_s > self.deadline_s
