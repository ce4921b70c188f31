"""What the robot side needs of its link to the server: the transport's session, as a protocol.

``server.net.transport.Node`` implements it over Zenoh; the bridge is written against this
protocol only, so ``robots/`` does not import the server. Keys come from ``robots.wire.topics``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from robots.wire.mailboxes import CommandQueue, RejectCounter


class RobotLink(Protocol):
    """A session that validates what it receives (counted in ``rejects``) and publishes
    validated messages."""

    rejects: RejectCounter

    def publish(self, key: str, msg: Any, *, reliable: bool = True) -> None: ...

    def subscribe(self, key: str, kind: str, callback: Callable[[Any], None], *,
                  expect_robot: int | None = None) -> None: ...

    def command_queue(self, key: str, *, maxsize: int = 64,
                      clock: Callable[[], float] = ..., **kw: Any) -> CommandQueue: ...

    def liveliness(self, on_change: Callable[[str, bool], None] | None = None) -> Any: ...
