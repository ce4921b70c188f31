"""The NAO H25 model loaded from ``assets/nao/nao.urdf`` (written by ``robots.nao_urdf``).

All 25-vectors of joint angles (rad) are in LoLA order, ``robots.nao_joints.LOLA_JOINTS``. The URDF has
26 revolute joints: ``RHipYawPitch`` mimics ``LHipYawPitch`` (one motor; the left wins).

What the model and the kinematics read from the URDF (``UrdfArrays``) is cached on disk, keyed by
the URDF file's SHA-256, in ``robots/__pycache__`` beside numba's kernel caches: a start-up loads
it with numpy alone. A missing, stale or unreadable cache is parsed again with yourdfpy and
rewritten atomically; where the folder is read-only the URDF is parsed each time.
"""

from __future__ import annotations

import hashlib
import io
import math
import os
import tempfile
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, fields
from functools import cached_property, lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from robots.nao_joints import COUPLED_JOINT, JOINT_INDEX, LOLA_JOINTS, N_JOINTS

if TYPE_CHECKING:
    import yourdfpy

URDF_PATH = Path(__file__).resolve().parents[1] / "assets" / "nao" / "nao.urdf"
CACHE_DIR = Path(__file__).resolve().parent / "__pycache__"
CACHE_FORMAT = 1      # bump when UrdfArrays or its extraction changes: older caches are then stale


@dataclass(frozen=True)
class UrdfArrays:
    """A URDF's links and joints as read-only arrays, in the file's order.

    Attributes:
        link_name: (L,) link names.
        link_has_inertial: (L,) whether the link has an ``<inertial>``.
        link_mass_kg: (L,) link masses (kg; 0 without an inertial).
        link_com_m: (L, 3) link CoMs in the link frame (m; 0 without an inertial).
        joint_name, joint_type, joint_parent, joint_child: (J,) joint names, types, parent and
            child link names.
        joint_origin: (J, 4, 4) the child link's frame in the parent's at zero angle (m).
        joint_axis: (J, 3) joint axes in the child frame, as written (yourdfpy's [1, 0, 0] if absent).
        joint_lower, joint_upper: (J,) position limits (rad; NaN where the URDF gives none).
        joint_velocity: (J,) velocity limits (rad/s; NaN where none).
    """

    link_name: np.ndarray
    link_has_inertial: np.ndarray
    link_mass_kg: np.ndarray
    link_com_m: np.ndarray
    joint_name: np.ndarray
    joint_type: np.ndarray
    joint_parent: np.ndarray
    joint_child: np.ndarray
    joint_origin: np.ndarray
    joint_axis: np.ndarray
    joint_lower: np.ndarray
    joint_upper: np.ndarray
    joint_velocity: np.ndarray

    def __post_init__(self) -> None:
        n_links, n_joints = len(self.link_name), len(self.joint_name)
        kinds = {"link_name": ("U", (n_links,)), "link_has_inertial": ("b", (n_links,)),
                 "link_mass_kg": ("f", (n_links,)), "link_com_m": ("f", (n_links, 3)),
                 "joint_name": ("U", (n_joints,)), "joint_type": ("U", (n_joints,)),
                 "joint_parent": ("U", (n_joints,)), "joint_child": ("U", (n_joints,)),
                 "joint_origin": ("f", (n_joints, 4, 4)), "joint_axis": ("f", (n_joints, 3)),
                 "joint_lower": ("f", (n_joints,)), "joint_upper": ("f", (n_joints,)),
                 "joint_velocity": ("f", (n_joints,))}
        for name, (kind, shape) in kinds.items():
            arr = getattr(self, name)
            if not isinstance(arr, np.ndarray) or arr.dtype.kind != kind or arr.shape != shape:
                raise ValueError(f"UrdfArrays.{name}: expected dtype kind {kind!r} and shape "
                                 f"{shape}, got {getattr(arr, 'dtype', type(arr))} {np.shape(arr)}")
            arr.setflags(write=False)
        for name in ("link_mass_kg", "link_com_m", "joint_origin", "joint_axis"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"UrdfArrays.{name} has non-finite entries")


