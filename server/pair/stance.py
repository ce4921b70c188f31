"""Where the pair stands when it restarts standing: the object centre between the robots'
centres of mass as last commanded, and each robot's feet from its measured joints, placed as
its walker places them (:func:`robots.com_reference.anchor_feet`).

A stop mid-step (a halt, an e-stop, a lost link) lowers the swing foot where it is. A plan
restarted with the feet side by side would then ask a robot for a centre of mass over a foot
that is not there (its whole-body IK fails and the robot holds still); a plan restarted from
the measured stance steps on from where the feet came down.
"""

from __future__ import annotations

import numpy as np

from controller import planner as lp
from robots.com_reference import anchor_feet
from robots.kinematics import default_kinematics
from robots.wire import schemas

Pose = tuple[float, float, float]


def measured_feet(states: tuple[schemas.RobotState | None, schemas.RobotState | None],
                  pose: Pose, distance_m: float
                  ) -> tuple[tuple[Pose, Pose], tuple[Pose, Pose]] | None:
    """Both robots' ankles (x m, y m, yaw rad; ``[robot][0 left | 1 right]``) in the world, each
    robot's measured posture placed with its CoM at its torso target for the object at ``pose``
    (what its first command after the restart carries, and its walker anchors on).

    Args:
        states: each robot side's last state (its measured joints, LoLA order).
        pose: the object centre the pair restarts at (x m, y m, yaw rad).
        distance_m: the robots' torso distance L (m).

    Returns:
        The feet, or None when a state is missing or a robot does not stand on both soles on
        one level (the caller keeps the feet side by side).
    """
    if any(st is None for st in states):
        return None
    kin = default_kinematics()
    feet = []
    for i, st in enumerate(states):
        x, y, heading = lp.torso_target(pose, 0.0, i, distance_m)
        try:
            placed, _ = anchor_feet(kin.forward(np.asarray(st.joint_pos_rad, dtype=float)),
                                    np.array([x, y]), heading)
        except ValueError:
            return None
        feet.append(tuple(tuple(float(v) for v in placed[side]) for side in lp.SIDES))
    return tuple(feet)


def com_pose(com1_m: tuple[float, float], com2_m: tuple[float, float],
             yaw_rad: float) -> Pose:
    """The object centre (x m, y m) between the two robots' CoMs, heading ``yaw_rad``: where a
    restart puts the pair. The CoMs are the server's own (its MPC state: where it last commanded
    them, in its planning frame, which the robots' walkers anchor on), not a simulator's truth
    in another frame."""
    return (0.5 * (com1_m[0] + com2_m[0]), 0.5 * (com1_m[1] + com2_m[1]), float(yaw_rad))
