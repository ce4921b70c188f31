"""Two NAOs and their table as the coupled ZMP model sees them (eq. 2–14's parameters)."""

from __future__ import annotations

from controller.params import PairParams, RobotParams


def nao_pair() -> PairParams:
    """The simulated/real NAO pair: a 0.60 × 0.20 m table held at its short edges, hands 0.1 m
    ahead of each CoM (so L = 0.8 m between the CoMs), CoM at the height our URDF's legs reach
    while walking (0.26 m), the paper's masses, stiffnesses and m0."""
    return PairParams(robot1=RobotParams(com_height_m=0.26, hand_ref_x_m=0.1),
                      robot2=RobotParams(com_height_m=0.26, hand_ref_x_m=-0.1),
                      distance_m=0.80, object_length_m=0.60, object_width_m=0.20)
