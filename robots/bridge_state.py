"""The bridge's state in and out: each sensor frame made finite, a RobotState made of it.

A non-finite sensor value is replaced by the previous frame's (zeros if it has none of that
shape), so nothing non-finite reaches the walker, the fall detector or the message. The
message's values are clipped to their physical ranges so a bad sensor value cannot make it
invalid. The hands' force is the backend's measurement when it has one (the physics); otherwise
the force observer's estimate from the FSRs (§8.2.1): vertically always, horizontally only while
``standing`` (walking, the CoM's acceleration and the swing foot's contact make the CoP
unreliable).
"""

from __future__ import annotations

import dataclasses
import functools
import threading
import time
from typing import Any

import numpy as np

from robots.backends.base import SensorFrame, cop_floats, fsr_reading
from robots.bridge_kernels import all_finite, state_ranges
from robots.force_observer import StanceGeometry, hand_force_xy_n, hand_force_z_n, stance_geometry
from robots.kinematics import default_kinematics
from robots.wire import schemas

_NO_VALUES = np.zeros(0)
ANGLE_MAX_RAD = 6.28         # a state's joint angles and targets within ±this
FORCE_MAX_N = 1e3            # its hands' force components within ±this
_STANCES_KEPT = 4            # the last joint vectors' stance kept (a robot's joints often repeat)
_stances: dict[bytes, StanceGeometry] = {}
_stances_lock = threading.Lock()


def _stance(q: np.ndarray) -> StanceGeometry:
    """:func:`~robots.force_observer.stance_geometry` of ``default_kinematics().forward(q)``,
    the same object again for the same joints (the encoders' counts stay put while a robot
    stands; only read, never changed)."""
    q = np.asarray(q)
    if q.dtype != np.float64 or q.shape != (25,):
        return stance_geometry(default_kinematics().forward(q))
    key = q.tobytes()
    with _stances_lock:                     # the bridges of a live pair cycle on their own threads
        stance = _stances.get(key)
    if stance is None:
        stance = stance_geometry(default_kinematics().forward(q))
        with _stances_lock:
            if len(_stances) >= _STANCES_KEPT:
                del _stances[next(iter(_stances))]
            _stances[key] = stance
    return stance


_F64 = np.dtype(np.float64)
_SCALARS = frozenset({float, int, bool, str, type(None)})   # a sensor frame's other fields' types


def _tup(a: np.ndarray | None) -> Any:
    """``a`` as a tuple of Python floats (None for None)."""
    if a is None:
        return None
    return tuple((a if type(a) is np.ndarray and a.dtype is _F64
                  else np.asarray(a, dtype=float)).tolist())


def _vector(a: np.ndarray | None) -> np.ndarray:
    """``a`` as a C-contiguous float64 vector (itself when it is one; None: no values)."""
    if a is None:
        return _NO_VALUES
    if type(a) is np.ndarray and a.dtype is _F64 and a.flags.c_contiguous:
        return a
    return np.ascontiguousarray(a, dtype=float)


def _in_ranges(frame: SensorFrame, targets: np.ndarray | None
               ) -> tuple[list[float], list[float], list[float] | None, list[float] | None]:
    """``frame``'s joint angles, stiffness and hands' force and the ``targets`` within their
    ranges (±:data:`ANGLE_MAX_RAD`, 0..1, ±:data:`FORCE_MAX_N`) as lists of Python floats
    (None for None): ``np.minimum(np.maximum(a, lo), hi)`` of each in one compiled pass."""
    joints, stiffness = _vector(frame.joint_pos_rad), _vector(frame.joint_stiffness)
    values = state_ranges(joints, stiffness, _vector(targets), _vector(frame.hand_force_n),
                          ANGLE_MAX_RAD, FORCE_MAX_N).tolist()
    a, b = len(joints), len(joints) + len(stiffness)
    c = len(values) if frame.hand_force_n is None else len(values) - len(frame.hand_force_n)
    return (values[:a], values[a:b], None if targets is None else values[b:c],
            None if frame.hand_force_n is None else values[c:])


