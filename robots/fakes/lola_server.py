"""A fake of the robot end of LoLA: a UNIX stream socket server speaking the real protocol.

Every 12 ms it sends one msgpack sensor map with all the documented fields (floats as float32,
≈ 900 bytes) and reads the client's answers (``Position``[25], ``Stiffness``[25]). Received
positions are applied with a first-order lag ``lag_s``; every answer is recorded, and malformed or
non-finite ones are counted (and not applied).
"""

from __future__ import annotations

import math
import os
import shutil
import socket
import tempfile
import threading
import time
from collections import deque
from typing import Any

import msgpack

from robots.backends.mock import STAND_POSE_RAD
from robots.nao_joints import N_JOINTS

PERIOD_S = 0.012


class FakeLola:
    """Fake LoLA on ``socket_path`` (default: ``robocup`` in a fresh temp dir). Context manager."""

    def __init__(self, socket_path: str | None = None, lag_s: float = 0.03) -> None:
        self._tmpdir = None if socket_path else tempfile.mkdtemp(prefix="fake-lola-")
        self.socket_path = socket_path or os.path.join(self._tmpdir or "", "robocup")
        self.lag_s = lag_s
        self.position = [float(x) for x in STAND_POSE_RAD]
        self.stiffness = [0.0] * N_JOINTS
        self._target = list(self.position)
        self.received: deque[dict[str, Any]] = deque(maxlen=20_000)
        self.sent = 0
        self.last_sent_size = 0
        self.nonfinite = 0
        self.malformed = 0
        self.connections = 0
        self.paused = False            # True: stop sending sensor maps (a hung robot end)
        self.fsr = [6.5] * 8           # N per FSR: what the feet carry (the force observer's input)
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._server: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._client: socket.socket | None = None

    def __enter__(self) -> FakeLola:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> None:
        self._server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._server.bind(self.socket_path)
        self._server.listen(1)
        self._server.settimeout(0.05)
        self._thread = threading.Thread(target=self._run, name="fake-lola", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        for s in (self._client, self._server):
            if s is not None:
                try:
                    s.close()
                except OSError:
                    pass
        if self._tmpdir:
            shutil.rmtree(self._tmpdir, ignore_errors=True)
        elif os.path.exists(self.socket_path):
            os.unlink(self.socket_path)

    def drop_client(self) -> None:
        """Close the current client connection (the robot end restarting)."""
        with self._lock:
            if self._client is not None:
                self._client.close()
                self._client = None

    def sensor_map(self) -> dict[str, Any]:
        """One sensor map as LoLA sends it."""
        with self._lock:
            pos, stiff = list(self.position), list(self.stiffness)
        return {
            "Stiffness": stiff, "Position": pos, "Temperature": [35.0] * N_JOINTS,
            "Current": [0.05] * N_JOINTS, "Battery": [0.9, 0.0, -1.2, 30.0],
            "Accelerometer": [0.0, 0.0, -9.81], "Gyroscope": [0.0, 0.0, 0.0],
            "Angles": [0.0, 0.0], "Sonar": [2.55, 2.55], "FSR": list(self.fsr),
            "Touch": [0.0] * 14, "Status": [0] * N_JOINTS,
            "RobotConfig": ["P0000074A04S8C700011", "6.0.0", "P0000074A07S96Y00019", "6.0.0"]}

    def _apply(self, msg: Any) -> None:
        self.received.append(msg)
        if not isinstance(msg, dict):
            self.malformed += 1
            return
        pos, stiff = msg.get("Position"), msg.get("Stiffness")
        if not (isinstance(pos, list) and isinstance(stiff, list)
                and len(pos) == N_JOINTS and len(stiff) == N_JOINTS
                and all(isinstance(x, float) for x in pos + stiff)):
            self.malformed += 1
            return
        if not all(math.isfinite(x) for x in pos + stiff):
            self.nonfinite += 1
            return
        with self._lock:
            self._target = pos
            self.stiffness = stiff

    def _step_joints(self, dt: float) -> None:
        a = 1.0 - math.exp(-dt / self.lag_s) if self.lag_s > 0 else 1.0
        with self._lock:
            self.position = [q + a * (t - q) for q, t in zip(self.position, self._target)]

    def _run(self) -> None:
        unpacker = msgpack.Unpacker(raw=False)
        next_t = time.monotonic()
        while not self._stop.is_set():
            if self._client is None:
                try:
                    client, _ = self._server.accept()   # type: ignore[union-attr]
                except (TimeoutError, OSError):
                    continue
                client.setblocking(False)
                with self._lock:
                    self._client = client
                self.connections += 1
                unpacker = msgpack.Unpacker(raw=False)
                next_t = time.monotonic()
            next_t += PERIOD_S
            time.sleep(max(0.0, next_t - time.monotonic()))
            self._step_joints(PERIOD_S)
            try:
                while True:                     # read every answer that has arrived
                    data = self._client.recv(65536)
                    if not data:
                        raise ConnectionError("client closed")
                    unpacker.feed(data)
            except BlockingIOError:
                pass
            except (OSError, AttributeError):
                self.drop_client()
                continue
            for msg in unpacker:
                self._apply(msg)
            if self.paused:
                continue
            payload = msgpack.packb(self.sensor_map(), use_single_float=True)
            try:
                self._client.sendall(payload)
                self.sent += 1
                self.last_sent_size = len(payload)
            except (OSError, AttributeError):
                self.drop_client()
