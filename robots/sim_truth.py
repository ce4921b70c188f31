"""The kinematic pair's truth of one instant in one compiled pass: the object's frame, the arms'
springs (``sim_physics.series_springs``), each robot's ZMP (eq. 2, ``sim_physics.true_zmp``),
the object's pose and the hands on it.

The same floats as those functions on Python floats in the same order (no fused products);
the frame changes are numpy's BLAS products (numba's ``np.dot``) and the transcendentals
libm's, as the interpreter's ``math``.
"""

from __future__ import annotations

import math

import numpy as np

from controller.compiled import kernel


@kernel()
def _compliance(force_n: float, k: float, lim_m: float, k_rigid: float) -> tuple[float, float]:
    """``sim_physics._compliance``: an arm's displacement (m) and its derivative (m/N)."""
    f_lim = k * lim_m
    if abs(force_n) <= f_lim:
        return force_n / k, 1.0 / k
    return np.sign(force_n) * (lim_m + (abs(force_n) - f_lim) / k_rigid), 1.0 / k_rigid


@kernel()
def _segment(lo_n: float, target_m: float, k1: float, k2: float, lim_m: float,
             k_rigid: float) -> float:
    """The force (N) at which both arms' compliance reaches ``target_m`` on its linear piece
    from the force ``lo_n`` on."""
    c_lo = _compliance(lo_n, k1, lim_m, k_rigid)[0] + _compliance(lo_n, k2, lim_m, k_rigid)[0]
    slope = (1.0 / k1 if lo_n < k1 * lim_m else 1.0 / k_rigid) + \
            (1.0 / k2 if lo_n < k2 * lim_m else 1.0 / k_rigid)
    return lo_n + (target_m - c_lo) / slope


@kernel()
def _springs(delta_m: float, k1: float, k2: float, lim_m: float,
             k_rigid: float) -> tuple[float, float, float, float]:
    """``sim_physics.series_springs``: the force (N), both hands' displacements (m) and the
    object's share w; the pieces start at 0 and at each arm's limit force."""
    target = abs(delta_m)
    force, last = _segment(0.0, target, k1, k2, lim_m, k_rigid), 0.0
    for lo in (min(k1 * lim_m, k2 * lim_m), max(k1 * lim_m, k2 * lim_m)):
        if lo != last and force > lo:              # past the piece's end: the next piece
            force = _segment(lo, target, k1, k2, lim_m, k_rigid)
        last = lo
    force = (1.0 if delta_m >= 0.0 else -1.0) * force
    d1, c1 = _compliance(force, k1, lim_m, k_rigid)
    d2, c2 = _compliance(force, k2, lim_m, k_rigid)
    return force, d1, -d2, c1 / (c1 + c2)


@kernel("Tuple((f8, f8[::1], f8[::1], f8[:, ::1], f8[:, ::1], f8, f8[::1], f8[:, :, ::1]))(f8[:, ::1], "
        "f8[:, ::1], f8[:, ::1], f8, f8, f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], f8[::1], f8[::1], "
        "f8[::1], f8, f8, f8, f8, f8)")
