"""Compiled (numba) kernels of the NAO's forward kinematics and the small linear algebra
the IK kernels (``robots.ik_kernels``) share.

Nothing here checks its inputs: ``robots.kinematics`` validates and packs. Units: m, rad; joint
vectors are 25 angles in LoLA order; poses 4x4. Packed constants (built by
``robots.kinematics.NaoKinematics``): ``kin_i`` (n, 2) int: each link's joint index (-1: fixed)
and parent (-1: root); ``rod`` (3, n, 3, 3): a link's rotation is rod[0] + sin(q) rod[1] +
(1 - cos(q)) rod[2] (Rodrigues, premultiplied by the joint origin); ``origin_p`` (n, 3);
``mass_mc`` (n, 4): mass and mass x local CoM.
"""

from __future__ import annotations

from math import cos, isfinite, sin

import numpy as np

from controller.compiled import kernel


@kernel()
def mv(A, x):
    """A x for a 3x3 (or 3xk leading block) A and a 3-vector x."""
    out = np.empty(3)
    for r in range(3):
        out[r] = A[r, 0] * x[0] + A[r, 1] * x[1] + A[r, 2] * x[2]
    return out


@kernel()
def mtv(A, x):
    """A^T x for a 3x3 A."""
    out = np.empty(3)
    for r in range(3):
        out[r] = A[0, r] * x[0] + A[1, r] * x[1] + A[2, r] * x[2]
    return out


@kernel()
def mm(A, B):
    """A B for a 3x3 A and a 3xk B."""
    out = np.empty((3, B.shape[1]))
    for r in range(3):
        for c in range(B.shape[1]):
            out[r, c] = A[r, 0] * B[0, c] + A[r, 1] * B[1, c] + A[r, 2] * B[2, c]
    return out


@kernel()
def dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel("b1(Array(f8, 1, 'C', readonly=True))")
def all_finite(a):
    """True when no element of ``a`` is NaN or infinite."""
    for x in a.flat:
        if not isfinite(x):
            return False
    return True


@kernel("b1(Array(f8, 2, 'A', readonly=True), f8)")
def is_rotation(T, tol):
    """True when the leading 3x3 block of ``T`` is orthonormal (within ``tol``) and proper."""
    for r in range(3):
        for c in range(3):
            d = T[r, 0] * T[c, 0] + T[r, 1] * T[c, 1] + T[r, 2] * T[c, 2] - (1.0 if r == c else 0.0)
            if abs(d) > tol:
                return False
    det = (T[0, 0] * (T[1, 1] * T[2, 2] - T[1, 2] * T[2, 1]) - T[0, 1] * (T[1, 0] * T[2, 2] - T[1, 2] * T[2, 0])
           + T[0, 2] * (T[1, 0] * T[2, 1] - T[1, 1] * T[2, 0]))
    return det > 0.0


@kernel("f8[::1](f8[::1], i8[:, ::1], f8[:, :, :, ::1], f8[:, ::1], f8[:, ::1], f8[:, :, ::1])")
def forward(q, kin_i, rod, origin_p, mass_mc, T):
    """Link poses (n, 4, 4) into ``T`` (torso frame, parents before children) and the CoM."""
    n = kin_i.shape[0]
    com = np.zeros(3)
    total = 0.0
    L = np.empty((3, 3))
    for i in range(n):
        j = kin_i[i, 0]
        a = q[j] if j >= 0 else 0.0
        s, c1 = sin(a), 1.0 - cos(a)
        for r in range(3):
            for c in range(3):
                L[r, c] = rod[0, i, r, c] + s * rod[1, i, r, c] + c1 * rod[2, i, r, c]
        p = kin_i[i, 1]
        if p < 0:
            for r in range(3):
                for c in range(3):
                    T[i, r, c] = L[r, c]
                T[i, r, 3] = origin_p[i, r]
        else:
            for r in range(3):
                for c in range(3):
                    T[i, r, c] = T[p, r, 0] * L[0, c] + T[p, r, 1] * L[1, c] + T[p, r, 2] * L[2, c]
                T[i, r, 3] = (T[p, r, 3] + T[p, r, 0] * origin_p[i, 0] + T[p, r, 1] * origin_p[i, 1]
                              + T[p, r, 2] * origin_p[i, 2])
        T[i, 3, 0], T[i, 3, 1], T[i, 3, 2], T[i, 3, 3] = 0.0, 0.0, 0.0, 1.0
        m = mass_mc[i, 0]
        total += m
        for r in range(3):
            com[r] += (m * T[i, r, 3] + T[i, r, 0] * mass_mc[i, 1] + T[i, r, 1] * mass_mc[i, 2]
                       + T[i, r, 2] * mass_mc[i, 3])
    for r in range(3):
        com[r] /= total
    return com


