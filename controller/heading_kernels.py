"""Compiled (numba) soles' yaws of a turning plan over a tick's horizon, for
:func:`controller.pair_frame.planned_yaw`.

The arithmetic is numpy's, operation for operation, so both give the same floats: a step's phase
s = (t − lift) / span clipped to [0, 1] (a NaN kept, as ``np.clip``), h = s · s · (3 − 2 s)
(``controller.footsteps.swing_fraction``), and each sole's yaw y0 + h · turn of the last step
lifted by t in the plan's order (the one whose write a step-by-step fill keeps); the times
that repeat a yaw (the same step, the same phase) share it, so that the headings'
transcendentals, which stay numpy's (:func:`controller.pair_frame.planned_yaw`), run once per
distinct yaw. Nothing here checks its inputs (the caller builds them).
"""

from __future__ import annotations

import math

import numpy as np

from controller.compiled import kernel

_HIGH = math.pi                 # np.unwrap's discontinuity (half its default period)

_IN = "Array(f8, {}, 'A', readonly=True)"       # a plan's arrays may be read-only views


@kernel(f"Tuple((f8[:, :, ::1], i8[::1]))({_IN.format(1)}, {_IN.format(1)}, {_IN.format(1)}, "
        f"{_IN.format(3)}, {_IN.format(3)}, {_IN.format(2)})")
def turned_soles(times: np.ndarray, lifts: np.ndarray, spans: np.ndarray, y0: np.ndarray,
                 turn: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The soles' yaws (rad) at ``times`` (T,) s, each distinct one once: (the yaws (M, 2 robots,
    2 sides), which of them each time has (T,)). A time has ``start``'s (2, 2) until a step
    lifts, then the last lifted one's y0 + swing_fraction · turn (``y0``, ``turn`` (2, 2,
    steps): each step's ``sole_turn_rad``; ``lifts``, ``spans`` (steps,) s); consecutive times
    of the same step and phase (standing, or a swing's clipped end) share one."""
    n = times.shape[0]
    out = np.empty((max(n, 1), 2, 2))
    index = np.empty(n, np.int64)
    m, last_k, last_x = 0, -2, 0.0
    for j in range(n):
        t = times[j]
        k = -1
        for s in range(lifts.shape[0]):
            if t >= lifts[s]:
                k = s
        x = 0.0
        if k >= 0:
            x = (t - lifts[k]) / spans[k]
            if x < 0.0:
                x = 0.0
            elif x > 1.0:
                x = 1.0
        if m > 0 and k == last_k and (k < 0 or x == last_x):      # a NaN phase is never equal
            index[j] = m - 1
            continue
        if k < 0:
            for r in range(2):
                for side in range(2):
                    out[m, r, side] = start[r, side]
        else:
            h = x * x * (3.0 - 2.0 * x)
            for r in range(2):
                for side in range(2):
                    out[m, r, side] = y0[r, side, k] + h * turn[r, side, k]
        index[j] = m
        m, last_k, last_x = m + 1, k, x
    return out[:m], index


@kernel("Tuple((f8[::1], f8[::1]))(Array(f8, 2, 'C', readonly=True), "
        "Array(f8, 2, 'C', readonly=True))")
def pair_sums(sin: np.ndarray, cos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Σ sin, Σ cos) (R,) over the pairs (R, 2) of angles' sines and cosines, a circular mean's
    arctan2 arguments: ``sin[:, 0] + sin[:, 1]`` as numpy adds them."""
    n = sin.shape[0]
    s, c = np.empty(n), np.empty(n)
    for r in range(n):
        s[r] = sin[r, 0] + sin[r, 1]
        c[r] = cos[r, 0] + cos[r, 1]
    return s, c


@kernel("Tuple((f8[::1], b1))(Array(f8, 1, 'C', readonly=True), Array(i8, 1, 'C', readonly=True))")
def spread_headings(headings: np.ndarray, index: np.ndarray) -> tuple[np.ndarray, bool]:
    """(``headings[index]`` unwrapped, True) (rad) where the series has no jump, as
    ``controller.series.unwrap`` makes it then (each sample after the first plus +0.0);
    (unset, False) when a step between samples is not under π (a jump or a NaN: the caller
    unwraps with numpy)."""
    n = index.shape[0]
    out = np.empty(n)
    for j in range(n):
        out[j] = headings[index[j]]
        if j > 0:
            if not abs(out[j] - out[j - 1]) < _HIGH:
                return out, False
    for j in range(1, n):
        out[j] += 0.0
    return out, True
