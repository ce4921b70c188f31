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

import math

import numpy as np

from controller.params import GRAVITY_M_S2
from robots.backends.base import all_finite, cop_from_fsr, fsr_total_n

# below this share of its own weight on the FSRs, a robot is not standing on them
MIN_WEIGHT_SHARE = 0.5
MAX_HAND_FORCE_N = 1e3


def hand_force_z_n(fsr_n: np.ndarray, robot_mass_kg: float,
                   gravity_m_s2: float = GRAVITY_M_S2) -> float | None:
    """F_z (N, + down) on the hands from the 8 FSR forces (N), or None when the feet carry less
    than :data:`MIN_WEIGHT_SHARE` of the robot's weight or a reading is not finite."""
    f = np.asarray(fsr_n, dtype=float)
    if not _finite8(f):
        return None
    total = fsr_total_n(f)
    weight = robot_mass_kg * gravity_m_s2
    if not math.isfinite(total) or total < MIN_WEIGHT_SHARE * weight:
        return None
    return min(max(total - weight, -MAX_HAND_FORCE_N), MAX_HAND_FORCE_N)


def _finite8(f: np.ndarray) -> bool:
    """Whether ``f`` is 8 finite values (the FSRs')."""
    return f.shape == (8,) and all_finite(f.tolist())


def hand_force_xy_n(fsr_n: np.ndarray, fk, robot_mass_kg: float,
                    gravity_m_s2: float = GRAVITY_M_S2, cops: tuple | None = None
                    ) -> tuple[float, float] | None:
    """The object's horizontal force on the hands (N, own torso x forward, y left) from the
    feet's centre of pressure, inverting eq. 2 quasi-statically (§8.2.1):

        p = c + z F_h / (M̂ g) + m h / M̂   ⇒   F_h = (M̂ g (p − c) − m g h) / z

    with p the CoP of both feet and c the CoM (both from the encoders' FK, torso frame), h the
    hands' mean position relative to the CoM, z the CoM's height above the soles, M̂ g the FSR
    total and m g = M̂ g − M g the carried weight. ``fk``: :class:`robots.kinematics.Forward`
    of the measured joints. None when a foot reading is missing, the feet carry less than
    :data:`MIN_WEIGHT_SHARE` of the robot's weight, or the geometry is degenerate. The CoM's
    acceleration is neglected: the value is only trusted standing (the bridge reports it only
    while its robot is not walking). ``cops``: ``cop_from_fsr(fsr_n)`` if the caller has it."""
    f = np.asarray(fsr_n, dtype=float)
    if not _finite8(f):
        return None
    cop_l, cop_r, f_l, f_r = cops if cops is not None else cop_from_fsr(f)
    total = f_l + f_r
    weight = robot_mass_kg * gravity_m_s2
    if total < MIN_WEIGHT_SHARE * weight:
        return None
    px = py = pz = 0.0                   # the CoP, torso frame (numpy's arithmetic on floats)
    for cop, force, sole in ((cop_l, f_l, "l_sole"), (cop_r, f_r, "r_sole")):
        if cop is None:
            continue
        t = fk.pose(sole)
        (ax, ay, az), (tx, ty, tz) = (t[:3, :3] @ np.array([*cop.tolist(), 0.0])).tolist(), \
            t[:3, 3].tolist()
        share = force / total
        px, py, pz = px + share * (ax + tx), py + share * (ay + ty), pz + share * (az + tz)
    cx, cy, cz = fk.com_in_torso_m.tolist()
    (lx, ly, _), (rx, ry, _) = fk.pose("l_hand")[:3, 3].tolist(), fk.pose("r_hand")[:3, 3].tolist()
    z = cz - pz
    if not z > 0.05:
        return None
    carried_n = max(0.0, total - weight)
    fx = (total * (px - cx) - carried_n * (0.5 * (lx + rx) - cx)) / z
    fy = (total * (py - cy) - carried_n * (0.5 * (ly + ry) - cy)) / z
    if not (math.isfinite(fx) and math.isfinite(fy)):
        return None
    return (min(max(fx, -MAX_HAND_FORCE_N), MAX_HAND_FORCE_N),
            min(max(fy, -MAX_HAND_FORCE_N), MAX_HAND_FORCE_N))