@kernel()
def _object_pose(q, kin_i, rod, origin_p, mass_mc, T, i_l, i_r, grasp_rot, grasp_l, grasp_r):
    """The object's position in the torso (eq. 21 with level hands: the grasp's rotation, the
    mean of the two hands' predictions) and the robot's CoM, from joint angles ``q``."""
    com = forward(q, kin_i, rod, origin_p, mass_mc, T)
    p = np.empty(3)
    for r in range(3):
        p[r] = 0.5 * (T[i_l, r, 3] + grasp_l[r] + T[i_r, r, 3] + grasp_r[r])
    return p, com


@kernel("Tuple((f8[::1], b1))(f8[::1], f8[::1], i8[:, ::1], f8[:, :, :, ::1], f8[:, ::1], f8[:, ::1], "
        "f8[:, :, ::1], i8, i8, f8[:, ::1], f8[::1], f8[::1], f8[:, ::1], f8[::1], f8[::1], f8[:, ::1])")
def relative_com_offset(q1, q2, kin_i, rod, origin_p, mass_mc, T, i_l, i_r,
                        rot1, grasp1_l, grasp1_r, rot2, grasp2_l, grasp2_r, t12):
    """Eq. 21–22 for two robots (``robots.sim_estimation.RelativePoseEstimator``): robot 2's
    torso in robot 1's into ``t12`` (4, 4), and (CoM_2 − CoM_1 in robot 1's torso (m), True),
    returned; (unset, False) and nothing computed when a joint angle is not finite.
    ``rot*`` (3, 3): each robot's grasp rotation; ``grasp*_l/r`` (3,): its grasp translations;
    ``T`` (n, 4, 4): scratch for the link poses."""
    out = np.empty(3)
    for j in range(q1.shape[0]):
        if not (isfinite(q1[j]) and isfinite(q2[j])):
            return out, False
    p1, com1 = _object_pose(q1, kin_i, rod, origin_p, mass_mc, T, i_l, i_r, rot1, grasp1_l,
                            grasp1_r)
    p2, com2 = _object_pose(q2, kin_i, rod, origin_p, mass_mc, T, i_l, i_r, rot2, grasp2_l,
                            grasp2_r)
    for r in range(3):              # R12 = R1 R2^T
        for c in range(3):
            t12[r, c] = rot1[r, 0] * rot2[c, 0] + rot1[r, 1] * rot2[c, 1] + rot1[r, 2] * rot2[c, 2]
    for r in range(3):              # p12 = p1 − R12 p2
        t12[r, 3] = p1[r] - (t12[r, 0] * p2[0] + t12[r, 1] * p2[1] + t12[r, 2] * p2[2])
    t12[3, 0], t12[3, 1], t12[3, 2], t12[3, 3] = 0.0, 0.0, 0.0, 1.0
    for r in range(3):              # R12 com2 + p12 − com1
        out[r] = (t12[r, 0] * com2[0] + t12[r, 1] * com2[1] + t12[r, 2] * com2[2] + t12[r, 3]
                  - com1[r])
    return out, True


# ----------------------------------------------------------------------------- legs
