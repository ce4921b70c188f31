"""LoLA backend (NAO6, NAOqi 2.8): msgpack maps over the UNIX stream socket ``/tmp/robocup``.

Every 12 ms LoLA sends one sensor map (``Position``[25], ``Stiffness``[25], ``FSR``[8],
``Angles``[2], ``Gyroscope``[3], ``Accelerometer``[3], ``Battery``[4], …); the client answers
with a map of ``Position``[25] and ``Stiffness``[25] in LoLA joint order (floats as float32).
LoLA has no walk engine: walking is joint targets computed by the server. Nor a fall manager:
on a fall the bridge's safe stop is all there is (docs/fall-detection.md).
"""

from __future__ import annotations

import select
import socket
import time

import msgpack
import numpy as np

from robots.backends.base import Backend, BackendError, SensorFrame
from robots.nao_joints import N_JOINTS

DEFAULT_SOCKET = "/tmp/robocup"
_SIZES = {"Position": N_JOINTS, "Stiffness": N_JOINTS, "FSR": 8, "Angles": 2,
          "Gyroscope": 3, "Accelerometer": 3, "Battery": 4}


def _array(msg: dict, key: str) -> np.ndarray:
    value = msg.get(key)
    if not isinstance(value, list) or len(value) != _SIZES[key]:
        raise BackendError(f"LoLA map field {key!r} missing or not {_SIZES[key]} long")
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise BackendError(f"LoLA map field {key!r}: {exc}") from None


class LolaBackend(Backend):
    """Client of LoLA at ``socket_path``; connects within ``connect_timeout_s``."""

    name = "lola"
    rate_hz = 1.0 / 0.012

    def __init__(self, socket_path: str = DEFAULT_SOCKET, connect_timeout_s: float = 2.0) -> None:
        self.socket_path = socket_path
        self.connect_timeout_s = connect_timeout_s
        self._sock: socket.socket | None = None
        self._unpacker = msgpack.Unpacker(raw=False, max_buffer_size=1 << 20)
        self.frames = 0
        self.skipped = 0              # stale sensor maps dropped to catch up with the newest

    def open(self) -> None:
        self.close()
        deadline = time.monotonic() + self.connect_timeout_s
        while True:
            sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            try:
                sock.connect(self.socket_path)
                break
            except OSError as exc:
                sock.close()
                if time.monotonic() >= deadline:
                    raise BackendError(f"cannot connect to LoLA at {self.socket_path}: {exc}") \
                        from None
                time.sleep(0.02)
        self._sock = sock
        self._unpacker = msgpack.Unpacker(raw=False, max_buffer_size=1 << 20)

    def close(self) -> None:
        sock, self._sock = self._sock, None
        if sock is not None:
            try:
                sock.close()
            except OSError:
                pass

    def _recv_into_unpacker(self, timeout_s: float) -> bool:
        assert self._sock is not None
        ready, _, _ = select.select([self._sock], [], [], max(timeout_s, 0.0))
        if not ready:
            return False
        try:
            data = self._sock.recv(65536)
        except OSError as exc:
            raise BackendError(f"LoLA socket: {exc}") from None
        if not data:
            raise BackendError("LoLA closed the socket")
        self._unpacker.feed(data)
        return True

    def read(self, timeout_s: float) -> SensorFrame:
        """The newest complete sensor map (older buffered ones are skipped)."""
        if self._sock is None:
            raise BackendError("LoLA is not connected")
        deadline = time.monotonic() + timeout_s
        latest = None
        while True:
            for msg in self._unpacker:
                if latest is not None:
                    self.skipped += 1
                latest = msg
            if latest is not None and not self._recv_into_unpacker(0.0):
                break
            if latest is None:
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not self._recv_into_unpacker(remaining):
                    raise BackendError(f"no LoLA sensor map within {timeout_s:.3f} s")
        if not isinstance(latest, dict):
            raise BackendError("LoLA sent something other than a map")
        self.frames += 1
        return SensorFrame(
            stamp_s=time.monotonic(), joint_pos_rad=_array(latest, "Position"),
            joint_stiffness=_array(latest, "Stiffness"), fsr_n=_array(latest, "FSR"),
            imu_angles_rad=_array(latest, "Angles"), gyro_rad_s=_array(latest, "Gyroscope"),
            accel_m_s2=_array(latest, "Accelerometer"),
            battery=float(np.clip(_array(latest, "Battery")[0], 0.0, 1.0)))

    def _write(self, positions: list[float], stiffness: list[float]) -> None:
        if self._sock is None:
            raise BackendError("LoLA is not connected")
        data = msgpack.packb({"Position": positions, "Stiffness": stiffness},
                             use_single_float=True)
        try:
            self._sock.sendall(data)
        except OSError as exc:
            raise BackendError(f"LoLA socket: {exc}") from None
