"""Compiled (numba) soles' yaws of a turning plan over a tick's horizon, for
:func:`controller.pair_frame.planned_yaw`.

The arithmetic is numpy's, operation for operation, so both give the same floats: a step's phase
s = (t − lift) / span clipped to [0, 1] (a NaN kept, as ``np.clip``), h = s · s · (3 − 2 s)
(``controller.footsteps.swing_fraction``), and each sole's yaw y0 + h · turn of the last step
lifted by t in the plan's order (the one whose write a step-by-step fill keeps). The headings'
transcendentals stay numpy's (:func:`controller.pair_frame.planned_yaw`). Nothing here checks
its inputs (the caller builds them).
"""

from __future__ import annotations

import numpy as np

from controller.compiled import kernel

_IN = "Array(f8, {}, 'A', readonly=True)"       # a plan's arrays may be read-only views


@kernel(f"f8[:, :, ::1]({_IN.format(1)}, {_IN.format(1)}, {_IN.format(1)}, {_IN.format(3)}, "
        f"{_IN.format(3)}, {_IN.format(2)})")
def turned_soles(times: np.ndarray, lifts: np.ndarray, spans: np.ndarray, y0: np.ndarray,
                 turn: np.ndarray, start: np.ndarray) -> np.ndarray:
    """(2 robots, 2 sides, T) the soles' yaws (rad) at ``times`` (T,) s: ``start``'s (2, 2)
    until a step lifts, then the last lifted one's y0 + swing_fraction · turn (``y0``, ``turn``
    (2, 2, steps): each step's ``sole_turn_rad``; ``lifts``, ``spans`` (steps,) s)."""
    out = np.empty((2, 2, times.shape[0]))
    for j in range(times.shape[0]):
        t = times[j]
        k = -1
        for s in range(lifts.shape[0]):
            if t >= lifts[s]:
                k = s
        if k < 0:
            for r in range(2):
                for side in range(2):
                    out[r, side, j] = start[r, side]
            continue
        x = (t - lifts[k]) / spans[k]
        if x < 0.0:
            x = 0.0
        elif x > 1.0:
            x = 1.0
        h = x * x * (3.0 - 2.0 * x)
        for r in range(2):
            for side in range(2):
                out[r, side, j] = y0[r, side, k] + h * turn[r, side, k]
    return out
