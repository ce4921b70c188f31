"""The physics pair's compiled passes (:mod:`robots.physics.pair`): the snapshot's arithmetic
over MuJoCo's arrays, the servos' targets, the support polygon and ZMP margin.

Each pass is one numba kernel doing what numpy's small calls did, to the bit: the products stay
BLAS's (numba's ``np.dot`` calls the same dgemv) and the transcendental functions numpy's (the
caller applies them to the arguments a pass leaves in its buffer); ``tests/test_physics_speed.py``
checks each against the numpy code.
"""

from __future__ import annotations

import math

import numpy as np

from controller.compiled import kernel
from controller.footsteps import SOLE_X_M, SOLE_Y_LEFT_M
from robots.sim_physics import hull_margin
from robots.sim_sensors import ENCODER_COUNT_RAD

MIN_FOOT_FORCE_N = 1.0          # a sole carrying less is not part of the support polygon
# each sole's corners in its ankle frame (left, right), as ``sole_corners``'
SOLE_LOCAL = np.array([[[SOLE_X_M[0], lo], [SOLE_X_M[1], lo], [SOLE_X_M[1], hi], [SOLE_X_M[0], hi]]
                        for lo, hi in (SOLE_Y_LEFT_M, (-SOLE_Y_LEFT_M[1], -SOLE_Y_LEFT_M[0]))])
# measure_pass's buffer: per robot 17 values (force 2, CoP 4, ZMP 2, rpy 3, soles 3 × 2), the
# frames (torsos, table; 3 × 16), encoders and joints (2 × 25 each), gyro, CoM, CoM velocity
# (2 × 3 each), the arctan2 arguments (8 + 8: torso roll, yaw, the soles' yaws), arcsin's and
# arccos's (2 each: pitch, tilt), the CoMs' distance in x, y (1: Δ's |c2 − c1|), the hands'
# forces (2 × 3) and whether they were made (1: the equality rows were those of ``eq_ids``)
FRAMES_AT, ENC_AT, Q_AT, GYRO_AT = 34, 82, 132, 182
COM_AT, VEL_AT, ATAN_AT = 188, 194, 200
ATAN_Y_AT, ATAN_X_AT = slice(200, 208), slice(208, 216)
ASIN_AT, ACOS_AT, HYPOT_AT = slice(216, 218), slice(218, 220), 220
HANDS_AT, HANDS_OK_AT, MEASURE_LEN = 221, 227, 228
# where the angles go: arctan2's (roll 1, roll 2, yaw 1, yaw 2, the soles' yaws: robot 1 left,
# right, robot 2 left, right), then arcsin's (pitch 1, 2)
ANGLE_SLOTS = np.array([8, 25, 10, 27, 13, 16, 30, 33, 9, 26])
TORSO_Z_AT = (FRAMES_AT + 11, FRAMES_AT + 27)       # each torso frame's z (its row 2, column 3)
TABLE_AT = slice(FRAMES_AT + 32, FRAMES_AT + 48)    # the table's frame


def _robot_fields(i: int) -> tuple[slice, ...]:
    """Where robot ``i``'s arrays are in :func:`measure_pass`'s buffer, flat, in the order of
    ``robots.physics.pair.RobotPhysics``' fields: joints, encoders, torso frame, roll-pitch-yaw,
    gyro, CoM, its velocity, the soles' forces, CoPs and poses, the ZMP, the hands' force."""
    v = 17 * i
    return tuple(slice(at, at + n) for at, n in (
        (Q_AT + 25 * i, 25), (ENC_AT + 25 * i, 25), (FRAMES_AT + 16 * i, 16), (v + 8, 3),
        (GYRO_AT + 3 * i, 3), (COM_AT + 3 * i, 3), (VEL_AT + 3 * i, 3), (v, 2), (v + 2, 4),
        (v + 11, 6), (v + 6, 2), (HANDS_AT + 3 * i, 3)))


ROBOT_FIELDS = (_robot_fields(0), _robot_fields(1))


