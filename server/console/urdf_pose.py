"""Pose a :class:`viser.extras.ViserUrdf` from joint angles without its scene-graph update.

``ViserUrdf.update_cfg`` runs yourdfpy's scene-graph forward kinematics for every link on each
call, too slow for two robots at 30 Hz (docs/benchmarks.md).
Each joint frame of ViserUrdf holds the parent→child transform ``origin · Rot(axis, q)``, so we
compute exactly that for all joints at once with quaternions and set the frames.
"""

from __future__ import annotations

import numpy as np

from robots.nao_joints import LOLA_JOINTS


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (n, 4) wxyz quaternions."""
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=1)


def _quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """wxyz of a proper rotation matrix (Shepperd's method)."""
    t = np.trace(r)
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        return np.array([0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s,
                         (r[1, 0] - r[0, 1]) / s])
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
    q = np.empty(4)
    q[0] = (r[k, j] - r[j, k]) / s
    q[1 + i] = 0.25 * s
    q[1 + j] = (r[j, i] + r[i, j]) / s
    q[1 + k] = (r[k, i] + r[i, k]) / s
    return q


class FastUrdfPose:
    """Sets the joint frames of one ViserUrdf from a 25-vector of angles in LoLA order."""

    def __init__(self, viser_urdf: object, scale: float = 1.0):
        index = {n: i for i, n in enumerate(LOLA_JOINTS)}
        self.frames = list(viser_urdf._joint_frames)             # noqa: SLF001 - see module doc
        joints = list(viser_urdf._joint_map_values)              # noqa: SLF001
        n = len(joints)
        self.origin_q = np.empty((n, 4))
        self.origin_p = np.empty((n, 3))
        self.axis = np.zeros((n, 3))
        self.src = np.full(n, -1)
        self.mult = np.ones(n)
        self.offs = np.zeros(n)
        for k, j in enumerate(joints):
            origin = np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=float)
            self.origin_q[k] = _quat_from_matrix(origin[:3, :3])
            self.origin_p[k] = origin[:3, 3] * scale
            if j.type in ("revolute", "continuous"):
                self.axis[k] = np.asarray(j.axis, dtype=float)
                name = j.name
                if j.mimic is not None:
                    name = j.mimic.joint
                    self.mult[k] = float(j.mimic.multiplier or 1.0)
                    self.offs[k] = float(j.mimic.offset or 0.0)
                self.src[k] = index.get(name, -1)
        self.moving = self.src >= 0
        for k in np.nonzero(~self.moving)[0]:                       # fixed joints: set once
            self.frames[k].wxyz = self.origin_q[k]
            self.frames[k].position = self.origin_p[k]
        self._last: np.ndarray | None = None

    def transforms(self, q_lola: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(wxyz (n, 4), position (n, 3)) of every joint frame for the angles ``q_lola``."""
        q = np.zeros(len(self.src))
        m = self.moving
        q[m] = np.asarray(q_lola, dtype=float)[self.src[m]] * self.mult[m] + self.offs[m]
        half = 0.5 * q
        rot = np.concatenate([np.cos(half)[:, None], self.axis * np.sin(half)[:, None]], axis=1)
        return _quat_mul(self.origin_q, rot), self.origin_p

    def update(self, q_lola: np.ndarray, tol_rad: float = 1e-4) -> None:
        """Send the joint frames that turned more than ``tol_rad`` since they were last sent
        (a quaternion moves by half the angle: compared at ``tol_rad / 2``)."""
        wxyz, _ = self.transforms(q_lola)
        last = self._last
        if last is None:
            send = np.nonzero(self.moving)[0]
            for k in send:
                self.frames[k].position = self.origin_p[k]
            self._last = last = wxyz.copy()
        else:
            send = np.nonzero(self.moving & (np.abs(wxyz - last).max(axis=1) > 0.5 * tol_rad))[0]
        for k in send:
            self.frames[k].wxyz = wxyz[k]
        last[send] = wxyz[send]
