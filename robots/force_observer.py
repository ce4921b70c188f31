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

from controller.params import GRAVITY_M_PER_S2

# below this share of its own weight on the FSRs, a robot is not standing on them
MIN_WEIGHT_SHARE = 0.5
MAX_HAND_FORCE_N = 1e3


def hand_force_z_n(fsr_n: np.ndarray, robot_mass_kg: float,
                   gravity_m_per_s2: float = GRAVITY_M_PER_S2) -> float | None:
    """F_z (N, + down) on the hands from the 8 FSR forces (N), or None when the feet carry less
    than :data:`MIN_WEIGHT_SHARE` of the robot's weight or a reading is not finite."""
    f = np.asarray(fsr_n, dtype=float)
    if f.shape != (8,) or not np.all(np.isfinite(f)):
        return None
    total = float(np.clip(f, 0.0, None).sum())
    weight = robot_mass_kg * gravity_m_per_s2
    if not math.isfinite(total) or total < MIN_WEIGHT_SHARE * weight:
        return None
    return float(np.clip(total - weight, -MAX_HAND_FORCE_N, MAX_HAND_FORCE_N))