@kernel()
def robot_pass(out: np.ndarray, i: int, force: np.ndarray, moment: np.ndarray,
                xpos: np.ndarray, xmat: np.ndarray, cvel: np.ndarray, site_xpos: np.ndarray,
                site_xmat: np.ndarray, subtree_com: np.ndarray, subtree_linvel: np.ndarray,
                idx: np.ndarray) -> None:
    """Robot ``i``'s part of :func:`measure_pass`: its 17 values, torso frame, gyro (the
    torso's angular velocity in its frame, rad/s, by BLAS as numpy's product), CoM and the
    angles' arguments."""
    v = 17 * i
    fl, fr = force[2 * i], force[2 * i + 1]
    out[v], out[v + 1] = fl, fr
    for k, f in enumerate((fl, fr)):
        if f >= MIN_FOOT_FORCE_N:
            out[v + 2 + 2 * k] = moment[2 * i + k, 0] / f
            out[v + 3 + 2 * k] = moment[2 * i + k, 1] / f
        else:
            out[v + 2 + 2 * k] = out[v + 3 + 2 * k] = np.nan
    total = fl + fr
    if total > 0.0:
        out[v + 6] = (moment[2 * i, 0] + moment[2 * i + 1, 0]) / total
        out[v + 7] = (moment[2 * i, 1] + moment[2 * i + 1, 1]) / total
    else:
        out[v + 6] = out[v + 7] = np.nan
    for k in range(2):
        site = idx[10 + 2 * i + k]
        out[v + 11 + 3 * k], out[v + 12 + 3 * k] = site_xpos[site, 0], site_xpos[site, 1]
        out[ATAN_AT + 4 + 2 * i + k] = site_xmat[site, 3]
        out[ATAN_AT + 12 + 2 * i + k] = site_xmat[site, 0]
    b = idx[8 + i]
    rot = xmat[b].reshape(3, 3)
    f = FRAMES_AT + 16 * i
    for r in range(3):
        for c in range(3):
            out[f + 4 * r + c] = rot[r, c]
        out[f + 4 * r + 3] = xpos[b, r]
        out[COM_AT + 3 * i + r] = subtree_com[b, r]
        out[VEL_AT + 3 * i + r] = subtree_linvel[b, r]
    out[f + 15] = 1.0
    out[GYRO_AT + 3 * i:GYRO_AT + 3 * i + 3] = np.dot(rot.T, cvel[b, :3])
    out[ATAN_AT + i], out[ATAN_AT + 8 + i] = rot[2, 1], rot[2, 2]            # roll
    out[ATAN_AT + 2 + i], out[ATAN_AT + 10 + i] = rot[1, 0], rot[0, 0]       # yaw
    out[ATAN_AT + 16 + i] = min(max(-rot[2, 0], -1.0), 1.0)                   # pitch
    out[ATAN_AT + 18 + i] = min(max(rot[2, 2], -1.0), 1.0)                    # tilt


@kernel("f8[::1](f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, "
        "::1], f8[::1], i8[::1], i4[::1], f8[::1], i8, i4[::1], f8[:, :, ::1])")
def measure_pass(cfrc_ext: np.ndarray, subtree_com: np.ndarray, subtree_linvel: np.ndarray,
                  xpos: np.ndarray, xmat: np.ndarray, cvel: np.ndarray, site_xpos: np.ndarray,
                  site_xmat: np.ndarray, qpos: np.ndarray, idx: np.ndarray, efc_id: np.ndarray,
                  efc_force: np.ndarray, ne: int, eq_ids: np.ndarray,
                  eq_sum: np.ndarray) -> np.ndarray:
    """(228,) :meth:`PhysicsPair._measure`'s figures but the angles (their arguments instead;
    layout at :data:`FRAMES_AT` …). ``idx``: the ankles (4), their roots (4), the torsos (2),
    the sole sites (4), the table (1) and the joints' qpos addresses (2 × 25). The soles' CoPs
    from the floor's wrench on each foot (``cfrc_ext``: torque and force at the robot's CoM)
    moved to the floor plane z = 0; the hands' forces by ``eq_sum`` (2, 3, ``ne``) of the
    equality rows' forces if their ids are ``eq_ids`` (by BLAS as numpy's product), the CoMs'
    x, y distance by libm's hypot (numpy's); m, s, rad, N."""
    out = np.zeros(MEASURE_LEN)
    if ne == eq_ids.shape[0] and (efc_id[:ne] == eq_ids).all():
        for i in range(2):
            out[HANDS_AT + 3 * i:HANDS_AT + 3 * i + 3] = np.dot(eq_sum[i], efc_force[:ne])
        out[HANDS_OK_AT] = 1.0
    force = np.empty(4)
    moment = np.empty((4, 2))
    for s in range(4):
        t0, t1, f0, f1, f2 = (cfrc_ext[idx[s], 0], cfrc_ext[idx[s], 1], cfrc_ext[idx[s], 3],
                              cfrc_ext[idx[s], 4], cfrc_ext[idx[s], 5])
        root = idx[4 + s]
        p0, p1, p2 = subtree_com[root, 0], subtree_com[root, 1], subtree_com[root, 2]
        fz = f2 if f2 > 0.0 or f2 != f2 else 0.0          # as np.maximum(f_z, 0), NaN kept
        force[s] = fz
        if not fz <= 0.0:
            moment[s, 0], moment[s, 1] = p0 * f2 - t1 - p2 * f0, p1 * f2 + t0 - p2 * f1
        else:
            moment[s, 0], moment[s, 1] = 0.0, 0.0
    for i in range(2):
        robot_pass(out, i, force, moment, xpos, xmat, cvel, site_xpos, site_xmat, subtree_com,
                    subtree_linvel, idx)
    table = idx[14]
    for r in range(3):
        for c in range(3):
            out[FRAMES_AT + 32 + 4 * r + c] = xmat[table, 3 * r + c]
        out[FRAMES_AT + 32 + 4 * r + 3] = xpos[table, r]
    out[FRAMES_AT + 47] = 1.0
    for i in range(2):
        for j in range(25):
            q = qpos[idx[15 + 25 * i + j]]
            out[Q_AT + 25 * i + j] = q
            out[ENC_AT + 25 * i + j] = np.rint(q / ENCODER_COUNT_RAD) * ENCODER_COUNT_RAD
    out[HYPOT_AT] = math.hypot(out[COM_AT + 3] - out[COM_AT], out[COM_AT + 4] - out[COM_AT + 1])
    return out


