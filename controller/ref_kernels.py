"""Compiled (numba) sampling of the ZMP reference from support-phase knots: the re-sampling a
receding planner needs whenever its steps change (:func:`controller.planner_refs.zmp_reference`).

The arithmetic is :func:`controller.footsteps.interpolate_zmp`'s, operation for operation, so
both give the same floats: phase of t_k = the first whose end exceeds t_k (the last one beyond
them), s = (t_k − start) / span clipped to [0, 1] (1 in a zero-length phase; 0 or 1 about
mid-phase for the staircase style), z = (1 − s) z0 + s z1. One call does both robots and
allocates the whole track: a tick that re-samples runs one compiled function instead of a few
dozen numpy operations on cold caches. Nothing here checks its inputs (the callers build them).
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True)
def sample_knots(rows: np.ndarray, split: int, t0_s: float, period_s: float, n: int,
                 staircase: bool):
    """Both robots' ZMP references at t0_s + k·period_s, k = 0 … n−1, from knot ``rows``
    (m, 7) = (t_start, t_end, double support, z0 x, z0 y, z1 x, z1 y), robot 1's the first
    ``split`` rows and robot 2's the rest, each robot's in time order. Returns (zmp_ref (n, 2,
    2), zmp_min (n, 2, 2) = −inf, zmp_max = +inf, double_support (n, 2) bool)."""
    ref = np.empty((n, 2, 2))
    lo = np.full((n, 2, 2), -np.inf)
    hi = np.full((n, 2, 2), np.inf)
    ds = np.empty((n, 2), dtype=np.bool_)
    for i in range(2):
        first = 0 if i == 0 else split
        last = (split if i == 0 else rows.shape[0]) - 1
        j = first
        for k in range(n):
            t = t0_s + k * period_s
            while j <= last and rows[j, 1] <= t:      # searchsorted(ends, t, side="right")
                j += 1
            p = min(j, last)
            begin = rows[p, 0]
            span = rows[p, 1] - begin
            s = (t - begin) / span if span > 0 else 1.0
            s = min(max(s, 0.0), 1.0)
            if staircase:
                s = 1.0 if s >= 0.5 else 0.0
            ref[k, i, 0] = (1.0 - s) * rows[p, 3] + s * rows[p, 5]
            ref[k, i, 1] = (1.0 - s) * rows[p, 4] + s * rows[p, 6]
            ds[k, i] = rows[p, 2] != 0.0
    return ref, lo, hi, ds


def warm_up() -> None:
    """Compile (or load from numba's disk cache) the kernel off the tick path."""
    sample_knots(np.zeros((2, 7)), 1, 0.0, 0.01, 3, False)
