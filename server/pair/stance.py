"""Where the pair stands when it restarts standing: each robot's feet from its measured joints,
placed as its walker places them (:func:`robots.com_reference.anchor_feet`) around its centre
of mass as last commanded, and the object centre the feet stand for.

A stop mid-step (a halt, an e-stop, a lost link) lowers the swing foot where it is and leaves
the CoM where the gait had swayed it, over one foot. A plan restarted with the feet side by side
would then ask a robot for a centre of mass over a foot that is not there (its whole-body IK
fails and the robot holds still); a plan restarted from the measured stance steps on from where
the feet came down. Its path starts from the feet, not from the swayed CoMs, or its first steps
would carry the feet aside by the sway.
"""

from __future__ import annotations

import math

import numpy as np

from controller import planner as lp
from robots.com_reference import anchor_feet
from robots.kinematics import default_kinematics
from robots.wire import schemas

Pose = tuple[float, float, float]


def measured_feet(states: tuple[schemas.RobotState | None, schemas.RobotState | None],
                  coms_m: tuple[tuple[float, float], tuple[float, float]], yaw_rad: float
                  ) -> tuple[tuple[Pose, Pose], tuple[Pose, Pose]] | None:
    """Both robots' ankles (x m, y m, yaw rad; ``[robot][0 left | 1 right]``) in the world, each
    robot's measured posture placed with its CoM at ``coms_m[robot]`` (what its first command
    after the restart carries, and its walker anchors on).

    Args:
        states: each robot side's last state (its measured joints, LoLA order).
        coms_m: each robot's CoM (x m, y m) as last commanded.
        yaw_rad: the pair's heading (rad; robot 2 faces the other way).

    Returns:
        The feet, or None when a state is missing or a robot does not stand on both soles on
        one level (the caller keeps the feet side by side).
    """
    if any(st is None for st in states):
        return None
    kin = default_kinematics()
    feet = []
    for i, st in enumerate(states):
        try:
            placed, _ = anchor_feet(kin.forward(np.asarray(st.joint_pos_rad, dtype=float)),
                                    np.array(coms_m[i], dtype=float),
                                    yaw_rad + (0.0 if i == 0 else math.pi))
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


def restart_stance(states: tuple[schemas.RobotState | None, schemas.RobotState | None],
                   coms_m: tuple[tuple[float, float], tuple[float, float]], yaw_rad: float
                   ) -> tuple[Pose, tuple[tuple[Pose, Pose], tuple[Pose, Pose]] | None]:
    """Where a restart puts the pair: the object centre (x m, y m, yaw rad) the measured feet
    (:func:`measured_feet` around the CoMs ``coms_m``) stand for, and the feet; without them,
    the centre between the CoMs (:func:`com_pose`) and None (the feet side by side).

    The restart keeps the CoMs where they were last commanded (the MPC brings them over the
    feet) and takes the frame observer's innovation then as where the pair stands, not as a
    slip: a stop can turn the robots on their feet (both torsos yawed apart by tens of mrad),
    which the arms read as robot 2 aside by up to 15 mm; an ô that took it in at once moved
    robot 2 aside by it.
    """
    feet = measured_feet(states, coms_m, yaw_rad)
    if feet is None:
        return com_pose(*coms_m, yaw_rad), None
    return lp.feet_pose(feet, yaw_rad), feet
