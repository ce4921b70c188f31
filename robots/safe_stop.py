"""The bridge's safe stop: stop walking in place, hold the posture, make the arms compliant.

Every joint keeps its last target (in com mode a foot in the air is put down first:
:mod:`robots.bridge_walker`); legs and head keep their stiffness, and the arms' ramps linearly
from its value at the stop to at most ``arm_safe_stiffness`` over ``ramp_s``. The arms are
compliant by their torque (stiffness × peak torque): they hold the object where it is and yield
to anything pushing harder. Targets that followed the measured angles would let the object's
weight pull the arms down, and the two robots towards each other (docs/safety.md). The stop is
done (SAFE) when the ramp is over and no foot is still coming down.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from robots.nao_joints import ARM_JOINT_INDICES

ARM_JOINTS = np.array(ARM_JOINT_INDICES)


@dataclasses.dataclass
class StopRamp:
    """One stop's start ``t0_s`` and the stiffness ``k0`` then (None: the first targets')."""
    t0_s: float = 0.0
    k0: np.ndarray | None = None

    def fraction(self, now_s: float, ramp_s: float) -> float:
        """0 → 1 over ``ramp_s`` from the start."""
        return 1.0 if ramp_s <= 0.0 else min(1.0, max(0.0, (now_s - self.t0_s) / ramp_s))

    def done(self, now_s: float, ramp_s: float, foot_down_s: float) -> bool:
        """The arms' ramp is over and the foot being lowered (if any) is down."""
        return now_s - self.t0_s >= ramp_s and now_s >= foot_down_s


def compliant_arms(k: np.ndarray, k0: np.ndarray, a: float,
                   arm_safe_stiffness: float) -> np.ndarray:
    """Stiffnesses ``k`` (0..1, LoLA order) with the arms' a fraction ``a`` (0..1) of the way
    from ``k0``, theirs at the stop, to at most ``arm_safe_stiffness``."""
    k = k.copy()
    k0a = k0[ARM_JOINTS]
    k[ARM_JOINTS] = k0a + a * (np.minimum(k0a, arm_safe_stiffness) - k0a)
    return k
