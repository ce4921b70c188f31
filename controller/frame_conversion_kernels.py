"""Compiled (numba) conversions of a turning tick's state, references and result between the
world and its pair frame, for :mod:`controller.pair_frame`.

The arithmetic is the float code's, operation for operation, so both give the same floats: a
shift about the frame's origin, the rotation ``(c·x − s·y, s·x + c·y)`` with the caller's
cosine and sine of the angle (``math``'s, the transcendentals stay outside), and robot 2's rest
offset's terms added or taken off. Nothing here checks its inputs (the caller does: a state's axes are (6,)).
"""

from __future__ import annotations

import numpy as np

from controller.compiled import kernel

_VEC = "Array(f8, 1, 'A', readonly=True)"
_VECS = "Tuple((f8[::1], f8[::1]))"


@kernel(f"{_VECS}({_VEC}, {_VEC}, f8, f8)")
def rotated(x: np.ndarray, y: np.ndarray, c: float, s: float) -> tuple[np.ndarray, np.ndarray]:
    """The vectors' x and y components (n,) rotated by the angle of cosine ``c``, sine ``s``."""
    n = x.shape[0]
    rx, ry = np.empty(n), np.empty(n)
    for i in range(n):
        rx[i] = c * x[i] - s * y[i]
        ry[i] = s * x[i] + c * y[i]
    return rx, ry


@kernel(f"{_VECS}({_VEC}, {_VEC}, f8, f8, f8, f8, {_VEC}, {_VEC})")
def state_in_frame(x: np.ndarray, y: np.ndarray, ox: float, oy: float, c: float, s: float,
                   rest_vel: np.ndarray, rest_acc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A world state's axes (6,) (eq. 12) in the frame: both positions less the origin
    (``ox``, ``oy``), rotated by −θ₀ (``c``, ``s``: its cosine and sine), robot 2's velocity
    and acceleration less the rest offset's ȯ and ö (2,)."""
    px, py = np.empty(6), np.empty(6)
    for i in range(6):
        px[i], py[i] = x[i], y[i]
    for i in (0, 3):
        px[i] += -ox
        py[i] += -oy
    rx, ry = rotated(px, py, c, s)
    rx[4] -= rest_vel[0]
    ry[4] -= rest_vel[1]
    rx[5] -= rest_acc[0]
    ry[5] -= rest_acc[1]
    return rx, ry


@kernel(f"{_VECS}({_VEC}, {_VEC}, f8, f8, f8, f8, {_VEC}, {_VEC}, {_VEC})")
def state_in_world(x: np.ndarray, y: np.ndarray, ox: float, oy: float, c: float, s: float,
                   rest: np.ndarray, rest_vel: np.ndarray, rest_acc: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """A frame state's axes (6,) in the world: robot 2's plus the rest offset's o, ȯ, ö (2,),
    rotated by θ₀ (``c``, ``s``), both positions plus the origin (``ox``, ``oy``)."""
    px, py = np.empty(6), np.empty(6)
    for i in range(6):
        px[i], py[i] = x[i], y[i]
    px[3] += rest[0]
    py[3] += rest[1]
    px[4] += rest_vel[0]
    py[4] += rest_vel[1]
    px[5] += rest_acc[0]
    py[5] += rest_acc[1]
    rx, ry = rotated(px, py, c, s)
    for i in (0, 3):
        rx[i] += ox
        ry[i] += oy
    return rx, ry


@kernel("Tuple((f8[:, ::1], f8[:, ::1]))(Array(f8, 2, 'A', readonly=True), "
        "Array(f8, 2, 'A', readonly=True), f8, f8, f8, f8, Array(f8, 3, 'A', readonly=True))")
def references_in_frame(ref_x: np.ndarray, ref_y: np.ndarray, ox: float, oy: float, c: float,
                        s: float, shift: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ZMP references (n, robot) of both axes in the frame: less the origin (``ox``,
    ``oy``), rotated by −θ₀ (``c``, ``s``), less the rest offset's ZMP shifts ``shift[1:n +
    1]`` (N + 1 ≥ n + 1, robot, axis)."""
    n, robots = ref_x.shape
    rx, ry = np.empty((n, robots)), np.empty((n, robots))
    for k in range(n):
        for r in range(robots):
            x, y = ref_x[k, r] - ox, ref_y[k, r] - oy
            rx[k, r] = (c * x - s * y) - shift[k + 1, r, 0]
            ry[k, r] = (s * x + c * y) - shift[k + 1, r, 1]
    return rx, ry
