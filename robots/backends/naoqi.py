"""NAOqi backend (NAO V5, NAOqi ≤ 2.1) through the official ``qi`` package.

``qi.Session().connect("tcp://IP:9559")``; ALMotion ``setAngles`` (non-blocking),
``setStiffnesses``, ``getAngles(names, useSensors)``, ``move``, ``stopWalk``, ``setFootSteps``,
``getCOM``, ``getRobotPosition``; ALMemory ``getListData`` for FSRs, IMU and battery. Every call
has a timeout. While ALMotion walks, only head and arm targets are sent (the engine owns legs).
ALMotion's fall manager is left on (``setFallManagerEnabled`` is never called): on a fall it
takes the protective posture itself, while the bridge's own detection stops and reports it
(docs/nao-facts.md, docs/fall-detection.md).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from robots.backends.base import Backend, BackendCapabilities, BackendError, CyclePacer, SensorFrame
from robots.nao_joints import LOLA_JOINTS

DEFAULT_URL = "tcp://127.0.0.1:9559"
FRAME_WORLD = 1
_DEV = "Device/SubDeviceList/"
FSR_KEYS = [f"{_DEV}{foot}/FSR/{c}/Sensor/Value" for foot in ("LFoot", "RFoot")
            for c in ("FrontLeft", "FrontRight", "RearLeft", "RearRight")]
IMU_KEYS = [f"{_DEV}InertialSensor/{k}/Sensor/Value"
            for k in ("AngleX", "AngleY", "GyroscopeX", "GyroscopeY", "GyroscopeZ",
                      "AccelerometerX", "AccelerometerY", "AccelerometerZ")]
BATTERY_KEY = f"{_DEV}Battery/Charge/Sensor/Value"
MEMORY_KEYS = FSR_KEYS + IMU_KEYS + [BATTERY_KEY]
LEG_JOINTS = frozenset(range(7, 18))      # LHipYawPitch … RAnkleRoll in LoLA order


class NaoqiBackend(Backend):
    """Client of NAOqi at ``url``; sensor cycle ``rate_hz`` (ALMotion's own cycle is 10 ms)."""

    name = "naoqi"
    capabilities = BackendCapabilities(walk_engine=True)

    def __init__(self, url: str = DEFAULT_URL, rate_hz: float = 50.0,
                 fraction_max_speed: float = 0.5, call_timeout_s: float = 0.2) -> None:
        self.url = url
        self.rate_hz = rate_hz
        self.fraction_max_speed = fraction_max_speed
        self.call_timeout_ms = int(call_timeout_s * 1000)
        self._session: Any = None
        self._motion: Any = None
        self._memory: Any = None
        self._pacer = CyclePacer(rate_hz)
        self._walking = False
        self._sent_stiffness: list[float] | None = None
        self._stiffness: Any = None
        self._cycle = 0

    def _call(self, service: Any, method: str, *args: Any) -> Any:
        if service is None:
            raise BackendError("NAOqi is not connected")
        try:
            return getattr(service, method)(*args, _async=True).value(self.call_timeout_ms)
        except BackendError:
            raise
        except Exception as exc:          # qi raises RuntimeError for timeouts and errors
            raise BackendError(f"ALMotion/ALMemory {method}: {exc}") from None

    def open(self) -> None:
        import qi  # optional dependency: only this backend needs it
        self.close()
        try:
            session = qi.Session()
            session.connect(self.url)
            self._motion = session.service("ALMotion")
            self._memory = session.service("ALMemory")
            self._session = session
        except Exception as exc:          # noqa: BLE001 - qi raises RuntimeError and others: all mean unreachable
            raise BackendError(f"cannot reach NAOqi at {self.url}: {exc}") from None
        self._pacer.reset()
        self._sent_stiffness = self._stiffness = None

    def close(self) -> None:
        session, self._session = self._session, None
        self._motion = self._memory = None
        if session is not None:
            try:
                session.close()
            except Exception:             # noqa: BLE001 - close never raises
                pass
            time.sleep(0.05)     # libqi can abort at interpreter exit while its threads wind down

    def read(self, timeout_s: float) -> SensorFrame:
        self._pacer.wait(timeout_s)
        q = self._call(self._motion, "getAngles", list(LOLA_JOINTS), True)
        mem = self._call(self._memory, "getListData", MEMORY_KEYS)
        com = self._call(self._motion, "getCOM", "Body", FRAME_WORLD, True)
        pose = self._call(self._motion, "getRobotPosition", True)
        self._cycle += 1
        if self._stiffness is None or self._cycle % 10 == 0:      # changes rarely: poll slower
            self._stiffness = self._call(self._motion, "getStiffnesses", list(LOLA_JOINTS))
        stiff = self._stiffness
        try:
            m = np.array(mem, dtype=float)
            frame = SensorFrame(
                stamp_s=time.monotonic(), joint_pos_rad=np.array(q, dtype=float),
                joint_stiffness=np.array(stiff, dtype=float), fsr_n=m[0:8],
                imu_angles_rad=m[8:10], gyro_rad_s=m[10:13], accel_m_s2=m[13:16],
                battery=float(np.clip(m[16], 0.0, 1.0)), com_pos_m=np.array(com[:2], dtype=float),
                torso_xyz_m=np.array([pose[0], pose[1], com[2]], dtype=float),
                torso_rpy_rad=np.array([0.0, 0.0, pose[2]], dtype=float), walking=self._walking)
        except (TypeError, ValueError, IndexError) as exc:
            raise BackendError(f"unexpected NAOqi sensor data: {exc}") from None
        if frame.joint_pos_rad.shape != (len(LOLA_JOINTS),) or m.shape != (len(MEMORY_KEYS),):
            raise BackendError("unexpected NAOqi array sizes")
        return frame

    def _write(self, positions: list[float], stiffness: list[float]) -> None:
        idx = [i for i in range(len(LOLA_JOINTS)) if not (self._walking and i in LEG_JOINTS)]
        names = [LOLA_JOINTS[i] for i in idx]
        if self._sent_stiffness is None or max(
                abs(a - b) for a, b in zip(stiffness, self._sent_stiffness)) > 1e-3:
            self._call(self._motion, "setStiffnesses", names, [stiffness[i] for i in idx])
            self._sent_stiffness = list(stiffness)
        self._call(self._motion, "setAngles", names, [positions[i] for i in idx],
                   self.fraction_max_speed)

    def walk(self, vx_m_s: float, vy_m_s: float, wz_rad_s: float) -> None:
        self._call(self._motion, "move", float(vx_m_s), float(vy_m_s), float(wz_rad_s))
        self._walking = True

    def stop_walk(self) -> None:
        if self._walking:
            self._walking = False
            self._call(self._motion, "stopWalk")

    def footsteps(self, steps: Sequence[Any]) -> None:
        """``setFootSteps(legNames, footSteps [x, y, θ], timeList, clearExisting)``."""
        legs = ["LLeg" if s.side == "L" else "RLeg" for s in steps]
        poses = [[float(s.x_m), float(s.y_m), float(s.yaw_rad)] for s in steps]
        times = [float(s.t_s) for s in steps]
        self._call(self._motion, "setFootSteps", legs, poses, times, True)
        self._walking = True
