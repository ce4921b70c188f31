"""What the server estimates from the simulated robots' sensors: relative pose (eq. 21–24) and
the carried mass (eq. 29), with the estimators of ``controller.estimation``.

Adapter (our own, not in ``robots.kinematics``): the NAO IK holds the hands pitched (~17° with
the default elbow/wrist yaws), not level as the grasp of ``grasp_transforms`` assumes, so the
hand frames enter eq. 21 with the measured positions from FK and the torso's orientation
(the rigid grasp fixes the hands' orientation to the object's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.estimation import (
    grasp_transforms,
    object_in_torso,
    relative_pose,
)
from controller.frozen import frozen
from robots import fk_kernels
from robots.kinematics import NaoKinematics, default_kinematics
from robots.nao_model import as_joint_vector


@dataclass(frozen=True)
class RelativeEstimate:
    """T_r1_r2 (4, 4): robot 2's torso in robot 1's (eq. 22), and the CoM offset
    CoM_2 − CoM_1 (3,) expressed in robot 1's torso frame (m)."""

    t_r1_r2: np.ndarray
    com_offset_m: np.ndarray


class RelativePoseEstimator:
    """Eq. 21–22 from two robots' measured joint angles and the known object geometry."""

    def __init__(self, object_length_m: float, object_width_m: float, span_m: float,
                 kinematics: NaoKinematics | None = None) -> None:
        inset = 0.5 * (object_length_m - span_m)
        self.grasps = [grasp_transforms(object_length_m, object_width_m, robot=r,
                                        handle_inset_m=inset) for r in (1, 2)]
        self.kin = kinematics or default_kinematics()
        links = self.kin.link_index     # the compiled call's constants and scratch (one thread)
        self._compiled = (*self.kin.packed, np.empty((len(links), 4, 4)),
                          links["l_hand"], links["r_hand"],
                          *(np.ascontiguousarray(a) for (gl, gr) in self.grasps
                            for a in (gl[:3, :3], gl[:3, 3], gr[:3, 3])))
        self._last: tuple[bytes, RelativeEstimate] | None = None   # the compiled call's last

    def object_in_torso(self, robot: int, q_meas_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(T_ri_ob, CoM in torso i) from robot ``robot``'s (0/1) measured joints, with
        ``controller.estimation.object_in_torso`` (eq. 21, checked transforms)."""
        fk = self.kin.forward(q_meas_rad)
        hands = []
        for frame in ("l_hand", "r_hand"):
            t = np.eye(4)
            t[:3, 3] = fk.pose(frame)[:3, 3]
            hands.append(t)
        t_hl_ob, t_hr_ob = self.grasps[robot]
        return object_in_torso(hands[0], hands[1], t_hl_ob, t_hr_ob), fk.com_in_torso_m

    def estimate(self, q1_meas_rad: np.ndarray, q2_meas_rad: np.ndarray,
                 checked: bool = False) -> RelativeEstimate:
        """Eq. 21–22; ``checked`` uses the validated ``controller.estimation`` functions, else
        one compiled call (``fk_kernels.relative_com_offset``: level hands, the joints'
        finiteness checked in it; the same result, tested), whose last estimate is given again
        (read-only) for the very same joints' bytes (encoders that held still)."""
        if not checked:
            q1 = as_joint_vector(q1_meas_rad, finite=False)
            q2 = as_joint_vector(q2_meas_rad, finite=False)
            key = q1.tobytes() + q2.tobytes()
            if self._last is not None and self._last[0] == key:
                return self._last[1]
            t12 = np.empty((4, 4))
            off, finite = fk_kernels.relative_com_offset(q1, q2, *self._compiled, t12)
            if not finite:                  # a joint angle is not: raise, naming it
                as_joint_vector(q1)
                as_joint_vector(q2)
            est = frozen(RelativeEstimate, t_r1_r2=t12, com_offset_m=off)
            self._last = (key, est)
            return est
        t1_ob, com1 = self.object_in_torso(0, q1_meas_rad)
        t2_ob, com2 = self.object_in_torso(1, q2_meas_rad)
        t12 = relative_pose(t1_ob, t2_ob)
        com2_in_1 = t12[:3, :3] @ com2 + t12[:3, 3]
        return RelativeEstimate(t12, com2_in_1 - com1)
