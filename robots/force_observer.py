"""Force observer for a robot without wrist force sensors (§8.2.1–8.2.2): the object's vertical
force on the hands from the feet's pressure sensors.

A standing or slowly walking robot's feet carry its own weight and the load on its hands, so the
FSR total minus the robot's weight is the downward hand force F_z that eq. 29 turns into a mass.
What it cannot see: vertical accelerations of the body (a NAO's CoM height barely moves while
walking, but an impact at landing does show), a foot that touches nothing (the FSR total then
drops below the robot's own weight: the observer reports nothing), and the FSRs' own bias
(§8.2.2 reads 6 N for 5.54 N: the server filters and tares). The per-sample value is noisy while
walking; the server's eq. 29 filter (``controller.estimation.mass_filter_step``) smooths it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from controller.compiled import kernel
from controller.params import GRAVITY_M_S2
from robots.backends.base import all_finite, cop_floats, fsr_reading
from robots.kinematics import Forward

# below this share of its own weight on the FSRs, a robot is not standing on them
MIN_WEIGHT_SHARE = 0.5
MAX_HAND_FORCE_N = 1e3


def hand_force_z_n(fsr_n: np.ndarray, robot_mass_kg: float,
                   gravity_m_s2: float = GRAVITY_M_S2, reading: tuple | None = None
                   ) -> float | None:
    """F_z (N, + down) on the hands from the 8 FSR forces (N), or None when the feet carry less
    than :data:`MIN_WEIGHT_SHARE` of the robot's weight or a reading is not finite.
    ``reading``: ``fsr_reading(fsr_n)`` if the caller has it."""
    f = np.asarray(fsr_n, dtype=float)
    if f.shape != (8,):
        return None
    if reading is None:
        reading = fsr_reading(f)
    total, finite = reading[0], reading[7]
    weight = robot_mass_kg * gravity_m_s2
    if not finite or not math.isfinite(total) or total < MIN_WEIGHT_SHARE * weight:
        return None
    return min(max(total - weight, -MAX_HAND_FORCE_N), MAX_HAND_FORCE_N)


def _finite8(f: np.ndarray) -> bool:
    """Whether ``f`` is 8 finite values (the FSRs')."""
    return f.shape == (8,) and all_finite(f.tolist())


@dataclasses.dataclass(frozen=True)
class StanceGeometry:
    """What :func:`hand_force_xy_n` needs of one posture's FK (torso frame, m): the soles'
    poses (2, 4, 4; left, right, not to be changed in place), the CoM, and the hands' mean
    x, y."""

    soles: np.ndarray
    com_m: tuple[float, float, float]
    hands_xy_m: tuple[float, float]


def stance_geometry(fk: Forward) -> StanceGeometry:
    """The :class:`StanceGeometry` of ``fk``, the encoders' FK of the measured joints."""
    (lx, ly, _), (rx, ry, _) = fk.pose("l_hand")[:3, 3].tolist(), fk.pose("r_hand")[:3, 3].tolist()
    cx, cy, cz = fk.com_in_torso_m.tolist()
    return StanceGeometry(soles=np.stack([fk.pose("l_sole"), fk.pose("r_sole")]),
                          com_m=(cx, cy, cz), hands_xy_m=(0.5 * (lx + rx), 0.5 * (ly + ry)))


@kernel("UniTuple(f8, 3)(f8[:, :, ::1], f8, f8, f8, f8, f8, f8, b1, b1)")
def feet_cop_in_torso(soles: np.ndarray, lx: float, ly: float, rx: float, ry: float,
                      f_l: float, f_r: float, left: bool, right: bool) -> tuple[float, float, float]:
    """The CoP of both feet in the torso frame (m): each foot's (``lx``, ``ly`` / ``rx``, ``ry``
    in its ankle frame, m) through its sole's pose ``soles`` (2, 4, 4), weighted by its force
    (``f_l``, ``f_r``, N); a foot without a CoP (``left``, ``right`` False) counts nothing
    (the rotations' products BLAS's, as numpy's)."""
    px = py = pz = 0.0
    total = f_l + f_r
    for k in range(2):
        if not (left if k == 0 else right):
            continue
        t = soles[k]
        a = np.dot(np.ascontiguousarray(t[:3, :3]),
                   np.array([lx if k == 0 else rx, ly if k == 0 else ry, 0.0]))
        share = (f_l if k == 0 else f_r) / total
        px, py, pz = (px + share * (a[0] + t[0, 3]), py + share * (a[1] + t[1, 3]),
                      pz + share * (a[2] + t[2, 3]))
    return px, py, pz


def hand_force_xy_n(fsr_n: np.ndarray, stance: StanceGeometry, robot_mass_kg: float,
                    gravity_m_s2: float = GRAVITY_M_S2, cops: tuple | None = None
                    ) -> tuple[float, float] | None:
    """The object's horizontal force on the hands (N, own torso x forward, y left) from the
    feet's centre of pressure, inverting eq. 2 quasi-statically (§8.2.1):

        p = c + z F_h / (M̂ g) + m h / M̂   ⇒   F_h = (M̂ g (p − c) − m g h) / z

    with p the CoP of both feet and c the CoM (both from the encoders' FK, torso frame), h the
    hands' mean position relative to the CoM, z the CoM's height above the soles, M̂ g the FSR
    total and m g = M̂ g − M g the carried weight. ``stance``: :func:`stance_geometry` of the
    measured joints' FK. None when a foot reading is missing, the feet carry less than
    :data:`MIN_WEIGHT_SHARE` of the robot's weight, or the geometry is degenerate. The CoM's
    acceleration is neglected: the value is only trusted standing (the bridge reports it only
    while its robot is not walking). ``cops``: ``cop_floats(fsr_n)`` if the caller has it."""
    f = np.asarray(fsr_n, dtype=float)
    if not _finite8(f):
        return None
    cop_l, cop_r, f_l, f_r = cops if cops is not None else cop_floats(f)
    total = f_l + f_r
    weight = robot_mass_kg * gravity_m_s2
    if total < MIN_WEIGHT_SHARE * weight:
        return None
    lx, ly = cop_l if cop_l is not None else (0.0, 0.0)
    rx, ry = cop_r if cop_r is not None else (0.0, 0.0)
    px, py, pz = feet_cop_in_torso(stance.soles, lx, ly, rx, ry, f_l, f_r, cop_l is not None,
                                   cop_r is not None)
    cx, cy, cz = stance.com_m
    hx, hy = stance.hands_xy_m
    z = cz - pz
    if not z > 0.05:
        return None
    carried_n = max(0.0, total - weight)
    fx = (total * (px - cx) - carried_n * (hx - cx)) / z
    fy = (total * (py - cy) - carried_n * (hy - cy)) / z
    if not (math.isfinite(fx) and math.isfinite(fy)):
        return None
    return (min(max(fx, -MAX_HAND_FORCE_N), MAX_HAND_FORCE_N),
            min(max(fy, -MAX_HAND_FORCE_N), MAX_HAND_FORCE_N))
