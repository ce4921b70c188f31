"""The bridge's joint targets: the last ones sent, a joint command's ramp, and their limits.

Every target sent moves each joint at most its velocity limit times the cycle's duration
(taken as 1–50 ms) from the last one sent and stays within the joint's range; stiffness stays
within 0..1. A joint command is reached linearly over the command stream's period, from where
the previous one was going. Before the first frame (or after :meth:`JointTargets.forget`) the
targets are the measured posture.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from robots.backends.base import SensorFrame
from robots.bridge_kernels import limit_targets
from robots.nao_joints import JOINT_LIMITS_RAD, JOINT_VEL_LIMITS_RAD_S

JOINT_LO_RAD = np.array([lo for lo, _ in JOINT_LIMITS_RAD])
JOINT_HI_RAD = np.array([hi for _, hi in JOINT_LIMITS_RAD])
JOINT_VEL_MAX_RAD_S = np.array(JOINT_VEL_LIMITS_RAD_S)
_F64 = np.dtype(np.float64)


def _floats(a: np.ndarray) -> np.ndarray:
    """``a`` as a C-contiguous float64 array (itself when it is one, a compiled kernel's too)."""
    if type(a) is np.ndarray and a.dtype == _F64 and a.flags.c_contiguous:
        return a
    return np.ascontiguousarray(a, dtype=float)


@dataclasses.dataclass(frozen=True)
class JointRamp:
    """A joint command's ramp from ``start_rad`` to ``target_rad`` over ``period_s`` from
    ``t0_s`` (the bridge's clock, s)."""
    start_rad: np.ndarray
    target_rad: np.ndarray
    t0_s: float
    period_s: float

    def at(self, t_s: float) -> np.ndarray:
        """The ramp's joint angles (rad) at ``t_s``; the target once the period is over."""
        a = min(1.0, (t_s - self.t0_s) / self.period_s)
        return self.start_rad + (self.target_rad - self.start_rad) * a


class JointTargets:
    """The joint targets last sent (``q_rad``, stiffness ``k``, at ``t_s``) and the ramp of
    the active joint command (None: none)."""

    def __init__(self) -> None:
        self.q_rad: np.ndarray | None = None
        self.k: np.ndarray | None = None
        self.t_s = 0.0
        self.ramp: JointRamp | None = None
        self._limited = False            # q_rad and k are what limited() gave (its fixed point)
        self._held: tuple[np.ndarray, np.ndarray] | None = None    # held()'s last copies
        self._out: tuple[np.ndarray, np.ndarray] | None = None     # limited()'s last output

    def forget(self) -> None:
        """Hold the measured posture of the next frame (a reconnect, a world reset)."""
        self.q_rad = self.k = None
        self._limited = False

    def held(self, frame: SensorFrame, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the last targets (rad, 0..1); the measured ones if there are none."""
        if self.q_rad is None or self.k is None:
            self.q_rad, self.k = frame.joint_pos_rad.copy(), frame.joint_stiffness.copy()
            self.t_s = t_s
            self._limited = False
        self._held = (self.q_rad.copy(), self.k.copy())
        return self._held

    def aim(self, joint_pos_rad: list[float], recv_s: float, period_s: float) -> None:
        """Ramp to ``joint_pos_rad`` (clipped to the joints' range) over ``period_s`` from
        ``recv_s``, starting where the previous ramp was going (a no-op before any target)."""
        if self.q_rad is None:
            return
        target = np.clip(np.array(joint_pos_rad), JOINT_LO_RAD, JOINT_HI_RAD)
        start = self.ramp.target_rad if self.ramp is not None else self.q_rad.copy()
        self.ramp = JointRamp(start, target, recv_s, period_s)

    def limited(self, q: np.ndarray, k: np.ndarray, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """``q`` (rad) within the velocity limits from the last targets and the joints' range,
        ``k`` within 0..1, for a send at ``t_s``."""
        if self._unchanged(q, k):        # the last targets held: what limiting them gives
            self._out = (q, k)
            return self._out
        dt_s = min(max(float(t_s - self.t_s), 1e-3), 0.05)
        assert self.q_rad is not None
        q, k = _floats(q), _floats(k)
        if q.shape != self.q_rad.shape or k.ndim != 1:
            raise ValueError(f"joint targets of shape {q.shape} and {k.shape}: need "
                             f"{self.q_rad.shape} and a vector")
        self._out = (np.empty(len(q)), np.empty(len(k)))
        limit_targets(q, k, _floats(self.q_rad), dt_s, JOINT_VEL_MAX_RAD_S, JOINT_LO_RAD,
                      JOINT_HI_RAD, *self._out)
        return self._out

    def _unchanged(self, q: np.ndarray, k: np.ndarray) -> bool:
        """Whether ``q`` is :meth:`held`'s copy and ``q`` and ``k`` are, to the bit, targets
        that :meth:`limited` gave (``k`` held, or a command's same stiffness again): limiting
        them again gives them (within the range, no step)."""
        held = self._held
        return (self._limited and held is not None and q is held[0]
                and q.tobytes() == self.q_rad.tobytes() and k.dtype == self.k.dtype
                and k.tobytes() == self.k.tobytes())

    def sent(self, q: np.ndarray, k: np.ndarray, t_s: float) -> None:
        """``q`` (rad) and ``k`` were sent at ``t_s``."""
        out = self._out
        self._limited = out is not None and q is out[0] and k is out[1]
        self.q_rad, self.k, self.t_s = q, k, t_s
