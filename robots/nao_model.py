"""The NAO H25 model loaded from ``assets/nao/nao.urdf`` (written by ``robots.nao_urdf``).

All 25-vectors of joint angles (rad) are in LoLA order, ``robots.nao_joints.LOLA_JOINTS``. The URDF has
26 revolute joints: ``RHipYawPitch`` mimics ``LHipYawPitch`` (one motor; the left wins).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import yourdfpy

from robots.nao_joints import COUPLED_JOINT, JOINT_INDEX, LOLA_JOINTS, N_JOINTS

URDF_PATH = Path(__file__).resolve().parents[1] / "assets" / "nao" / "nao.urdf"



@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits in LoLA order: positions (rad) and velocities (rad/s)."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray


@dataclass(frozen=True)
class ClampResult:
    """Joint angles (rad, LoLA order) brought within limits and the names that were clamped."""

    q: np.ndarray
    clamped: tuple[str, ...]


class NaoModel:
    """The URDF, parsed once: joint names, limits, link masses (kg) and CoMs (m)."""

    def __init__(self, urdf_path: Path | str = URDF_PATH) -> None:
        self.urdf_path = Path(urdf_path)
        self.urdf = yourdfpy.URDF.load(str(self.urdf_path), load_meshes=False, build_scene_graph=False)
        joints = self.urdf.joint_map
        missing = [n for n in LOLA_JOINTS + (COUPLED_JOINT,) if n not in joints]
        if missing:
            raise ValueError(f"URDF {self.urdf_path} lacks joints {missing}")
        self.joint_names: tuple[str, ...] = LOLA_JOINTS
        lims = [joints[n].limit for n in LOLA_JOINTS]
        self.limits = JointLimits(
            lower=np.array([lim.lower for lim in lims], dtype=float),
            upper=np.array([lim.upper for lim in lims], dtype=float),
            velocity=np.array([lim.velocity for lim in lims], dtype=float),
        )
        for arr in (self.limits.lower, self.limits.upper, self.limits.velocity):
            arr.setflags(write=False)
        self.link_masses: dict[str, float] = {
            link.name: float(link.inertial.mass)
            for link in self.urdf.robot.links if link.inertial is not None
        }
        self.total_mass = float(sum(self.link_masses.values()))

    def index(self, name: str) -> int:
        """Index of a joint in LoLA order; ValueError for unknown names."""
        try:
            return JOINT_INDEX[name]
        except KeyError:
            raise ValueError(f"unknown NAO joint name {name!r}; known: {', '.join(LOLA_JOINTS)}") from None

    def to_vector(self, angles: Mapping[str, float], default: np.ndarray | None = None) -> np.ndarray:
        """Name -> angle (rad) mapping to a LoLA-order vector; unnamed joints keep ``default``
        (zeros). ``RHipYawPitch`` is accepted; when ``LHipYawPitch`` is also given, the left wins."""
        q = np.zeros(N_JOINTS) if default is None else np.array(default, dtype=float).reshape(N_JOINTS)
        coupled = couple_hip_yaw_pitch(angles)
        for name, value in coupled.items():
            if name == COUPLED_JOINT:
                continue
            q[self.index(name)] = float(value)
        return q

    def to_mapping(self, q: np.ndarray) -> dict[str, float]:
        """LoLA-order vector to name -> angle, including ``RHipYawPitch`` (= LHipYawPitch)."""
        q = as_joint_vector(q)
        out = {name: float(v) for name, v in zip(LOLA_JOINTS, q)}
        out[COUPLED_JOINT] = out["LHipYawPitch"]
        return out

    def clamp_to_limits(self, q: np.ndarray) -> ClampResult:
        """Clamp angles (rad) to the position limits; reports the clamped joint names."""
        q = as_joint_vector(q)
        out = np.clip(q, self.limits.lower, self.limits.upper)
        clamped = tuple(n for n, a, b in zip(LOLA_JOINTS, q, out) if a != b)
        return ClampResult(q=out, clamped=clamped)

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        """True when every angle lies within [lower - tol, upper + tol] (rad)."""
        q = as_joint_vector(q)
        return bool(np.all(q >= self.limits.lower - tol) and np.all(q <= self.limits.upper + tol))


def couple_hip_yaw_pitch(angles: Mapping[str, float]) -> dict[str, float]:
    """One value for both hip yaw-pitch joints: ``LHipYawPitch`` wins over ``RHipYawPitch``;
    a lone ``RHipYawPitch`` sets both. Returns a new mapping with both names when either is set."""
    out = dict(angles)
    if "LHipYawPitch" in out:
        out[COUPLED_JOINT] = out["LHipYawPitch"]
    elif COUPLED_JOINT in out:
        out["LHipYawPitch"] = out[COUPLED_JOINT]
    return out


def as_joint_vector(q: np.ndarray) -> np.ndarray:
    """Validate a LoLA-order 25-vector (rad): shape and finiteness; ValueError otherwise."""
    arr = np.asarray(q, dtype=float)
    if arr.shape != (N_JOINTS,):
        raise ValueError(f"expected {N_JOINTS} joint angles in LoLA order, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = [LOLA_JOINTS[i] for i in np.flatnonzero(~np.isfinite(arr))]
        raise ValueError(f"non-finite joint angles for {bad}")
    return arr


@lru_cache(maxsize=1)
def default_model() -> NaoModel:
    """The shared model of ``assets/nao/nao.urdf``, loaded once."""
    return NaoModel()
