"""A client's camera that follows the pair: each time the pair's centre has moved by more than
:data:`FOLLOW_STEP_M`, the camera (position and look-at) is translated by the same amount, so
the operator's own orbit and zoom are kept. *Recentre view* puts the camera back at its start
offset from the pair."""

from __future__ import annotations

from typing import Any

import numpy as np

FOLLOW_STEP_M = 0.01
START_OFFSET_M = np.array([-0.45, -1.6, 0.8])       # camera - look-at, as the console opens
LOOK_AT_HEIGHT_M = 0.15


class CameraFollow:
    """Follows ``centre`` for one client's ``camera`` while ``enabled``."""

    def __init__(self, camera: Any) -> None:
        self.camera = camera
        self.enabled = True
        self._last: np.ndarray | None = None

    def _ready(self) -> bool:
        try:                         # the browser has not reported its camera yet
            return self.camera.update_timestamp > 0
        except AssertionError:
            return False

    def update(self, centre: np.ndarray | None) -> None:
        if centre is None or not self._ready():
            return
        if self._last is None or not self.enabled:
            self._last = centre
            return
        delta = centre - self._last
        if float(np.linalg.norm(delta)) >= FOLLOW_STEP_M:
            self.camera.position = np.asarray(self.camera.position) + delta   # moves look_at too
            self._last = centre

    def recentre(self, centre: np.ndarray | None) -> None:
        if centre is None or not self._ready():
            return
        look = centre + (0.0, 0.0, LOOK_AT_HEIGHT_M)
        self.camera.position = look + START_OFFSET_M
        self.camera.look_at = look
        self._last = centre
