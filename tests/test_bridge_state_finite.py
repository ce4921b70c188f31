"""make_finite: the one check of an all-finite frame decides as the per-array rule does."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from robots.backends.base import SensorFrame
from robots.bridge_state import make_finite


def _frame() -> SensorFrame:
    return SensorFrame(stamp_s=1.0, joint_pos_rad=np.zeros(25), joint_stiffness=np.ones(25),
                       com_pos_m=np.zeros(2), torso_xyz_m=np.zeros(3), hand_force_n=np.ones(3))


def _per_array(frame: SensorFrame, previous: SensorFrame | None) -> int:
    """The rule, array by array: a non-finite one is the previous frame's or zeroed."""
    replaced = 0
    for f in dataclasses.fields(frame):
        v = getattr(frame, f.name)
        if isinstance(v, np.ndarray) and not np.isfinite(v).all():
            replaced += 1
            prev = None if previous is None else getattr(previous, f.name)
            setattr(frame, f.name, prev if prev is not None and prev.shape == v.shape
                    else np.nan_to_num(v, nan=0.0, posinf=0.0, neginf=0.0))
    return replaced


def test_make_finite_replaces_exactly_the_non_finite_arrays() -> None:
    rng = np.random.default_rng(11)
    names = ("joint_pos_rad", "fsr_n", "gyro_rad_s", "hand_force_n", "com_pos_m")
    with np.errstate(over="ignore"):
        for _ in range(500):
            a = _frame()
            for name in names:
                v = getattr(a, name)
                if rng.random() < 0.2:
                    v[rng.integers(len(v))] = rng.choice([np.nan, np.inf, -np.inf, 1e200])
            b = copy.deepcopy(a)
            prev = _frame() if rng.random() < 0.5 else None
            assert make_finite(a, prev) == _per_array(b, prev)
            for f in dataclasses.fields(a):
                x, y = getattr(a, f.name), getattr(b, f.name)
                assert np.asarray(x).tobytes() == np.asarray(y).tobytes(), f.name


def test_an_all_finite_frame_is_left_alone() -> None:
    f = _frame()
    arrays = {k: v for k, v in vars(f).items() if isinstance(v, np.ndarray)}
    assert make_finite(f, None) == 0
    assert all(getattr(f, k) is v for k, v in arrays.items())
