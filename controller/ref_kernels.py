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

import numpy as np

from controller.compiled import kernel


@kernel()
def _fill(rows, split, t0_s, period_s, staircase, k0, ref, ds):
    """Samples k0 … len(ref)−1 (at t0_s + k·period_s) of both robots into ``ref``, ``ds``."""
    for i in range(2):
        first = 0 if i == 0 else split
        last = (split if i == 0 else rows.shape[0]) - 1
        j = first
        for k in range(k0, ref.shape[0]):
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


@kernel("Tuple((f8[:, :, ::1], f8[:, :, ::1], f8[:, :, ::1], b1[:, ::1]))(f8[:, ::1], i8, f8, f8, i8, b1)")
def sample_knots(rows: np.ndarray, split: int, t0_s: float, period_s: float, n: int,
                 staircase: bool):
    """Both robots' ZMP references at t0_s + k·period_s, k = 0 … n−1, from knot ``rows``
    (m, 7) = (t_start, t_end, double support, z0 x, z0 y, z1 x, z1 y), robot 1's the first
    ``split`` rows and robot 2's the rest, each robot's in time order. Returns (zmp_ref (n, 2,
    2), zmp_min (n, 2, 2) = −inf, zmp_max = +inf, double_support (n, 2) bool)."""
    ref = np.empty((n, 2, 2))
    ds = np.empty((n, 2), dtype=np.bool_)
    _fill(rows, split, t0_s, period_s, staircase, 0, ref, ds)
    return ref, np.full((n, 2, 2), -np.inf), np.full((n, 2, 2), np.inf), ds


@kernel("Tuple((f8[:, :, ::1], b1[:, ::1]))(f8[:, ::1], i8, f8, f8, b1, i8, f8[:, :, ::1], b1[:, ::1])")
def resample_from(rows: np.ndarray, split: int, t0_s: float, period_s: float, staircase: bool,
                  k0: int, old_ref: np.ndarray, old_ds: np.ndarray):
    """``old_ref``, ``old_ds`` (sampled at t0_s + k·period_s) with samples k0 on re-made from
    knot ``rows`` (as :func:`sample_knots`); copies, the old arrays are left as they are."""
    ref = old_ref.copy()
    ds = old_ds.copy()
    _fill(rows, split, t0_s, period_s, staircase, k0, ref, ds)
    return ref, ds
