"""The checks of a tick's inputs to the centralized controller (:mod:`controller.mpc`): a
non-finite or misshapen state or reference gives an error and no command. Cheap on the tick:
one finiteness reduction over every array, the array-by-array message only when it fails."""

from __future__ import annotations

import math

import numpy as np

from controller.model import AXES, NX
from controller.mpc_types import AxisReference


def plain_inputs(state: dict, ref: dict, n: int) -> bool:
    """Whether both axes have a float (6,) state and a float (n, 2) ZMP reference without
    bounds: what the compiled closed form takes (anything else goes the general way)."""
    if not (isinstance(state, dict) and isinstance(ref, dict)):
        return False
    for ax in AXES:
        st, r = state.get(ax), ref.get(ax)
        if (not isinstance(st, np.ndarray) or st.shape != (NX,) or st.dtype != np.float64
                or not isinstance(r, AxisReference) or r.zmp_min_m is not None
                or r.zmp_max_m is not None):
            return False
        zr = r.zmp_ref_m
        if not isinstance(zr, np.ndarray) or zr.shape != (n, 2) or zr.dtype != np.float64:
            return False
    return True


def inputs_error(state: dict, ref: dict, n: int) -> str | None:
    """Why the tick's states and references are unusable (None when they are fine): one
    finiteness reduction over all of them, the array-by-array check only when it fails."""
    total = 0.0
    for ax in AXES:
        if ax not in state or ax not in ref:
            return f"missing state or reference for axis {ax}"
        r = ref[ax]
        for arr, shape in ((state[ax], (NX,)), (r.zmp_ref_m, (n, 2)), (r.zmp_min_m, (n, 2)),
                           (r.zmp_max_m, (n, 2))):
            if arr is None:
                continue
            if not isinstance(arr, np.ndarray) or arr.shape != shape:
                return first_error(state, ref, n)
            total += float(arr.sum())
    return None if math.isfinite(total) else first_error(state, ref, n)


def first_error(state: dict, ref: dict, n: int) -> str | None:
    for ax in AXES:
        r = ref[ax]
        for name, arr, shape in ((f"state[{ax}]", state[ax], (NX,)),
                                 (f"ref[{ax}].zmp_ref_m", r.zmp_ref_m, (n, 2)),
                                 (f"ref[{ax}].zmp_min_m", r.zmp_min_m, (n, 2)),
                                 (f"ref[{ax}].zmp_max_m", r.zmp_max_m, (n, 2))):
            err = _check(name, arr, shape)
            if err is not None:
                return err
    return None


def _check(name: str, arr: np.ndarray | None, shape: tuple[int, ...]) -> str | None:
    """Why ``arr`` is not a finite array of ``shape`` (None when it is, or is absent)."""
    if arr is None:
        return None
    if not isinstance(arr, np.ndarray) or arr.shape != shape:
        return f"{name} must be an array of shape {shape}, got {np.shape(arr)}"
    if not finite_sum(arr):
        return f"{name} contains non-finite values"
    return None


def finite_sum(arr: np.ndarray) -> bool:
    """All finite, in one reduction: a NaN or an infinity (or an overflow) makes the sum
    non-finite. A tick checks a dozen arrays, and starts with cold caches."""
    return math.isfinite(float(arr.sum()))
