"""The NAO H25's 25 motors, once: names in LoLA order, position and velocity limits.

Every 25-vector of joint angles in the project (rad; the hands' 0..1 open fraction) is in this
order. The URDF generator (``robots.nao_urdf``), the model (``robots.nao_model``), the wire
messages (``robots.wire.schemas``), the backends and the bridge all read this table. Values are
the published ones in ``docs/nao-facts.md``. ``RHipYawPitch`` is not a motor of its
own: it mimics ``LHipYawPitch`` (:data:`COUPLED_JOINT`).
"""

from __future__ import annotations

from typing import NamedTuple


class NaoJoint(NamedTuple):
    """One motor: its name, position limits (rad; hands: open fraction) and speed limit (rad/s)."""

    name: str
    lower: float
    upper: float
    velocity: float


JOINT_TABLE: tuple[NaoJoint, ...] = (
    NaoJoint("HeadYaw", -2.08567, 2.08567, 8.27),
    NaoJoint("HeadPitch", -0.67195, 0.51487, 7.19),
    NaoJoint("LShoulderPitch", -2.08567, 2.08567, 8.27),
    NaoJoint("LShoulderRoll", -0.31416, 1.32645, 7.19),
    NaoJoint("LElbowYaw", -2.08567, 2.08567, 8.27),
    NaoJoint("LElbowRoll", -1.54462, -0.03491, 7.19),
    NaoJoint("LWristYaw", -1.82387, 1.82387, 24.6),
    NaoJoint("LHipYawPitch", -1.14529, 0.74072, 4.16),
    NaoJoint("LHipRoll", -0.37944, 0.79046, 4.16),
    NaoJoint("LHipPitch", -1.53589, 0.48398, 6.40),
    NaoJoint("LKneePitch", -0.09233, 2.11255, 6.40),
    NaoJoint("LAnklePitch", -1.18944, 0.92258, 6.40),
    NaoJoint("LAnkleRoll", -0.39776, 0.76899, 4.16),
    NaoJoint("RHipRoll", -0.79046, 0.37944, 4.16),
    NaoJoint("RHipPitch", -1.53589, 0.48398, 6.40),
    NaoJoint("RKneePitch", -0.09233, 2.11255, 6.40),
    NaoJoint("RAnklePitch", -1.1863, 0.93201, 6.40),
    NaoJoint("RAnkleRoll", -0.76899, 0.39776, 4.16),
    NaoJoint("RShoulderPitch", -2.08567, 2.08567, 8.27),
    NaoJoint("RShoulderRoll", -1.32645, 0.31416, 7.19),
    NaoJoint("RElbowYaw", -2.08567, 2.08567, 8.27),
    NaoJoint("RElbowRoll", 0.03491, 1.54462, 7.19),
    NaoJoint("RWristYaw", -1.82387, 1.82387, 24.6),
    NaoJoint("LHand", 0.0, 1.0, 8.33),
    NaoJoint("RHand", 0.0, 1.0, 8.33),
)

LOLA_JOINTS: tuple[str, ...] = tuple(j.name for j in JOINT_TABLE)
N_JOINTS = len(JOINT_TABLE)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(LOLA_JOINTS)}
JOINT_BY_NAME: dict[str, NaoJoint] = {j.name: j for j in JOINT_TABLE}
JOINT_LIMITS_RAD: tuple[tuple[float, float], ...] = tuple((j.lower, j.upper) for j in JOINT_TABLE)
JOINT_VEL_LIMITS_RAD_S: tuple[float, ...] = tuple(j.velocity for j in JOINT_TABLE)

COUPLED_JOINT = "RHipYawPitch"      # the URDF's 26th revolute joint, driven by LHipYawPitch
MIMICKED_JOINT = "LHipYawPitch"

# arm motors (shoulders, elbows, wrists, hands), LoLA indices: what a safe stop makes compliant
ARM_JOINT_INDICES: tuple[int, ...] = tuple(sorted(
    JOINT_INDEX[s + j] for s in "LR"
    for j in ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll", "WristYaw", "Hand")))
L_SHOULDER_PITCH = JOINT_INDEX["LShoulderPitch"]
R_SHOULDER_PITCH = JOINT_INDEX["RShoulderPitch"]
