"""Two NAOs and their table as the coupled ZMP model sees them (eq. 2–14's parameters)."""

from __future__ import annotations

from controller.params import PairParams, RobotParams

# The CoM height our URDF's legs walk at (m): the pair's z_c (eq. 2), the walker's and the
# simulator's IK target. MuJoCo's NAOs, walked by the same IK, keep 0.259 m while turning.
# (PairParams' 0.315 m is the paper's NAO; it is not this model's.)
NAO_WALK_COM_HEIGHT_M = 0.26


def nao_pair() -> PairParams:
    """The simulated/real NAO pair: a 0.60 × 0.20 m table held at its short edges, hands 0.1 m
    ahead of each CoM (so L = 0.8 m between the CoMs), CoM at the height our URDF's legs reach
    while walking (0.26 m), the paper's masses, stiffnesses and m0."""
    return PairParams(robot1=RobotParams(com_height_m=NAO_WALK_COM_HEIGHT_M, hand_ref_x_m=0.1),
                      robot2=RobotParams(com_height_m=NAO_WALK_COM_HEIGHT_M, hand_ref_x_m=-0.1),
                      distance_m=0.80, object_length_m=0.60, object_width_m=0.20)
