"""numpy's ``unwrap`` and ``gradient`` of one float series, without their generic dispatch: the
same operations in the same order (the same values to the bit, tested), for the few dozen
samples of a turning tick's horizon, where the dispatch costs more than the arithmetic."""

from __future__ import annotations

import math

import numpy as np

_PERIOD = 2.0 * math.pi         # np.unwrap's default period, its half the discontinuity
_HIGH = _PERIOD / 2
_LOW = -_HIGH


def unwrap(p: np.ndarray) -> np.ndarray:
    """``np.unwrap(p)`` of a 1-D float64 series ``p`` (rad): jumps beyond π made their 2π
    complement (a series without any: ``p`` plus its corrections, all +0.0)."""
    dd = p[1:] - p[:-1]
    if np.abs(dd).max(initial=0.0) < _HIGH:        # no jump (a NaN fails the test)
        out = p.copy()
        out[1:] += 0.0
        return out
    ddmod = np.mod(dd - _LOW, _PERIOD) + _LOW
    np.copyto(ddmod, _HIGH, where=(ddmod == _LOW) & (dd > 0))
    correct = ddmod - dd
    np.copyto(correct, 0, where=abs(dd) < _HIGH)
    out = p.copy()
    out[1:] = p[1:] + correct.cumsum()
    return out


def gradient(f: np.ndarray, spacing: float) -> np.ndarray:
    """``np.gradient(f, spacing)`` of a 1-D float64 series ``f`` of at least 2 samples:
    central differences inside, one-sided at both ends."""
    out = np.empty_like(f)
    out[1:-1] = (f[2:] - f[:-2]) / (2. * spacing)
    out[0] = (f[1] - f[0]) / spacing
    out[-1] = (f[-1] - f[-2]) / spacing
    return out
