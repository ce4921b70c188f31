"""Operator inputs (goal, parameters, e-stop) collected from Zenoh callbacks and handed to the
60 Hz loop at a tick boundary. Callbacks only validate and enqueue; they never touch the
controller, so the loop never waits on the network or on a browser."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

from robots.wire import schemas


@dataclass
class OperatorInbox:
    """Latest goal, accumulated parameter changes, e-stop requests; thread-safe."""

    _lock: threading.Lock = field(default_factory=threading.Lock)
    _goal: schemas.Goal | None = None
    _params: dict[str, float] = field(default_factory=dict)
    _params_from: str = ""
    _estop: list[schemas.EStop] = field(default_factory=list)

    def on_goal(self, msg: schemas.Goal) -> None:
        with self._lock:
            self._goal = msg

    def on_params(self, msg: schemas.Params) -> None:
        with self._lock:
            self._params.update(msg.values)
            self._params_from = msg.operator

    def on_estop(self, msg: schemas.EStop) -> None:
        with self._lock:
            self._estop.append(msg)

    def take(self) -> tuple[schemas.Goal | None, dict[str, float], str, list[schemas.EStop]]:
        """Everything received since the last call (the goal only once)."""
        with self._lock:
            goal, self._goal = self._goal, None
            params, self._params = self._params, {}
            estops, self._estop = self._estop, []
            return goal, params, self._params_from, estops
