"""A fake NAOqi robot: the real ``qi`` library hosting ALMotion and ALMemory services in a
standalone service directory on 127.0.0.1, so the NAOqi backend's real client code is what runs.

Only the documented method names the backend uses exist. Joint angles follow ``setAngles`` targets
with a first-order lag; every call is recorded, and non-finite arguments are counted.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from typing import Any

from robots.backends.mock import STAND_POSE_RAD
from robots.backends.naoqi import BATTERY_KEY, FSR_KEYS, IMU_KEYS
from robots.nao_joints import LOLA_JOINTS


def _floats(values: Any) -> list[float]:
    return [float(x) for x in (values if isinstance(values, (list, tuple)) else [values])]


class FakeALMotion:
    """ALMotion with perfect-but-lagged joint tracking and an integrating walk."""

    def __init__(self, lag_s: float = 0.03) -> None:
        self._lock = threading.Lock()
        self._lag_s = lag_s
        self._q = dict(zip(LOLA_JOINTS, (float(x) for x in STAND_POSE_RAD)))
        self._target = dict(self._q)
        self._stiff = dict.fromkeys(LOLA_JOINTS, 0.0)
        self._t = time.monotonic()
        self.calls: list[tuple[str, tuple[Any, ...]]] = []
        self.nonfinite = 0
        self.walk_vel = [0.0, 0.0, 0.0]

    def _record(self, name: str, *args: Any) -> None:
        flat: list[Any] = []
        for a in args:
            flat.extend(a if isinstance(a, (list, tuple)) else [a])
        if any(isinstance(x, float) and not math.isfinite(x) for x in flat):
            self.nonfinite += 1
        self.calls.append((name, args))

    def _advance(self) -> None:
        now = time.monotonic()
        a = 1.0 - math.exp(-(now - self._t) / self._lag_s)
        self._t = now
        for n in self._q:
            self._q[n] += a * (self._target[n] - self._q[n])

    def _names(self, names: Any) -> list[str]:
        if names in ("Body", "Joints"):
            return list(LOLA_JOINTS)
        return [names] if isinstance(names, str) else list(names)

    def wakeUp(self) -> None:
        with self._lock:
            self._record("wakeUp")
            self._stiff = dict.fromkeys(LOLA_JOINTS, 1.0)

    def rest(self) -> None:
        with self._lock:
            self._record("rest")
            self._stiff = dict.fromkeys(LOLA_JOINTS, 0.0)

    def setFallManagerEnabled(self, enabled: bool) -> None:
        with self._lock:
            self._record("setFallManagerEnabled", enabled)

    def setStiffnesses(self, names: Any, stiffnesses: Any) -> None:
        with self._lock:
            self._record("setStiffnesses", names, stiffnesses)
            names_l, values = self._names(names), _floats(stiffnesses)
            values = values * len(names_l) if len(values) == 1 else values
            for n, v in zip(names_l, values):
                if math.isfinite(v):
                    self._stiff[n] = min(max(v, 0.0), 1.0)

    def getStiffnesses(self, names: Any) -> list[float]:
        with self._lock:
            return [self._stiff[n] for n in self._names(names)]

    def setAngles(self, names: Any, angles: Any, fractionMaxSpeed: float) -> None:
        with self._lock:
            self._record("setAngles", names, angles, fractionMaxSpeed)
            self._advance()
            for n, v in zip(self._names(names), _floats(angles)):
                if math.isfinite(v):
                    self._target[n] = v

    def getAngles(self, names: Any, useSensors: bool) -> list[float]:
        with self._lock:
            self._advance()
            src = self._q if useSensors else self._target
            return [src[n] for n in self._names(names)]

    def move(self, x: float, y: float, theta: float) -> None:
        with self._lock:
            self._record("move", x, y, theta)
            self.walk_vel = [float(x), float(y), float(theta)]

    def moveTo(self, x: float, y: float, theta: float) -> None:
        with self._lock:
            self._record("moveTo", x, y, theta)

    def setFootSteps(self, legNames: Any, footSteps: Any, timeList: Any,
                     clearExisting: bool) -> None:
        with self._lock:
            self._record("setFootSteps", legNames, footSteps, timeList, clearExisting)

    def stopWalk(self) -> None:
        with self._lock:
            self._record("stopWalk")
            self.walk_vel = [0.0, 0.0, 0.0]

    def getRobotPosition(self, useSensors: bool) -> list[float]:
        return [0.0, 0.0, 0.0]

    def getCOM(self, name: str, space: int, useSensors: bool) -> list[float]:
        return [0.01, 0.0, 0.30]

    def getTransform(self, name: str, space: int, useSensors: bool) -> list[float]:
        return [1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0]


class FakeALMemory:
    """ALMemory with the FSR, inertial and battery keys (all FSRs share the weight evenly)."""

    def __init__(self) -> None:
        self.data: dict[str, Any] = dict.fromkeys(FSR_KEYS, 5.3 * 9.81 / 8)
        self.data.update(dict.fromkeys(IMU_KEYS, 0.0))
        self.data[IMU_KEYS[-1]] = -9.81
        self.data[BATTERY_KEY] = 0.9

    def getData(self, key: str) -> Any:
        return self.data[key]

    def getListData(self, keys: Any) -> list[Any]:
        return [self.data.get(k) for k in keys]

    def insertData(self, key: str, value: Any) -> None:
        self.data[key] = value


def free_port() -> int:
    """A free TCP port on 127.0.0.1."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class FakeNaoqi:
    """A standalone qi service directory on ``tcp://127.0.0.1:PORT`` serving the fakes.
    Context manager; ``url`` is what the backend connects to."""

    def __init__(self, port: int | None = None, lag_s: float = 0.03) -> None:
        self.url = f"tcp://127.0.0.1:{port or free_port()}"
        self.motion = FakeALMotion(lag_s)
        self.memory = FakeALMemory()
        self._session: Any = None

    def __enter__(self) -> FakeNaoqi:
        import qi
        self._session = qi.Session()
        try:
            self._session.listenStandalone(self.url)
            self._session.registerService("ALMotion", self.motion)
            self._session.registerService("ALMemory", self.memory)
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        session, self._session = self._session, None
        if session is not None:
            try:
                session.close()
            except Exception:      # noqa: BLE001 - libqi raises bare RuntimeError and others; closing must finish
                pass
            time.sleep(0.05)     # libqi can abort at interpreter exit while its threads wind down
