"""Where a swinging foot is: the step-height profile shared by the simulator and the walker.

A foot swings from its stance pose ``start`` (ankle x, y, yaw) to its footstep ``end`` over the
swing phase s ∈ [0, 1] (lift → landing): x, y and yaw follow the smoothstep h = s²(3 − 2s)
(zero velocity at lift-off and touch-down; yaw along the shorter arc), the sole's height is
z = step_height · (1 − cos 2πs)/2 (zero at both ends, ``step_height`` at mid-swing). The sole
stays level. Also here: turning the wire's footsteps (times relative to a command) into
absolute swing intervals.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from controller.footsteps import Footstep, swing_fraction
from controller.frozen import frozen_from

DEFAULT_SWING_S = 0.4          # lift-off this long before landing when a footstep has no lift time
SIDE_NAMES = {"L": "left", "R": "right"}


_I4 = np.eye(4)


def sole_pose(x_m: float, y_m: float, z_m: float, yaw_rad: float) -> np.ndarray:
    """(4, 4) pose of a level sole at (x, y, z) turned by ``yaw_rad`` about z."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    T = _I4.copy()                  # filled in place: a nested list's array costs three times
    T[0, 0], T[0, 1], T[0, 3] = c, -s, x_m
    T[1, 0], T[1, 1], T[1, 3] = s, c, y_m
    T[2, 3] = z_m
    return T


def swing_sole_pose(start_xyyaw: Sequence[float], end_xyyaw: Sequence[float], s: float,
                    step_height_m: float) -> np.ndarray:
    """(4, 4) sole pose at swing phase ``s`` (clamped to [0, 1]) between the stance poses
    ``start_xyyaw`` and ``end_xyyaw`` (ankle x m, y m, yaw rad) with apex ``step_height_m``."""
    s = min(max(float(s), 0.0), 1.0)
    h = float(swing_fraction(s))
    x0, y0, yaw0 = _floats(start_xyyaw)
    x1, y1, yaw1 = _floats(end_xyyaw)
    turn = math.remainder(yaw1 - yaw0, 2.0 * math.pi)
    z = step_height_m * 0.5 * (1.0 - math.cos(2.0 * math.pi * s))
    return sole_pose(x0 + h * (x1 - x0), y0 + h * (y1 - y0), z, yaw0 + h * turn)


def _floats(xyyaw: Sequence[float] | np.ndarray) -> list[float] | map:
    """A stance pose's (x, y, yaw) as Python floats (an array's by one ``tolist``)."""
    return xyyaw.tolist() if type(xyyaw) is np.ndarray else map(float, xyyaw)


def absolute_footsteps(steps: Iterable[object], robot: int, t_s: float) -> list[Footstep]:
    """The wire's footsteps (``schemas.Footstep``: side 'L'/'R', landing ``t_s`` and lift-off
    ``lift_t_s`` relative to the command) as absolute :class:`Footstep` s of robot index
    ``robot`` (0 or 1) on a clock that reads ``t_s`` at the command's receipt. A missing lift
    time is :data:`DEFAULT_SWING_S` before the landing (not before ``t_s``)."""
    return [frozen_from(Footstep, {
        "robot": robot, "side": SIDE_NAMES[s.side], "x_m": float(s.x_m), "y_m": float(s.y_m),
        "yaw_rad": float(s.yaw_rad), "lift_s": t_s + _lift_t_s(s), "land_s": t_s + s.t_s})
        for s in steps]


def footstep_times(steps: Iterable[object], t_s: float) -> list[tuple[float, float]]:
    """The (lift-off, landing) times (s) of :func:`absolute_footsteps` of ``steps`` on a clock
    that reads ``t_s`` at the command's receipt, without making the footsteps."""
    return [(t_s + _lift_t_s(s), t_s + s.t_s) for s in steps]


def _lift_t_s(step: object) -> float:
    """A wire footstep's lift-off time from the command (s): its own, or
    :data:`DEFAULT_SWING_S` before its landing."""
    return step.lift_t_s if step.lift_t_s is not None else max(0.0, step.t_s - DEFAULT_SWING_S)