@kernel()
def clamp(x: float, lo: float, hi: float) -> float:
    """``np.minimum(np.maximum(x, lo), hi)`` of finite floats."""
    x = lo if x < lo else x
    return hi if x > hi else x


@kernel("Tuple((f8[::1], f8[::1], i8))(f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8, f8, i8, b1, f8[:, "
        "::1], f8[:, ::1], f8[::1], f8[::1], i8[::1], f8[::1])")
def targets_pass(q: np.ndarray, k: np.ndarray, k_set: np.ndarray, prev_q: np.ndarray,
                  prev_v: np.ndarray, dt: float, prev_dt: float, slope_from: int, timed: bool,
                  rows: np.ndarray, a: np.ndarray, qfrc_bias: np.ndarray, ctrl: np.ndarray,
                  idx: np.ndarray, act: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """:meth:`PhysicsPair.set_targets` for one robot: the targets ``q`` (25,) clamped to the
    limits (rad), their slope since ``prev_q`` over ``dt`` (``slope_from`` 0: none, 1: first
    order, 2: and carried forward by its change since ``prev_v`` over ``prev_dt``; rad/s), the
    servos written into MuJoCo's arrays (the products by BLAS as numpy's): each position
    servo's target into its activation ``act`` and its rate into ``ctrl`` — with ``timed``
    the targets' velocity carried forward, within ±v_max and so that the target does not pass
    a joint limit within ``dt`` (the next target's time), else 0 — and the feedforward
    actuators into ``ctrl``.
    ``rows``: the limits, −v_max, v_max, k_v; ``idx``: the actuators, feedforwards, arm joints,
    their dofs and the servos' activations. Returns the clamped targets, the slope and −1
    (nothing written) if ``q`` or the stiffnesses ``k`` are not all finite, else 1 if ``k``
    differs from ``k_set``, 0 if not."""
    status = 0
    for j in range(25):
        if not (np.isfinite(q[j]) and np.isfinite(k[j])):
            return q, q, -1
        if k[j] != k_set[j]:
            status = 1
    qc = np.empty(25)
    slope = np.zeros(25)
    ahead = np.zeros(25)
    velocity = np.empty(25)
    w = dt / (dt + prev_dt) if slope_from == 2 else 0.0
    for j in range(25):
        x = q[j]
        x = rows[0, j] if x < rows[0, j] else x
        qc[j] = rows[1, j] if x > rows[1, j] else x
        if slope_from > 0:
            slope[j] = ahead[j] = (qc[j] - prev_q[j]) / dt
            if slope_from == 2:
                ahead[j] = slope[j] + (slope[j] - prev_v[j]) * w
        velocity[j] = clamp(slope[j], rows[2, j], rows[3, j])
        if timed and slope_from > 0:       # at most v_max, and not past a limit in dt
            ahead[j] = clamp(clamp(ahead[j], rows[2, j], rows[3, j]),
                             (rows[0, j] - qc[j]) / dt, (rows[1, j] - qc[j]) / dt)
        else:
            ahead[j] = 0.0
    hold = np.zeros(25)
    for k in range(10):
        hold[idx[50 + k]] = qfrc_bias[idx[60 + k]]
    pos, vel, grav, rate = np.dot(a, qc), np.dot(a, velocity), np.dot(a, hold), np.dot(a, ahead)
    for j in range(25):
        act[idx[70 + j]] = pos[j]
        ctrl[idx[j]] = rate[j]
        ctrl[idx[25 + j]] = rows[4, j] * vel[j] + grav[j]
    return qc, slope, status


@kernel("Tuple((f8[:, ::1], f8))(f8[::1], f8[:, ::1], f8[::1])")
def support_pass(force: np.ndarray, sole_pose: np.ndarray,
                  zmp: np.ndarray) -> tuple[np.ndarray, float]:
    """:attr:`RobotPhysics.support_polygon_m` ((k, 2) m, CCW) of the soles' normal forces
    ``force`` (2,) N and poses (2, 3: x, y m, yaw rad), and the margin of ``zmp`` (2,) in it
    (m, > 0 inside; −inf without a polygon); each sole's corners by BLAS as numpy's product."""
    on = [s for s in range(2) if force[s] >= MIN_FOOT_FORCE_N]
    if len(on) == 0:
        return np.empty((0, 2)), -np.inf
    corners = np.empty((4 * len(on), 2))
    for k, s in enumerate(on):
        c, sn = math.cos(sole_pose[s, 2]), math.sin(sole_pose[s, 2])
        rot = np.array([[c, sn], [-sn, c]])
        corners[4 * k:4 * k + 4] = np.dot(SOLE_LOCAL[s], rot) + sole_pose[s, :2]
    return hull_margin(corners, zmp[0], zmp[1])
