"""Operator inputs (goal, parameters, e-stop, a world edit) collected from Zenoh callbacks and handed to the
60 Hz loop at a tick boundary. Callbacks only validate and enqueue; they never touch the
controller, so the loop never waits on the network or on a browser.

Goals and e-stops keep their order of arrival: a goal sent while the e-stop was latched and the
release that followed it are taken in that order even when both arrive within one tick, so the
loop can refuse the goal (an e-stop's reset must not restart motion, ISO 13850)."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

from robots.wire import schemas

Motion = schemas.Goal | schemas.EStop


@dataclass
class OperatorInbox:
    """Goals and e-stop requests in arrival order, accumulated parameter changes; thread-safe.

    Consecutive goals collapse to the latest (latest wins between two e-stop messages)."""

    _lock: threading.Lock = field(default_factory=threading.Lock)
    _events: list[Motion] = field(default_factory=list)
    _params: dict[str, float] = field(default_factory=dict)
    _params_from: str = ""
    _world: schemas.WorldEdit | None = None

    def on_world(self, msg: schemas.WorldEdit) -> None:
        """A console's edited world (latest wins; the loop validates it like a world file)."""
        with self._lock:
            self._world = msg

    def take_world(self) -> schemas.WorldEdit | None:
        """The newest world edit since the last call, or None."""
        with self._lock:
            msg, self._world = self._world, None
            return msg

    def on_goal(self, msg: schemas.Goal) -> None:
        with self._lock:
            if self._events and isinstance(self._events[-1], schemas.Goal):
                self._events[-1] = msg
            else:
                self._events.append(msg)

    def on_params(self, msg: schemas.Params) -> None:
        with self._lock:
            self._params.update(msg.values)
            self._params_from = msg.operator

    def on_estop(self, msg: schemas.EStop) -> None:
        with self._lock:
            self._events.append(msg)

    def take(self) -> tuple[list[Motion], dict[str, float], str]:
        """Everything received since the last call: goals and e-stops in arrival order, the
        merged parameter changes and who sent the last of them."""
        with self._lock:
            events, self._events = self._events, []
            params, self._params = self._params, {}
            return events, params, self._params_from