def parse_urdf_arrays(urdf: bytes) -> UrdfArrays:
    """Parse URDF text with yourdfpy into ``UrdfArrays`` (no meshes, no scene graph).

    Args:
        urdf: the URDF file's bytes.

    Returns:
        Its links and joints as arrays.
    """
    import yourdfpy  # imports trimesh, scipy and networkx: only on a cache miss

    robot = yourdfpy.URDF.load(io.BytesIO(urdf), load_meshes=False, build_scene_graph=False).robot
    inertials = [link.inertial for link in robot.links]
    joints, limits = robot.joints, [j.limit for j in robot.joints]

    def limit(attr: str) -> np.ndarray:
        vals = [None if lim is None else getattr(lim, attr) for lim in limits]
        return np.array([np.nan if v is None else v for v in vals], dtype=float)

    def origin(T: np.ndarray | None) -> np.ndarray:
        return np.eye(4) if T is None else np.asarray(T, dtype=float)

    return UrdfArrays(
        link_name=np.array([link.name for link in robot.links], dtype=str),
        link_has_inertial=np.array([i is not None for i in inertials], dtype=bool),
        link_mass_kg=np.array([0.0 if i is None else i.mass for i in inertials], dtype=float),
        link_com_m=np.array([np.zeros(3) if i is None else origin(i.origin)[:3, 3]
                             for i in inertials], dtype=float).reshape(-1, 3),
        joint_name=np.array([j.name for j in joints], dtype=str),
        joint_type=np.array([j.type for j in joints], dtype=str),
        joint_parent=np.array([j.parent for j in joints], dtype=str),
        joint_child=np.array([j.child for j in joints], dtype=str),
        joint_origin=np.array([origin(j.origin) for j in joints], dtype=float).reshape(-1, 4, 4),
        joint_axis=np.array([np.zeros(3) if j.axis is None else j.axis for j in joints],
                            dtype=float).reshape(-1, 3),
        joint_lower=limit("lower"), joint_upper=limit("upper"), joint_velocity=limit("velocity"),
    )


def cache_path(urdf_path: Path | str, cache_dir: Path | str = CACHE_DIR) -> Path:
    """The cache file of ``urdf_path``'s arrays in ``cache_dir`` (one file per URDF name)."""
    return Path(cache_dir) / f"{Path(urdf_path).name}.arrays-v{CACHE_FORMAT}.npz"


def load_urdf_arrays(urdf_path: Path | str, cache_dir: Path | str | None = CACHE_DIR) -> UrdfArrays:
    """The URDF's arrays: from the cache when it holds this file's SHA-256, else parsed (and the
    cache rewritten atomically; a read-only ``cache_dir`` is left alone).

    Args:
        urdf_path: the URDF file.
        cache_dir: the cache's folder; None parses without a cache.

    Returns:
        The arrays ``parse_urdf_arrays`` gives for the file's current content.
    """
    urdf = Path(urdf_path).read_bytes()
    if cache_dir is None:
        return parse_urdf_arrays(urdf)
    digest = hashlib.sha256(urdf).hexdigest()
    path = cache_path(urdf_path, cache_dir)
    cached = _read_cache(path, digest)
    if cached is not None:
        return cached
    arrays = parse_urdf_arrays(urdf)
    _write_cache(path, digest, arrays)
    return arrays


