"""Compiled (numba) kernels of the NAO's inverse kinematics (the forward ones: ``robots.fk_kernels``).

The math of ``robots.kinematics`` and ``robots.ik`` lives here as plain loops over floats and
small arrays, compiled once (and cached on disk) by numba: a whole-body IK solve costs tens of
microseconds instead of the hundreds that numpy's per-call overhead costs on 3-vectors. The
public API (validation, dataclasses, frame names) stays in those two modules; nothing here
checks its inputs. Units: m, rad; joint vectors are 25 angles in LoLA order; poses 4x4.

Packed constants (built by ``robots.kinematics.NaoKinematics`` and ``robots.ik.NaoIK``):
``kin_i`` (n, 2) int: each link's joint index (-1: fixed) and parent (-1: root); ``rod``
(3, n, 3, 3): a link's rotation is rod[0] + sin(q) rod[1] + (1 - cos(q)) rod[2] (Rodrigues,
premultiplied by the joint origin); ``origin_p`` (n, 3); ``mass_mc`` (n, 4): mass and
mass x local CoM.
"""

from __future__ import annotations

from math import acos, atan2, cos, hypot, isfinite, nan, pi, sin, sqrt

import numpy as np

from controller.compiled import kernel
from robots import nao_urdf as geo
from robots.fk_kernels import all_finite, dot3, forward, is_rotation, mm, mtv, mv
from robots.nao_joints import JOINT_BY_NAME

C45 = sqrt(0.5)
L1, L2 = geo.THIGH_LENGTH, geo.TIBIA_LENGTH
FOOT_HEIGHT = geo.FOOT_HEIGHT
HIP_Y, HIP_Z = geo.HIP_OFFSET_Y, geo.HIP_OFFSET_Z
SHOULDER_Y, SHOULDER_Z = geo.SHOULDER_OFFSET_Y, geo.SHOULDER_OFFSET_Z
UPPER_ARM, ELBOW_Y = geo.UPPER_ARM_LENGTH, geo.ELBOW_OFFSET_Y
LOWER_ARM, HAND_X, HAND_Z = geo.LOWER_ARM_LENGTH, geo.HAND_OFFSET_X, geo.HAND_OFFSET_Z
KNEE_MAX = JOINT_BY_NAME["LKneePitch"].upper  # rad
ELBOW_YAW_STEPS = np.array([1.0, 0.85, 0.7, 0.55, 0.4, 0.25, 0.1, 0.0, 1.15, 1.3])

# layout of the packed index vector ``idx`` of NaoIK
I_ARM, I_LEG, I_HYP, I_SOLE, I_HAND, N_IDX = 0, 10, 20, 21, 23, 25
# flags of ``solve``
F_HANDS_WORLD, F_COM, F_WARM, F_WARM_HANDS = 0, 1, 2, 3
# the errors ``solve`` returns: foot position l, r; foot rotation l, r; hand l, r; CoM; the
# soles' mean yaw error (achieved less target, rad)
N_ERRS = 8
TARGET_ROT_TOL = 1e-6   # how far a target's rotation may be from orthonormal
REFUSED = -1            # ``solve``'s iterations for a target ``targets_ok`` refuses


@kernel()
def leg_frame(Tts, side):
    """Ankle rotation and position relative to the hip in the 45 deg-rotated hip frame, from
    the sole pose in the torso frame ``Tts``; ``side`` +1 left, -1 right."""
    a0 = Tts[0, 3] + Tts[0, 2] * FOOT_HEIGHT
    a1 = Tts[1, 3] + Tts[1, 2] * FOOT_HEIGHT - side * HIP_Y
    a2 = Tts[2, 3] + Tts[2, 2] * FOOT_HEIGHT + HIP_Z
    c, s = C45, C45 * side  # Rx(-45 deg) for the left leg, Rx(+45 deg) for the right
    Rq = np.empty((3, 3))
    for k in range(3):
        Rq[0, k] = Tts[0, k]
        Rq[1, k] = c * Tts[1, k] + s * Tts[2, k]
        Rq[2, k] = -s * Tts[1, k] + c * Tts[2, k]
    aq = np.array([a0, c * a1 + s * a2, -s * a1 + c * a2])
    return Rq, aq


