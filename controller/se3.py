r"""Rigid-body helpers on SO(3) and SE(3) for the kinematic estimation of §7 (eq. 21–24).

Transforms are 4×4 homogeneous matrices ``T = [[R, p], [0, 1]]`` (R a rotation, p in m).
Naming follows the rest of the code: ``T_a_b`` is the pose of frame b expressed in frame a, so
``T_a_b @ T_b_c = T_a_c`` and a point ``x_b`` in frame b is ``T_a_b @ [x_b, 1]`` in frame a.
All functions are pure numpy; non-finite or malformed input raises ``ValueError``.
"""

from __future__ import annotations

import math

import numpy as np

_ORTHO_TOL = 1e-6


def hat(w: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix [w]× of a 3-vector, so that ``hat(w) @ v == cross(w, v)``."""
    wx, wy, wz = np.asarray(w, dtype=float).reshape(3)
    return np.array([[0.0, -wz, wy], [wz, 0.0, -wx], [-wy, wx, 0.0]])


def exp_so3(w_rad: np.ndarray) -> np.ndarray:
    """Rotation matrix of the rotation vector ``w_rad`` (axis × angle, rad): Rodrigues' formula."""
    w = np.asarray(w_rad, dtype=float).reshape(3)
    theta = float(np.linalg.norm(w))
    k = hat(w)
    if theta < 1e-8:  # second-order Taylor expansion
        return np.eye(3) + k + 0.5 * (k @ k)
    return (np.eye(3) + (math.sin(theta) / theta) * k
            + ((1.0 - math.cos(theta)) / theta ** 2) * (k @ k))


def log_so3(r: np.ndarray) -> np.ndarray:
    """Rotation vector (rad) of a rotation matrix, angle in [0, π]; inverse of :func:`exp_so3`."""
    r = check_rotation(r)
    cos_t = min(1.0, max(-1.0, 0.5 * (float(np.trace(r)) - 1.0)))
    theta = math.acos(cos_t)
    vee = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if theta < 1e-6:
        return 0.5 * vee
    if math.pi - theta > 1e-3:
        return (theta / (2.0 * math.sin(theta))) * vee
    # Near π: axis from the symmetric part (R + Rᵀ)/2 = cos θ I + (1 − cos θ) n nᵀ.
    nn = (0.5 * (r + r.T) - cos_t * np.eye(3)) / (1.0 - cos_t)
    i = int(np.argmax(np.diag(nn)))
    n = nn[:, i] / math.sqrt(max(nn[i, i], 1e-300))
    if float(n @ vee) < 0.0:
        n = -n
    return theta * n / np.linalg.norm(n)


def rot_x(angle_rad: float) -> np.ndarray:
    """Rotation about x by ``angle_rad``."""
    return exp_so3(np.array([angle_rad, 0.0, 0.0]))


def rot_y(angle_rad: float) -> np.ndarray:
    """Rotation about y by ``angle_rad`` (NAO pitch: positive turns +x towards −z)."""
    return exp_so3(np.array([0.0, angle_rad, 0.0]))


def rot_z(angle_rad: float) -> np.ndarray:
    """Rotation about z by ``angle_rad`` (yaw)."""
    return exp_so3(np.array([0.0, 0.0, angle_rad]))


def make_transform(r: np.ndarray | None = None, p_m: np.ndarray | None = None) -> np.ndarray:
    """4×4 homogeneous transform from a rotation (default identity) and a translation (m)."""
    t = np.eye(4)
    if r is not None:
        t[:3, :3] = check_rotation(r)
    if p_m is not None:
        t[:3, 3] = _finite_vector(p_m, "translation")
    return t


def check_rotation(r: np.ndarray, name: str = "rotation") -> np.ndarray:
    """Return ``r`` as a float 3×3 array; ``ValueError`` unless finite, orthonormal, det +1."""
    r = np.asarray(r, dtype=float)
    if r.shape != (3, 3) or not np.all(np.isfinite(r)):
        raise ValueError(f"{name} must be a finite 3x3 rotation matrix; got shape {r.shape}")
    if (np.max(np.abs(r.T @ r - np.eye(3))) > _ORTHO_TOL
            or abs(float(np.linalg.det(r)) - 1.0) > _ORTHO_TOL):
        raise ValueError(f"{name} must be orthonormal with determinant +1")
    return r


def check_transform(t: np.ndarray, name: str = "transform") -> np.ndarray:
    """Return ``t`` as a float 4×4 array; ``ValueError`` unless a finite rigid transform."""
    t = np.asarray(t, dtype=float)
    if t.shape != (4, 4) or not np.all(np.isfinite(t)):
        raise ValueError(f"{name} must be a finite 4x4 homogeneous transform; got shape {t.shape}")
    if np.max(np.abs(t[3] - np.array([0.0, 0.0, 0.0, 1.0]))) > _ORTHO_TOL:
        raise ValueError(f"{name} must have last row [0, 0, 0, 1]")
    check_rotation(t[:3, :3], f"{name} rotation")
    return t


def inverse(t: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform: [[Rᵀ, −Rᵀ p], [0, 1]] (exact, no matrix inversion)."""
    t = check_transform(t)
    r, p = t[:3, :3], t[:3, 3]
    out = np.eye(4)
    out[:3, :3] = r.T
    out[:3, 3] = -r.T @ p
    return out


def interpolate_rotation(r0: np.ndarray, r1: np.ndarray, s: float) -> np.ndarray:
    """Geodesic interpolation on SO(3): R0 exp(s log(R0ᵀ R1)); s = 0 gives R0, s = 1 gives R1."""
    r0 = check_rotation(r0)
    r1 = check_rotation(r1)
    return r0 @ exp_so3(s * log_so3(r0.T @ r1))


def midpoint(t_a: np.ndarray, t_b: np.ndarray) -> np.ndarray:
    """Midpoint of two poses (eq. 21, 23): mean translation, rotation interpolated at 1/2."""
    t_a = check_transform(t_a, "first pose")
    t_b = check_transform(t_b, "second pose")
    return make_transform(interpolate_rotation(t_a[:3, :3], t_b[:3, :3], 0.5),
                          0.5 * (t_a[:3, 3] + t_b[:3, 3]))


def _finite_vector(v: np.ndarray, name: str, size: int = 3) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(-1)
    if v.shape != (size,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be {size} finite numbers; got {v!r}")
    return v