def truth_pass(com1: np.ndarray, com2: np.ndarray, offset: np.ndarray, yaw1: float, yaw2: float,
               hand_offset: np.ndarray, hand_ref: np.ndarray, k: np.ndarray, masses: np.ndarray,
               com_height: np.ndarray, carried: np.ndarray, rest: np.ndarray, lim_m: float,
               k_rigid: float, gravity: float, z_hand: float, half_width: float):
    """Both robots' truth from their CoM states and hands.

    Args:
        com1, com2: (3, 2) each robot's CoM position, velocity, acceleration per axis
            (odometry; only read).
        offset: (2, 2) each robot's odometry-to-world offset (m).
        yaw1, yaw2: the headings (rad; robot 2 faces robot 1 at π).
        hand_offset: (2, 3) each robot's shift of its hands' reference (m).
        hand_ref: (2, 2) hand references w.r.t. the CoMs h_i (m); k: (2, 2) arm stiffness
            (N/m); masses (kg), com_height (m), carried (kg): (2,) each robot's.
        rest: (2,) the grip lines' distance (span) and the pair's lateral distance (m).
        lim_m, k_rigid: the arms' operational range (m) and stiffness beyond it (N/m).
        gravity: g (m/s²); z_hand: the hands' height less their offset (m);
        half_width: half the object's width (m).

    Returns:
        The object's yaw (rad), the spring forces (2,) N and Δ (2,) m per axis of its frame,
        the hands' displacements (2, 2) m [robot][axis], the ZMPs (2, 2) m (world), the
        object's x acceleration (m/s², its frame), its centre (3,) m and each robot's hands
        (2, 2, 3) m (left, right).
    """
    com, yaw = (com1, com2), (yaw1, yaw2)
    y1, y2 = yaw1, yaw2 - math.pi
    yaw_o = math.atan2(math.sin(y1) + math.sin(y2), math.cos(y1) + math.cos(y2))
    c_o, s_o = math.cos(yaw_o), math.sin(yaw_o)
    rot = np.empty((2, 2))                                   # object frame → world
    rot[0, 0], rot[0, 1], rot[1, 0], rot[1, 1] = c_o, -s_o, s_o, c_o
    cw = np.empty((2, 3, 2))
    h = np.empty((2, 2))
    for i in range(2):
        ci = com[i].copy()
        ci[0] += offset[i]
        cw[i] = np.dot(ci, rot)
        for a in range(2):
            h[i, a] = hand_ref[i, a] + hand_offset[i, a]
    spring, rel, d, zmp = np.empty(2), np.empty(2), np.empty((2, 2)), np.empty((2, 2))
    acc_object = 0.0
    for a in range(2):
        x1, x2 = cw[0, 0, a], cw[1, 0, a]
        a1, a2 = cw[0, 2, a], cw[1, 2, a]
        delta = x2 - x1 - (rest[a] + h[0, a] - h[1, a])
        f, d[0, a], d[1, a], w1 = _springs(delta, k[0, a], k[1, a], lim_m, k_rigid)
        spring[a], rel[a] = f, delta
        acc0 = a1 + w1 * (a2 - a1)
        for i in range(2):
            m, z = masses[i], com_height[i]
            f_n = -(m + carried[i]) * gravity
            f_ext = -carried[i] * acc0 + (f if i == 0 else -f)
            tau = carried[i] * gravity * (h[i, a] + d[i, a])
            zmp[i, a] = cw[i, 0, a] + m * z / f_n * cw[i, 2, a] - z / f_n * f_ext - tau / f_n
        if a == 0:
            acc_object = acc0
    v = np.empty(2)
    v[0] = cw[0, 0, 0] + h[0, 0] + d[0, 0] + 0.5 * rest[0]
    v[1] = cw[0, 0, 1] + h[0, 1] + d[0, 1]
    obj = np.dot(rot, v)
    centre = np.array([obj[0], obj[1], z_hand])
    hands = np.empty((2, 2, 3))
    for i in range(2):
        v[0] = cw[i, 0, 0] + h[i, 0] + d[i, 0]
        v[1] = cw[i, 0, 1] + h[i, 1] + d[i, 1]
        c = np.dot(rot, v)
        cz = z_hand + hand_offset[i, 2]
        lx, ly = -math.sin(yaw[i]) * half_width, math.cos(yaw[i]) * half_width
        hands[i, 0, 0], hands[i, 0, 1], hands[i, 0, 2] = c[0] + lx, c[1] + ly, cz
        hands[i, 1, 0], hands[i, 1, 1], hands[i, 1, 2] = c[0] - lx, c[1] - ly, cz
    return yaw_o, spring, rel, d, np.dot(zmp, rot.T), acc_object, centre, hands
