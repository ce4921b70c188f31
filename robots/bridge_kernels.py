"""Compiled (numba) clips and checks of the bridge: the velocity and range limits of one send, a
state's ranges, a sensor frame's finiteness and the checks a backend makes of a send.

One call does what ``np.clip`` does twice to the joints and once to the stiffness (see
:meth:`robots.bridge_targets.JointTargets.limited`), or once to each vector of the state message
(:mod:`robots.bridge_state`), element by element with numpy's own ``maximum`` / ``minimum``
semantics: a NaN operand is the result (the first one if both are), and of two equal values (0.0
and -0.0) the second. Compiled at import for their one signature each (loaded from the disk cache
after the first time), so no robot cycle compiles them.
"""

from __future__ import annotations

from math import isfinite

import numpy as np

from controller.compiled import kernel


@kernel("f8(f8, f8, b1)")
def numpy_extreme(a, b, a_wins):
    """What ``np.maximum(a, b)`` (``a_wins``: a > b) or ``np.minimum(a, b)`` (a < b) gives for
    two floats: a NaN operand (the first if both are), else ``a`` if it wins, else ``b``."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a_wins else b


@kernel("void(f8[::1], f8[::1], f8[::1], f8, f8[::1], f8[::1], f8[::1], f8[::1], f8[::1])")
def limit_targets(q, k, q_last, dt_s, vel_max, lo, hi, q_out, k_out):
    """``q`` (rad) within ``vel_max`` (rad/s) x ``dt_s`` (s) of ``q_last`` and within [``lo``,
    ``hi``] into ``q_out``; ``k`` within 0..1 into ``k_out``."""
    for j in range(q.shape[0]):
        step = vel_max[j] * dt_s
        low, high = q_last[j] - step, q_last[j] + step
        x = numpy_extreme(q[j], low, q[j] > low)
        x = numpy_extreme(x, high, x < high)
        x = numpy_extreme(x, lo[j], x > lo[j])
        q_out[j] = numpy_extreme(x, hi[j], x < hi[j])
    for j in range(k.shape[0]):
        x = numpy_extreme(0.0, k[j], 0.0 > k[j])
        k_out[j] = numpy_extreme(x, 1.0, x < 1.0)


@kernel("void(f8[::1], f8, f8, f8[::1])")
def clip_into(a, lo, hi, out):
    """``np.minimum(np.maximum(a, lo), hi)`` into ``out``."""
    for j in range(a.shape[0]):
        x = numpy_extreme(a[j], lo, a[j] > lo)
        out[j] = numpy_extreme(x, hi, x < hi)


@kernel("f8[::1](f8[::1], f8[::1], f8[::1], f8[::1], f8, f8)")
def state_ranges(joints, stiffness, targets, hand, angle_max, force_max):
    """A state message's vectors within their ranges, concatenated in this order: ``joints``
    and ``targets`` within ±``angle_max`` (rad), ``stiffness`` within 0..1, ``hand`` within
    ±``force_max`` (N) — each :func:`clip_into` of its range."""
    n0, n1, n2 = joints.shape[0], stiffness.shape[0], targets.shape[0]
    a, b, c = n0, n0 + n1, n0 + n1 + n2
    out = np.empty(c + hand.shape[0])
    clip_into(joints, -angle_max, angle_max, out[:a])
    clip_into(stiffness, 0.0, 1.0, out[a:b])
    clip_into(targets, -angle_max, angle_max, out[b:c])
    clip_into(hand, -force_max, force_max, out[c:])
    return out


@kernel("b1(f8[::1])")
def all_finite(a):
    """Whether every element of ``a`` is finite (no NaN, no ±inf)."""
    for j in range(a.shape[0]):
        if not isfinite(a[j]):
            return False
    return True


SEND_OK, SEND_NON_FINITE, SEND_STIFFNESS = 0, 1, 2   # send_fault's answers


@kernel("i8(f8[::1], f8[::1])")
def send_fault(q, k):
    """What a send of joint targets ``q`` and stiffnesses ``k`` breaks: SEND_NON_FINITE (a
    value of either is not finite), else SEND_STIFFNESS (one outside 0..1), else SEND_OK."""
    for j in range(q.shape[0]):
        if not isfinite(q[j]):
            return SEND_NON_FINITE
    for j in range(k.shape[0]):
        if not isfinite(k[j]):
            return SEND_NON_FINITE
    for j in range(k.shape[0]):
        if k[j] < 0.0 or k[j] > 1.0:
            return SEND_STIFFNESS
    return SEND_OK
