"""Forward kinematics, CoM and Jacobians of the NAO (torso frame is the base).

The kinematic tree is built once from the model's URDF arrays (``NaoKinematics.__init__``); FK then runs as the
compiled kernel ``robots.fk_kernels.forward`` (a few microseconds), Jacobians in numpy. Joint vectors are 25 angles (rad) in
LoLA order; positions in m; poses as 4x4 homogeneous matrices. ``T_world_torso`` maps torso
coordinates to world coordinates.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from math import cos, sin

import numpy as np

from robots import fk_kernels as _kernels
from robots.nao_joints import COUPLED_JOINT, JOINT_INDEX, N_JOINTS
from robots.nao_model import NaoModel, as_joint_vector, default_model

END_FRAMES = ("torso", "l_hand", "r_hand", "l_sole", "r_sole", "l_ankle", "r_ankle", "Head")


def rot_x(a: float) -> np.ndarray:
    """3x3 rotation about x by ``a`` rad."""
    c, s = cos(a), sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """3x3 rotation about y by ``a`` rad."""
    c, s = cos(a), sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


_I3 = np.eye(3)


def rot_z(a: float) -> np.ndarray:
    """3x3 rotation about z by ``a`` rad."""
    c, s = cos(a), sin(a)
    R = _I3.copy()                  # filled in place: a nested list's array costs twice as much
    R[0, 0], R[0, 1] = c, -s
    R[1, 0], R[1, 1] = s, c
    return R


def _skew(v: np.ndarray) -> np.ndarray:
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


@dataclass(frozen=True)
class Forward:
    """Result of one FK evaluation: link poses (L, 4, 4) in the torso frame, and the CoM (m)."""

    transforms: np.ndarray
    link_index: Mapping[str, int]
    com_in_torso_m: np.ndarray

    @property
    def rotations(self) -> np.ndarray:
        """(L, 3, 3) link orientations in the torso frame."""
        return self.transforms[:, :3, :3]

    @property
    def positions(self) -> np.ndarray:
        """(L, 3) link origins (m) in the torso frame."""
        return self.transforms[:, :3, 3]

    def pose(self, frame: str, T_world_torso: np.ndarray | None = None) -> np.ndarray:
        """4x4 pose of ``frame`` in the torso frame, or in the world when ``T_world_torso`` is given."""
        i = _frame_index(self.link_index, frame)
        T = self.transforms[i].copy()
        return T if T_world_torso is None else np.asarray(T_world_torso, dtype=float) @ T

    def com(self, T_world_torso: np.ndarray | None = None) -> np.ndarray:
        """Whole-robot CoM (m) in the torso frame, or in the world."""
        if T_world_torso is None:
            return self.com_in_torso_m.copy()
        T = np.asarray(T_world_torso, dtype=float)
        return T[:3, :3] @ self.com_in_torso_m + T[:3, 3]


def _frame_index(link_index: Mapping[str, int], frame: str) -> int:
    try:
        return link_index[frame]
    except KeyError:
        raise ValueError(f"unknown frame {frame!r}; known links: {', '.join(link_index)}") from None


class NaoKinematics:
    """Forward kinematics of the URDF tree, precomputed once from a ``NaoModel``."""

    def __init__(self, model: NaoModel | None = None) -> None:
        self.model = model or default_model()
        urdf = self.model.arrays
        joint_names, parents, childs = (urdf.joint_name.tolist(), urdf.joint_parent.tolist(),
                                        urdf.joint_child.tolist())
        joint_of_child = {child: j for j, child in enumerate(childs)}
        row_of_link = {name: k for k, name in enumerate(urdf.link_name.tolist())}
        order = ["torso"]
        children: dict[str, list[str]] = {}
        for parent, child in zip(parents, childs):
            children.setdefault(parent, []).append(child)
        for name in order:  # breadth-first: parents before children
            order.extend(children.get(name, []))
        n = len(order)
        self.link_names: tuple[str, ...] = tuple(order)
        self.link_index: dict[str, int] = {name: i for i, name in enumerate(order)}
        self.parent = np.full(n, -1, dtype=int)
        self.depth = np.zeros(n, dtype=int)
        self.origin_R = np.tile(np.eye(3), (n, 1, 1))
        self.origin_p = np.zeros((n, 3))
        self.axis = np.zeros((n, 3))
        self.q_index = np.full(n, -1, dtype=int)
        self.mass = np.zeros(n)
        self.com_local = np.zeros((n, 3))
        for i, name in enumerate(order):
            k = row_of_link[name]
            if urdf.link_has_inertial[k]:
                self.mass[i] = urdf.link_mass_kg[k]
                self.com_local[i] = urdf.link_com_m[k]
            if i == 0:
                continue
            j = joint_of_child[name]
            self.parent[i] = self.link_index[parents[j]]
            self.depth[i] = self.depth[self.parent[i]] + 1
            origin = urdf.joint_origin[j]
            self.origin_R[i], self.origin_p[i] = origin[:3, :3], origin[:3, 3]
            if urdf.joint_type[j] in ("revolute", "continuous"):
                axis = urdf.joint_axis[j]
                self.axis[i] = axis / np.linalg.norm(axis)
                qname = "LHipYawPitch" if joint_names[j] == COUPLED_JOINT else joint_names[j]
                self.q_index[i] = JOINT_INDEX[qname]
        self.total_mass = float(self.mass.sum())
        self._K = np.array([_skew(a) for a in self.axis])
        self._K2 = self._K @ self._K
        self._moving = self.q_index >= 0
        assert all(self.parent[i] < i for i in range(1, n))  # breadth-first: parents first
        # subtree[j, i]: link i moves with joint j (i is j or a descendant of j)
        sub = np.eye(n, dtype=bool)
        for i in range(n - 1, 0, -1):
            sub[self.parent[i]] |= sub[i]
        self._subtree = sub.astype(float)
        self._ancestors = sub.T.copy()  # ancestors[i, j]: j is i or an ancestor of i
        self._select = np.zeros((n, N_JOINTS))
        self._select[np.flatnonzero(self._moving), self.q_index[self._moving]] = 1.0
        self._mass_sub = self._subtree @ self.mass
        # packed constants of the compiled FK (robots.ik_kernels): Rodrigues about each joint
        # axis premultiplied by the joint origin, R = rod[0] + sin(q) rod[1] + (1 - cos(q)) rod[2]
        kin_i = np.stack([np.where(self._moving, self.q_index, -1), self.parent], axis=1)
        rod = np.stack([self.origin_R, self.origin_R @ self._K, self.origin_R @ self._K2])
        mass_mc = np.column_stack([self.mass, self.mass[:, None] * self.com_local])
        self.packed = (np.ascontiguousarray(kin_i, dtype=np.int64), np.ascontiguousarray(rod),
                       np.ascontiguousarray(self.origin_p), np.ascontiguousarray(mass_mc))

    def forward(self, q: np.ndarray) -> Forward:
        """Link poses (torso frame) and the CoM for joint angles ``q`` (rad, LoLA order)."""
        q = as_joint_vector(q)
        T = np.empty((len(self.link_names), 4, 4))
        com = _kernels.forward(np.ascontiguousarray(q), *self.packed, T)
        return Forward(transforms=T, link_index=self.link_index, com_in_torso_m=com)

    def frame_pose(self, q: np.ndarray, frame: str, T_world_torso: np.ndarray | None = None) -> np.ndarray:
        """4x4 pose of ``frame`` in the torso frame (or world with ``T_world_torso``)."""
        return self.forward(q).pose(frame, T_world_torso)

    def frame_poses(self, q: np.ndarray, T_world_torso: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Poses of torso, hands, soles, ankles and head (``END_FRAMES``)."""
        fk = self.forward(q)
        return {name: fk.pose(name, T_world_torso) for name in END_FRAMES}

    def com(self, q: np.ndarray, T_world_torso: np.ndarray | None = None) -> np.ndarray:
        """Whole-robot CoM (m), torso frame or world."""
        return self.forward(q).com(T_world_torso)

    def _axes(self, fk: Forward) -> np.ndarray:
        return np.einsum("nij,nj->ni", fk.rotations, self.axis)

    def frame_jacobian(self, q: np.ndarray, frame: str, fk: Forward | None = None) -> np.ndarray:
        """(6, 25) Jacobian of ``frame`` in the torso frame: rows 0-2 d(position)/dq (m/rad),
        rows 3-5 angular velocity per joint rate (rad/rad)."""
        fk = fk or self.forward(q)
        i = _frame_index(self.link_index, frame)
        w = self._axes(fk) * self._ancestors[i][:, None]
        lin = np.cross(w, fk.positions[i] - fk.positions)
        return np.vstack([lin.T @ self._select, w.T @ self._select])

    def position_jacobian(self, q: np.ndarray, frame: str) -> np.ndarray:
        """(3, 25) Jacobian of the origin of ``frame`` (m/rad), torso frame."""
        return self.frame_jacobian(q, frame)[:3]

    def com_jacobian(self, q: np.ndarray, fk: Forward | None = None) -> np.ndarray:
        """(3, 25) Jacobian of the whole-robot CoM in the torso frame (m/rad)."""
        fk = fk or self.forward(q)
        com_links = fk.positions + np.einsum("nij,nj->ni", fk.rotations, self.com_local)
        first_moment = self._subtree @ (self.mass[:, None] * com_links)
        lever = first_moment - self._mass_sub[:, None] * fk.positions
        cols = np.cross(self._axes(fk), lever) / self.total_mass
        return cols.T @ self._select


@lru_cache(maxsize=1)
def default_kinematics() -> NaoKinematics:
    """Shared kinematics of the default model, built once."""
    return NaoKinematics()


def hand_transforms(q: np.ndarray | Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """(T_torso^l_hand, T_torso^r_hand), 4x4 in the torso frame (m), from measured joint
    angles: a LoLA-order 25-vector or a name -> angle mapping (unnamed joints are 0 rad)."""
    kin = default_kinematics()
    if isinstance(q, Mapping):
        q = kin.model.to_vector(q)
    fk = kin.forward(q)
    return fk.pose("l_hand"), fk.pose("r_hand")
