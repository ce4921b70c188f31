"""Compiled (numba) rest offsets of a turning tick's pair frame, for
:func:`controller.pair_frame.pair_frame`.

The arithmetic is numpy's, operation for operation, so both give the same floats: the heading
series unwrapped where it has no jump (``controller.series.unwrap``: each sample plus +0.0), its
change δ from now, the rate ω and its change ω̇ as ``controller.series.gradient`` makes them, and
o, ȯ, ö and the ZMP shifts as ``pair_frame._offset`` and ``pair_frame`` combine them. The
transcendentals (cos δ, sin δ) stay numpy's: the caller passes them. Nothing here checks its
inputs (the caller builds them).
"""

from __future__ import annotations

import math

import numpy as np

from controller.compiled import kernel

_HIGH = math.pi                 # np.unwrap's discontinuity (half its default period)


@kernel("Tuple((f8[::1], f8[::1], b1))(f8, Array(f8, 1, 'A', readonly=True))")
def rest_headings(yaw_now_rad: float, horizon_yaw_rad: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, bool]:
    """(the headings now and at the horizon's samples unwrapped, their change δ from now, True)
    (rad); (unset, unset, False) when a step between samples is not under π (a jump or a NaN:
    the caller unwraps with numpy)."""
    n = horizon_yaw_rad.shape[0] + 1
    yaws, delta = np.empty(n), np.empty(n)
    prev = yaw_now_rad
    for k in range(1, n):
        if not abs(horizon_yaw_rad[k - 1] - prev) < _HIGH:
            return yaws, delta, False
        prev = horizon_yaw_rad[k - 1]
    yaws[0] = yaw_now_rad
    for k in range(1, n):
        yaws[k] = horizon_yaw_rad[k - 1] + 0.0
    for k in range(n):
        delta[k] = yaws[k] - yaws[0]
    return yaws, delta, True


@kernel()
def _gradient(f: np.ndarray, spacing: float, out: np.ndarray) -> None:
    """``controller.series.gradient`` of ``f`` (n ≥ 3) into ``out``."""
    n = f.shape[0]
    two = 2. * spacing
    for k in range(1, n - 1):
        out[k] = (f[k + 1] - f[k - 1]) / two
    out[0] = (f[1] - f[0]) / spacing
    out[n - 1] = (f[n - 1] - f[n - 2]) / spacing


@kernel("Tuple((f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, :, ::1]))(f8[::1], f8[::1], f8[::1], "
        "f8, f8, Array(f8, 2, 'A', readonly=True))")
def rest_offsets(delta: np.ndarray, cos_delta: np.ndarray, sin_delta: np.ndarray,
                 sample_period_s: float, distance_m: float, zmp_acc_gain_s2: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(o, ȯ, ö (n, 2) of the rest offset L·(u(δ) − eₓ), the ZMP shifts (n, robot, axis)) for
    the heading changes δ (n ≥ 3, rad) and their cos and sin; ``zmp_acc_gain_s2`` (axis,
    robot) as :func:`controller.pair_frame.pair_frame` takes it."""
    n = delta.shape[0]
    rate, accel = np.empty(n), np.empty(n)
    _gradient(delta, sample_period_s, rate)
    _gradient(rate, sample_period_s, accel)
    pos, vel, acc = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
    shift = np.empty((n, 2, 2))
    for k in range(n):
        c, s, ns = cos_delta[k], sin_delta[k], -sin_delta[k]
        lr, r2 = distance_m * rate[k], rate[k] * rate[k]
        pos[k, 0], pos[k, 1] = distance_m * (c - 1.0), distance_m * s
        vel[k, 0], vel[k, 1] = lr * ns, lr * c
        acc[k, 0] = distance_m * (accel[k] * ns - r2 * c)
        acc[k, 1] = distance_m * (accel[k] * c - r2 * s)
        for a in range(2):
            shift[k, 0, a] = 0.0 + acc[k, a] * zmp_acc_gain_s2[a, 0]
            shift[k, 1, a] = pos[k, a] + acc[k, a] * zmp_acc_gain_s2[a, 1]
    return pos, vel, acc, shift