@kernel()
def leg_yaw(Rq, aq):
    """Rotated-frame hip yaw psi of the exact 6-DoF solution (ankle-first). M = Rq Rx(-roll)
    Ry(-(knee + pitch)) = Rz(psi) Rx(.) Ry(hip pitch); its column 1, Rq Rx(-roll) e_y, does
    not depend on the knee or the pitch."""
    p1 = -(Rq[0, 1] * aq[0] + Rq[1, 1] * aq[1] + Rq[2, 1] * aq[2])   # hip in the ankle frame
    p2 = -(Rq[0, 2] * aq[0] + Rq[1, 2] * aq[1] + Rq[2, 2] * aq[2])
    roll = atan2(p1, p2)
    cr, sr = cos(roll), sin(roll)
    return atan2(-(Rq[0, 1] * cr - Rq[0, 2] * sr), Rq[1, 1] * cr - Rq[1, 2] * sr)


@kernel()
def leg_given_yaw(Rq, aq, psi):
    """Hip roll' (rotated), hip pitch, knee, ankle pitch, ankle roll for a fixed yaw psi."""
    c, s = cos(psi), sin(psi)  # Rz(-psi) applied to the ankle position and the sole normal
    a0, a1, a2 = c * aq[0] + s * aq[1], -s * aq[0] + c * aq[1], aq[2]
    w0, w1, w2 = c * Rq[0, 2] + s * Rq[1, 2], -s * Rq[0, 2] + c * Rq[1, 2], Rq[2, 2]
    ck = (a0 * a0 + a1 * a1 + a2 * a2 - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    knee = acos(min(1.0, max(-1.0, ck)))
    roll = atan2(a1, -a2)
    pitch = atan2(-a0, hypot(a1, a2)) - atan2(L2 * sin(knee), L1 + L2 * cos(knee))
    cr, sr = cos(roll), sin(roll)  # z = (Rx(roll) Ry(pitch + knee))^T w
    u0, u1, u2 = w0, cr * w1 + sr * w2, -sr * w1 + cr * w2
    cb, sb = cos(pitch + knee), sin(pitch + knee)
    z0, z1, z2 = cb * u0 - sb * u2, u1, sb * u0 + cb * u2
    return roll, pitch, knee, atan2(z0, z2), atan2(-z1, hypot(z0, z2))


@kernel()
def torso_to(T_wt, T_ws):
    """T_wt^-1 T_ws for rigid transforms."""
    out = np.zeros((4, 4))
    for r in range(3):
        for c in range(4):
            acc = 0.0
            for m in range(3):
                acc += T_wt[m, r] * (T_ws[m, c] - (T_wt[m, 3] if c == 3 else 0.0))
            out[r, c] = acc
    out[3, 3] = 1.0
    return out


@kernel()
def legs(q, T_wt, soles, idx, hyp_lo, hyp_hi, w_left):
    """Both legs of ``q`` (in place) for the soles (2, 4, 4, world) and the torso pose."""
    Rl, al = leg_frame(torso_to(T_wt, soles[0]), 1.0)
    Rr, ar = leg_frame(torso_to(T_wt, soles[1]), -1.0)
    # left: rotated yaw psi = -HipYawPitch; right: psi = +HipYawPitch
    hyp = w_left * -leg_yaw(Rl, al) + (1.0 - w_left) * leg_yaw(Rr, ar)
    hyp = min(hyp_hi, max(hyp_lo, hyp))
    q[idx[I_HYP]] = hyp
    for k in range(2):
        side = 1.0 if k == 0 else -1.0
        Rq, aq = (Rl, al) if k == 0 else (Rr, ar)
        roll, pitch, knee, ankle_pitch, ankle_roll = leg_given_yaw(Rq, aq, -side * hyp)
        b = I_LEG + 5 * k
        q[idx[b]] = roll + side * pi / 4
        q[idx[b + 1]] = pitch
        q[idx[b + 2]] = knee
        q[idx[b + 3]] = ankle_pitch
        q[idx[b + 4]] = ankle_roll


@kernel()
def project_reach(p, R, soles):
    """Nearest torso position (m) keeping both hip-ankle distances within leg length."""
    reach = L1 + L2 - 1e-6
    fold = sqrt(L1 * L1 + L2 * L2 + 2 * L1 * L2 * cos(KNEE_MAX)) + 1e-6
    centres = np.empty((2, 3))
    for k in range(2):
        side = 1.0 if k == 0 else -1.0
        for r in range(3):
            ankle = soles[k, r, 3] + soles[k, r, 2] * FOOT_HEIGHT
            centres[k, r] = ankle - (R[r, 1] * side * HIP_Y - R[r, 2] * HIP_Z)
    out = p.copy()
    for _ in range(20):  # alternating projections onto the two balls
        moved = False
        for k in range(2):
            d0, d1, d2 = out[0] - centres[k, 0], out[1] - centres[k, 1], out[2] - centres[k, 2]
            n = sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if n > reach or fold > n > 1e-9:
                f = min(reach, max(fold, n)) / n
                out[0], out[1], out[2] = centres[k, 0] + d0 * f, centres[k, 1] + d1 * f, centres[k, 2] + d2 * f
                moved = True
        if not moved:
            break
    return out


# ----------------------------------------------------------------------------- arms


@kernel()
def wrap(a):
    return (a + pi) % (2 * pi) - pi


@kernel()
def pick(c1, c2, lo, hi):
    """The candidate angle (wrapped) with the smallest limit violation, then smallest |angle|."""
    a, b = wrap(c1), wrap(c2)
    va, vb = max(lo - a, 0.0, a - hi), max(lo - b, 0.0, b - hi)
    if va < vb or (va == vb and abs(a) <= abs(b)):
        return a
    return b


@kernel()
def arm_fixed_yaw(t, side, ey, wy, lo, hi, out):
    """ShoulderPitch, ShoulderRoll, ElbowYaw, ElbowRoll, WristYaw (into ``out``) placing the
    hand point at ``t`` (torso frame); nearest direction when out of reach. Returns the
    summed limit violation (rad). ``lo``/``hi``: the five limits."""
    t0, t1, t2 = t[0], t[1] - side * SHOULDER_Y, t[2] - SHOULDER_Z
    b0, b1 = UPPER_ARM, side * ELBOW_Y                                 # elbow, shoulder frame
    cw, sw = cos(wy), sin(wy)                                          # h = (L, 0, 0) + Rx(wy) hand
    h0, h1, h2 = LOWER_ARM + HAND_X, sw * HAND_Z, -cw * HAND_Z
    ce, se = cos(ey), sin(ey)
    bp0, bp1, bp2 = b0, ce * b1, -se * b1                              # Rx(-ey) b
    A, B, C = bp0 * h0 + bp1 * h1, bp1 * h0 - bp0 * h1, bp2 * h2
    D = (t0 * t0 + t1 * t1 + t2 * t2 - b0 * b0 - b1 * b1 - h0 * h0 - h1 * h1 - h2 * h2) / 2.0 - C
    r = hypot(A, B)
    base, spread = atan2(B, A), acos(min(1.0, max(-1.0, D / r)))
    er = pick(base + spread, base - spread, lo[3], hi[3])
    cr, sr = cos(er), sin(er)
    x, y, z = cr * h0 - sr * h1, sr * h0 + cr * h1, h2                 # v = b + Rx(ey) Rz(er) h
    v0, v1, v2 = b0 + x, b1 + ce * y - se * z, se * y + ce * z
    r2 = hypot(v0, v1)
    base2, spread2 = atan2(v0, v1), acos(min(1.0, max(-1.0, t1 / r2)))
    sroll = pick(base2 + spread2, base2 - spread2, lo[1], hi[1])
    cs, ss = cos(sroll), sin(sroll)
    u0, u2 = cs * v0 - ss * v1, v2                                     # Rz(sroll) v
    out[0], out[1], out[2], out[3], out[4] = wrap(atan2(t0, t2) - atan2(u0, u2)), sroll, ey, er, wy
    v = 0.0
    for k in range(5):
        v += max(lo[k] - out[k], 0.0, out[k] - hi[k])
    return v


@kernel()
def arms(q, hands_t, idx, lower, upper, ey_left, wy_left):
    """Both arms of ``q`` (in place) for the hand points (2, 3, torso frame): ElbowYaw ``ey``
    (WristYaw ``wy``) when within limits, else the first ElbowYaw towards 0 (WristYaw keeping
    ey + wy) that is, else the least violating."""
    lo, hi = np.empty(5), np.empty(5)
    cand, best = np.empty(5), np.empty(5)
    for k in range(2):
        side = 1.0 if k == 0 else -1.0
        for m in range(5):
            lo[m], hi[m] = lower[idx[I_ARM + 5 * k + m]], upper[idx[I_ARM + 5 * k + m]]
        ey, wy = side * ey_left, side * wy_left
        best_v = np.inf
        for f in ELBOW_YAW_STEPS:
            v = arm_fixed_yaw(hands_t[k], side, ey * f, wy - ey * (1.0 - f), lo, hi, cand)
            if v < best_v:
                best_v = v
                best[:] = cand
            if v <= 1e-12:
                break
        for m in range(5):
            q[idx[I_ARM + 5 * k + m]] = best[m]


# ----------------------------------------------------------------------------- whole body


@kernel()
def targets_ok(soles, hands, com_target, R, tol):
    """True when a CoM target's arrays are finite and its poses' rotations proper (within
    ``tol``): ``soles`` (2, 4, 4), ``hands`` (2, 3), ``com_target`` (3,), ``R`` (3, 3)."""
    for k in range(2):
        if not (all_finite(soles[k].ravel()) and is_rotation(soles[k], tol)):
            return False
    return (all_finite(hands.ravel()) and all_finite(com_target) and all_finite(R.ravel())
            and is_rotation(R, tol))


@kernel()
def _hands_in_torso(hands_w, T, out):
    for k in range(2):
        for r in range(3):
            out[k, r] = ((hands_w[k, 0] - T[0, 3]) * T[0, r] + (hands_w[k, 1] - T[1, 3]) * T[1, r]
                         + (hands_w[k, 2] - T[2, 3]) * T[2, r])


@kernel()
def _finish(q, T, soles, idx, lower, upper, w_left, kin_i, rod, origin_p, mass_mc, transforms, clamped,
            com_t):
    """Legs for the torso pose, clamp to the limits (flags in ``clamped``), FK; the CoM in the
    torso frame into ``com_t``, returns it in the world."""
    legs(q, T, soles, idx, lower[idx[I_HYP]], upper[idx[I_HYP]], w_left)
    for j in range(q.shape[0]):
        if not isfinite(q[j]):   # cannot happen with clipped acos; never hand out NaN
            q[j] = 0.0
        c = min(upper[j], max(lower[j], q[j]))
        clamped[j] = c != q[j]
        q[j] = c
    com_t[:] = forward(q, kin_i, rod, origin_p, mass_mc, transforms)
    return mv(T, com_t) + T[:3, 3]


_READ_ONLY = "Array(f8, 1, 'C', readonly=True)"    # the joint limits and a free q may be read-only views


@kernel(f"Tuple((i8, i8, b1, {', '.join(['f8'] * N_ERRS)}))(f8[:, :, ::1], f8[:, ::1], f8[::1], f8[:, ::1], f8[:, ::1], i8[::1], f8[:, ::1], "
        f"f8[::1], f8[:, :, ::1], f8[:, ::1], {_READ_ONLY}, i8[::1], {_READ_ONLY}, {_READ_ONLY}, f8[::1], "
        f"f8[:, :, ::1], i8[:, ::1], f8[:, :, :, ::1], f8[:, ::1], f8[:, ::1], f8[::1], f8[:, ::1], "
        "f8[:, :, ::1], f8[:, ::1], f8[:, ::1], f8[::1])")
def solve(soles, hands, com_target, R, T0, flags, warm_T, warm_c, warm_transforms, warm_hands_t,
          q_free, idx, lower, upper, par, sens, kin_i, rod, origin_p, mass_mc,
          q, T, transforms, hands_t, gain_out, com_t):
    """Whole-body IK (see ``robots.ik``). Inputs: ``soles`` (2, 4, 4 world), ``hands`` (2, 3:
    torso frame, or world with ``flags[F_HANDS_WORLD]``), ``com_target`` (3,) and torso
    rotation ``R`` with ``flags[F_COM]`` else the torso pose ``T0``; the warm start (previous
    torso pose, its CoM and links' transforms (n, 4, 4) and hands (2, 3) in its torso frame) with
    ``flags[F_WARM]``; ``q_free`` the head/hand joints; ``par`` = (elbow yaw, wrist yaw of the
    left arm, hip yaw-pitch left weight, CoM tolerance m, max iterations, and the tolerances of
    a reachable result: position m, rotation rad, CoM m); ``sens`` (4, 3, 3): W_foot, W_hand,
    G_torso_hands, G_world_hands (torso axes). Outputs into ``q``, ``T``, ``transforms``,
    ``hands_t``, ``gain_out``, ``com_t`` (the CoM in the torso frame); returns the CoM
    iterations, the joints clamped to their limits (bit j: joint j), whether every error is
    within its tolerance and the N_ERRS errors — or (``REFUSED``, 0, False, NaN...), the outputs
    untouched, for a target not finite or a rotation not proper (:func:`targets_ok`)."""
    if not targets_ok(soles, hands, com_target, R, TARGET_ROT_TOL):
        return REFUSED, 0, False, nan, nan, nan, nan, nan, nan, nan, nan
    hands_world = flags[F_HANDS_WORLD] != 0
    ey, wy, w_left, tol, max_iter = par[0], par[1], par[2], par[3], int(par[4])
    w_foot, w_hand = sens[0], sens[1]
    G = sens[3] if hands_world else sens[2]
    T[:, :] = T0
    com_err, iters = 0.0, 0
    clamped = np.empty(q.shape[0], dtype=np.bool_)
    if flags[F_COM] == 0:
        q[:] = q_free
        if hands_world:
            _hands_in_torso(hands, T, hands_t)
        else:
            hands_t[:, :] = hands
        arms(q, hands_t, idx, lower, upper, ey, wy)
        _finish(q, T, soles, idx, lower, upper, w_left, kin_i, rod, origin_p, mass_mc, transforms, clamped, com_t)
        gain_out[:, :] = G
    else:
        T[:3, :3] = R
        T[3, :3] = 0.0
        T[3, 3] = 1.0
        if flags[F_WARM] == 0:
            T[:3, 3] = com_target - mv(R, np.array([0.02, 0.0, -0.04]))
        else:
            # first-order prediction from the previous solution: the CoM target's motion, and
            # the CoM moved by the feet and the hands since (x = G (e - W_f df - W_h dh), torso
            # axes; the previous CoM counts as if the torso had turned in place)
            p_prev = warm_T[:3, 3]
            Rt = np.ascontiguousarray(R.T)
            M = mm(Rt, warm_T[:3, :3])
            warm_soles = warm_transforms[idx[I_SOLE], :3, 3] + warm_transforms[idx[I_SOLE + 1], :3, 3]
            df = mv(Rt, soles[0, :3, 3] + soles[1, :3, 3] - 2.0 * p_prev) - mv(M, warm_soles)
            rhs = mv(Rt, com_target - p_prev) - warm_c - mv(w_foot, df)
            if hands_world and flags[F_WARM_HANDS] != 0:
                dh = mv(Rt, hands[0] + hands[1] - 2.0 * p_prev) - mv(M, warm_hands_t[0] + warm_hands_t[1])
                rhs = rhs - mv(w_hand, dh)
            T[:3, 3] = p_prev + mv(R, mv(G, rhs))
        gain = mm(mm(R, G), R.T)    # world axes
        prev_x = np.zeros(3)
        prev_e = np.zeros(3)
        err = np.zeros(3)
        for it in range(1, max_iter + 1):
            iters = it
            q[:] = q_free
            if hands_world:  # the hands move with the torso: re-solve the arms
                _hands_in_torso(hands, T, hands_t)
            else:
                hands_t[:, :] = hands
            arms(q, hands_t, idx, lower, upper, ey, wy)
            com = _finish(q, T, soles, idx, lower, upper, w_left, kin_i, rod, origin_p, mass_mc,
                          transforms, clamped, com_t)
            err = com_target - com
            com_err = sqrt(err[0] * err[0] + err[1] * err[1] + err[2] * err[2])
            if com_err < tol or it == max_iter:
                break
            if it > 1:  # Broyden update of the inverse sensitivity
                dx, dfe = T[:3, 3] - prev_x, prev_e - err
                gdf = mv(gain, dfe)
                denom = dot3(dx, gdf)
                if abs(denom) > 1e-12:
                    gain = gain + np.outer(dx - gdf, mtv(gain, dx)) / denom
            prev_x[:] = T[:3, 3]
            prev_e[:] = err
            T[:3, 3] = project_reach(T[:3, 3] + mv(gain, err), R, soles)
        gain_out[:, :] = gain
    # residuals, recomputed from FK of the clamped angles
    errs = np.empty(N_ERRS)
    yaw_err = 0.0
    for k in range(2):
        s = idx[I_SOLE + k]
        Tw = mm(T, transforms[s, :3, :])
        dp = 0.0
        tr = 0.0
        for r in range(3):
            d = Tw[r, 3] + T[r, 3] - soles[k, r, 3]
            dp += d * d
            for c in range(3):
                tr += Tw[r, c] * soles[k, r, c]
        errs[k] = sqrt(dp)
        errs[2 + k] = acos(min(1.0, max(-1.0, (tr - 1.0) / 2.0)))
        d00 = soles[k, 0, 0] * Tw[0, 0] + soles[k, 1, 0] * Tw[1, 0] + soles[k, 2, 0] * Tw[2, 0]
        d01 = soles[k, 0, 0] * Tw[0, 1] + soles[k, 1, 0] * Tw[1, 1] + soles[k, 2, 0] * Tw[2, 1]
        d10 = soles[k, 0, 1] * Tw[0, 0] + soles[k, 1, 1] * Tw[1, 0] + soles[k, 2, 1] * Tw[2, 0]
        d11 = soles[k, 0, 1] * Tw[0, 1] + soles[k, 1, 1] * Tw[1, 1] + soles[k, 2, 1] * Tw[2, 1]
        yaw_err += 0.5 * atan2(d10 - d01, d00 + d11)   # target → achieved about z
        h = idx[I_HAND + k]
        dh2 = 0.0
        for r in range(3):
            d = transforms[h, r, 3] - hands_t[k, r]
            dh2 += d * d
        errs[4 + k] = sqrt(dh2)
    errs[6] = com_err
    errs[7] = yaw_err
    mask = 0
    for j in range(q.shape[0]):
        if clamped[j]:
            mask |= 1 << j
    pos_tol, rot_tol = par[5], par[6]
    reachable = (errs[0] <= pos_tol and errs[1] <= pos_tol and errs[4] <= pos_tol
                 and errs[5] <= pos_tol and errs[2] <= rot_tol and errs[3] <= rot_tol
                 and errs[6] <= par[7])
    return (iters, mask, reachable, errs[0], errs[1], errs[2], errs[3], errs[4], errs[5], errs[6],
            errs[7])
