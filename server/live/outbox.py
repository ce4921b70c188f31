"""The server's way out: one thread that validates, encodes and publishes what the 60 Hz tick
hands it, so the tick never waits on the encoder or the network.

Robot commands come first. Each robot has one latest-wins slot: a command not yet taken is
replaced by the next one for the same robot (counted in :attr:`Outbox.superseded`), so a slow or
congested link delays no tick and never sends a stale command after a newer one; a stop handed
over after a walking command is the one that goes. A command the wire refuses
(:func:`schemas.encode` raises MessageRejected: a non-finite or out-of-range field) is not
sent; the loop takes it from :meth:`Outbox.take_rejected` at its next tick and halts. The robot
side meanwhile keeps the last valid command until its validity ends (then it stops by itself).

Status and diagnostics come after: a bounded queue, best effort (dropped when full, counted in
:attr:`Outbox.dropped`); an item may be a zero-argument callable building the message, so a
Diag is assembled here, off the tick, and only after any pending command has gone out.
"""

from __future__ import annotations

import collections
import logging
import threading
from typing import Any

from robots.wire import schemas, topics

log = logging.getLogger("tandem.server")

DIAG_QUEUE = 8      # status/diag items waiting at most (a stalled link drops the oldest news)


class Outbox(threading.Thread):
    """Publishes for ``pair`` on ``node`` (a :class:`transport.Node`): ``RobotCommand``s, one
    latest-wins slot per robot, before status/diag items. :meth:`send` and :meth:`post` return
    at once; :meth:`flush` waits until everything handed over is published (or refused)."""

    def __init__(self, node, pair: str):
        super().__init__(name="tandem-outbox", daemon=True)
        self.node = node
        self.pair = pair
        self._cv = threading.Condition()
        self._slots: dict[int, schemas.RobotCommand] = {}
        self._news: collections.deque = collections.deque()
        self._busy = False
        self._closed = False
        self._rejected: list[tuple[int, schemas.MessageRejected]] = []
        self.superseded = 0      # commands replaced before they went out (latest wins)
        self.dropped = 0         # status/diag items dropped on a full queue

    def send(self, robot: int, cmd: schemas.RobotCommand) -> None:
        """Hand robot ``robot``'s command over; it replaces one not yet taken for that robot."""
        with self._cv:
            if self._closed:
                raise RuntimeError("the outbox is closed")
            if robot in self._slots:
                self.superseded += 1
            self._slots[robot] = cmd
            self._cv.notify_all()

    def post(self, key: str, msg: Any) -> None:
        """Queue a status/diag message (or a zero-argument callable making one) for ``key``."""
        with self._cv:
            if self._closed:
                return
            if len(self._news) >= DIAG_QUEUE:
                self._news.popleft()
                self.dropped += 1
            self._news.append((key, msg))
            self._cv.notify_all()

    def take_rejected(self) -> list[tuple[int, schemas.MessageRejected]]:
        """The (robot, reason) of each command the wire refused since the last call."""
        with self._cv:
            out, self._rejected = self._rejected, []
        return out

    def flush(self, timeout_s: float = 1.0) -> bool:
        """Wait until nothing handed over is left unpublished; False on timeout."""
        with self._cv:
            return self._cv.wait_for(
                lambda: not self._slots and not self._news and not self._busy, timeout_s)

    def close(self, timeout_s: float = 1.0) -> None:
        """Publish what is pending, then stop the thread."""
        with self._cv:
            self._closed = True
            self._cv.notify_all()
        if self.is_alive():
            self.join(timeout=timeout_s)

    def run(self) -> None:
        while True:
            with self._cv:
                self._cv.wait_for(lambda: self._slots or self._news or self._closed)
                if self._slots:                 # commands first, all robots at once
                    commands, news = sorted(self._slots.items()), None
                    self._slots.clear()
                elif self._news:                # then one status/diag item at a time
                    commands, news = (), self._news.popleft()
                else:
                    return
                self._busy = True
            for robot, cmd in commands:
                self._send_command(robot, cmd)
            if news is not None:
                self._publish_news(*news)
            with self._cv:
                self._busy = False
                self._cv.notify_all()

    def _send_command(self, robot: int, cmd: schemas.RobotCommand) -> None:
        try:
            self.node.publish(topics.cmd_key(self.pair, robot), cmd)
        except schemas.MessageRejected as exc:
            log.error("command to robot %d refused by the wire: %s", robot, exc)
            with self._cv:
                self._rejected.append((robot, exc))
        except Exception:      # noqa: BLE001 - the outbox must outlive a link error
            log.exception("sending the command to robot %d failed", robot)

    def _publish_news(self, key: str, msg: Any) -> None:
        try:
            self.node.publish(key, msg() if callable(msg) else msg, reliable=False)
        except Exception:      # noqa: BLE001 - a bad diagnostic must not stop the server
            log.exception("publishing %s failed", key)