@functools.lru_cache(maxsize=8)
def _field_names(cls: type) -> tuple[str, ...]:
    """The names of a dataclass's fields, in order."""
    return tuple(f.name for f in dataclasses.fields(cls))


def _all_finite(value: np.ndarray) -> bool:
    """Whether every element of ``value`` is finite (a float64 vector: one compiled pass)."""
    if value.ndim == 1 and value.dtype == _F64:
        return all_finite(np.ascontiguousarray(value))
    return bool(np.isfinite(value).all())


def make_finite(frame: SensorFrame, previous: SensorFrame | None) -> int:
    """Replace, in place, each of ``frame``'s arrays holding a non-finite value by
    ``previous``'s (if it has one of the same shape) or by the array with zeros for them.

    Returns:
        The number of arrays replaced.
    """
    arrays = [v for v in vars(frame).values() if type(v) not in _SCALARS]    # the arrays
    try:                                   # vectors of floats, all finite: one check
        flat = np.concatenate(arrays) if arrays else _NO_VALUES
    except (ValueError, TypeError):        # not all vectors (or not all arrays)
        flat = None
    if flat is not None and flat.ndim == 1 and flat.dtype == _F64 and all_finite(flat):
        return 0
    replaced = 0
    for name in _field_names(type(frame)):
        value = getattr(frame, name)
        if isinstance(value, np.ndarray) and not _all_finite(value):
            replaced += 1
            prev = None if previous is None else getattr(previous, name)
            fallback = prev if prev is not None and prev.shape == value.shape else None
            setattr(frame, name, fallback if fallback is not None else
                    np.nan_to_num(value, nan=0.0, posinf=0.0, neginf=0.0))
    return replaced


def robot_state(frame: SensorFrame, *, robot: int, seq: int, backend: str, safety: str,
                estop: bool, targets: np.ndarray | None, standing: bool, mass_kg: float,
                last_cmd_seq: int, cmd_rejected: int, cmd_overflow: int,
                stop_reason: str, fallen: bool = False) -> schemas.RobotState:
    """The state of ``frame``; ``targets``: the joint targets last sent (None: not reported);
    ``fallen``: a fall is latched (:mod:`robots.fall_detector`)."""
    reading = fsr_reading(frame.fsr_n)
    cops = cop_floats(frame.fsr_n, reading)
    cop_l, cop_r, f_l, f_r = cops
    joints, stiffness, targets_rad, hand = _in_ranges(frame, targets)
    hand_xy = (hand[0], hand[1]) if hand is not None else None
    if hand is None and standing and not frame.walking:
        hand_xy = hand_force_xy_n(frame.fsr_n, _stance(frame.joint_pos_rad), mass_kg,
                                  cops=cops)
    return schemas.RobotState(
        robot=robot, seq=seq, stamp_s=time.time(),
        joint_pos_rad=joints, joint_stiffness=stiffness, joint_target_rad=targets_rad,
        safety=safety, backend=backend, com_pos_m=_tup(frame.com_pos_m),
        com_vel_m_s=_tup(frame.com_vel_m_s), torso_xyz_m=_tup(frame.torso_xyz_m),
        torso_rpy_rad=_tup(frame.torso_rpy_rad), imu_angles_rad=_tup(frame.imu_angles_rad),
        gyro_rad_s=_tup(frame.gyro_rad_s), cop_left_m=cop_l, cop_right_m=cop_r,
        foot_force_n=(f_l, f_r), walking=frame.walking, estop=estop,
        hand_force_z_n=(hand_force_z_n(frame.fsr_n, mass_kg, reading=reading) if hand is None
                        else -hand[2]),
        hand_force_n=hand_xy, battery=frame.battery, last_cmd_seq=last_cmd_seq,
        cmd_rejected=cmd_rejected, cmd_overflow=cmd_overflow, stop_reason=stop_reason[:256],
        fallen=fallen, world_epoch=frame.world_epoch)