def _read_cache(path: Path, digest: str) -> UrdfArrays | None:
    """The cached arrays when ``path`` is a readable cache of this format and digest; else None."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if int(z["cache_format"]) != CACHE_FORMAT or str(z["urdf_sha256"]) != digest:
                return None
            return UrdfArrays(**{f.name: z[f.name] for f in fields(UrdfArrays)})
    except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile):
        return None     # missing, truncated, not an npz, or missing or malformed arrays


def _write_cache(path: Path, digest: str, arrays: UrdfArrays) -> None:
    """Write the cache atomically (a temporary file renamed over it); nothing on OSError."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    except OSError:
        return          # a read-only install: the URDF is parsed at each start-up
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, cache_format=np.int64(CACHE_FORMAT), urdf_sha256=np.str_(digest),
                     **{fl.name: getattr(arrays, fl.name) for fl in fields(UrdfArrays)})
        os.chmod(tmp, 0o644)        # mkstemp's 0600 would hide it from other users
        os.replace(tmp, path)
    except OSError:
        pass            # a full disk or a vanished folder: the next start-up parses again
    finally:
        Path(tmp).unlink(missing_ok=True)       # only left when the rename did not happen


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
    """The NAO's URDF as joint names, limits, link masses (kg) and CoMs (m).

    Args:
        urdf_path: the URDF file.
        cache_dir: where its arrays are cached (``load_urdf_arrays``); None parses it.

    Raises:
        ValueError: the URDF lacks one of the NAO's joints or gives a joint no finite limits.
    """

    def __init__(self, urdf_path: Path | str = URDF_PATH, cache_dir: Path | str | None = CACHE_DIR) -> None:
        self.urdf_path = Path(urdf_path)
        self.arrays = arrays = load_urdf_arrays(self.urdf_path, cache_dir)
        joints = {str(name): j for j, name in enumerate(arrays.joint_name)}
        missing = [n for n in LOLA_JOINTS + (COUPLED_JOINT,) if n not in joints]
        if missing:
            raise ValueError(f"URDF {self.urdf_path} lacks joints {missing}")
        self.joint_names: tuple[str, ...] = LOLA_JOINTS
        rows = [joints[n] for n in LOLA_JOINTS]
        self.limits = JointLimits(lower=arrays.joint_lower[rows].copy(),
                                  upper=arrays.joint_upper[rows].copy(),
                                  velocity=arrays.joint_velocity[rows].copy())
        bad = [n for n, lo, hi, v in zip(LOLA_JOINTS, self.limits.lower, self.limits.upper,
                                         self.limits.velocity)
               if not (np.isfinite(lo) and np.isfinite(hi) and np.isfinite(v) and lo <= hi and v > 0)]
        if bad:
            raise ValueError(f"URDF {self.urdf_path} gives no finite limits (lower <= upper, "
                             f"velocity > 0) for joints {bad}")
        for arr in (self.limits.lower, self.limits.upper, self.limits.velocity):
            arr.setflags(write=False)
        self.link_masses: dict[str, float] = {
            str(name): float(mass) for name, mass, has in
            zip(arrays.link_name, arrays.link_mass_kg, arrays.link_has_inertial) if has
        }
        self.total_mass = float(sum(self.link_masses.values()))

    @cached_property
    def urdf(self) -> yourdfpy.URDF:
        """The URDF parsed by yourdfpy (no meshes, no scene graph), on first access."""
        import yourdfpy
        return yourdfpy.URDF.load(str(self.urdf_path), load_meshes=False, build_scene_graph=False)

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


def as_joint_vector(q: np.ndarray, finite: bool = True) -> np.ndarray:
    """Validate a LoLA-order 25-vector (rad): shape and, with ``finite`` (else the caller's
    compiled pass does), finiteness; ValueError otherwise."""
    arr = np.asarray(q, dtype=float)
    if arr.shape != (N_JOINTS,):
        raise ValueError(f"expected {N_JOINTS} joint angles in LoLA order, got shape {arr.shape}")
    if finite and not math.isfinite(arr.sum()):  # one reduction: a NaN, an inf or an overflow
        bad = [LOLA_JOINTS[i] for i in np.flatnonzero(~np.isfinite(arr))]
        if bad:
            raise ValueError(f"non-finite joint angles for {bad}")
    return arr


@lru_cache(maxsize=1)
def default_model() -> NaoModel:
    """The shared model of ``assets/nao/nao.urdf``, loaded once."""
    return NaoModel()
