r"""The arms' compliance in their joints (Fig. 15's joint-level scheme): soft arm servos whose
stiffness gives the hands the arm compliance K_i of eq. 1.

On the NAO the compliance of §7 is a loop on the arm joints (the shoulder pitch's position
error moves the hands through the IK); what the pair feels is eq. 1 with stiffness K_i per
robot (50 N/m, Fig. 16): K_i/2 per hand, the two hands in parallel. Here the closed loop is
modelled by its effect, a joint-space stiffness matrix K_q (5 × 5 per arm: ShoulderPitch,
ShoulderRoll, ElbowYaw, ElbowRoll, WristYaw) chosen so that the hand's Cartesian compliance at
the standing posture q0 is

    J C_q J^T = C_s + D = diag(2/K_x, 2/K_y, C_s,zz),   C_q = K_q^{-1} = S^{-1} + J^# D J^#T,

with S the arm servos' own diagonal stiffness (the stiff servo of ``model.MOTORS``), C_s =
J S^{-1} J^T its compliance at the hand, J (3 × 5) the hand position's Jacobian in the torso
frame and J^# = S^{-1} J^T C_s^{-1} its S-weighted pseudo-inverse: along the torso's x and y
each hand yields exactly 2/K (m/N), vertically it is as stiff as the servos (the table's
weight sags it by millimetres, as in §5's model, which is compliant in the horizontal plane
only), and the three axes are uncoupled (the weight pulls the hands straight down). K_q is realised by position actuators on fixed
tendons along its eigenvectors (a tendon's length is v_k · q, its actuator's gain λ_k), so the
encoders see the hands yield — eq. 21–24 measure Δ from them as on a NAO — and the grasp itself
is rigid (``connect`` equalities: hand positions on the table, wrists free).

For small deflections about q0 (the walker holds the hands fixed in the torso frame, so the
arms stay near q0) the stiffness is K_i; far from q0 it changes with J.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robots.kinematics import default_kinematics
from robots.nao_joints import JOINT_INDEX

ARM_JOINTS = ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll", "WristYaw")


def arm_indices(side: str) -> np.ndarray:
    """LoLA indices of one arm's five joints (``side`` 'l' or 'r')."""
    return np.array([JOINT_INDEX[side.upper() + j] for j in ARM_JOINTS])


@dataclass(frozen=True)
class ArmServo:
    """One arm's joint-space stiffness realised as tendons: K_q = V diag(λ) V^T."""

    joints: np.ndarray            # (5,) LoLA indices
    stiffness: np.ndarray         # (5, 5) K_q, N m/rad
    gains: np.ndarray             # (5,) λ_k, N m/rad
    directions: np.ndarray        # (5, 5) columns v_k (unit): tendon k's coefficients
    hand_compliance: np.ndarray   # (3, 3) J K_q^{-1} J^T at q0, m/N (torso frame)


def arm_servo(q0_rad: np.ndarray, side: str, servo_kp: np.ndarray,
              stiffness_n_per_m: tuple[float, float]) -> ArmServo:
    """K_q of one arm at the posture ``q0_rad`` (25, LoLA order) for the hand stiffness
    ``stiffness_n_per_m`` (x, y: K/2 per hand, N/m); ``servo_kp`` (5,) the servos' own gains."""
    kx, ky = stiffness_n_per_m
    if not (kx > 0 and ky > 0 and np.all(np.asarray(servo_kp) > 0)):
        raise ValueError("hand stiffnesses and servo gains must be positive")
    idx = arm_indices(side)
    jac = default_kinematics().position_jacobian(np.asarray(q0_rad, float), f"{side}_hand")[:, idx]
    s_inv = np.diag(1.0 / np.asarray(servo_kp, float))
    c_s = jac @ s_inv @ jac.T
    d = np.diag([1.0 / kx, 1.0 / ky, c_s[2, 2]]) - c_s      # the target less the servos
    if d[0, 0] <= 0 or d[1, 1] <= 0:        # weak servos (a test's): as soft as they are
        d = np.zeros((3, 3))
    j_sharp = s_inv @ jac.T @ np.linalg.inv(c_s)
    c_q = s_inv + j_sharp @ d @ j_sharp.T
    k_q = np.linalg.inv(c_q)
    k_q = 0.5 * (k_q + k_q.T)
    gains, vecs = np.linalg.eigh(k_q)
    if gains[0] <= 0:
        raise ValueError("no positive-definite joint stiffness gives that hand compliance")
    return ArmServo(idx, k_q, gains, vecs, jac @ c_q @ jac.T)


def servo_map(servos: list[ArmServo]) -> np.ndarray:
    """(25, 25) channel map of one robot: row j is the position actuator of joint j's
    channel (ctrl_j = row j · q*): identity, except the arms' rows, which are the tendons
    v_k^T (channel ``joints[k]`` carries tendon k)."""
    m = np.eye(25)
    for s in servos:
        m[s.joints] = 0.0
        for k, j in enumerate(s.joints):
            m[j, s.joints] = s.directions[:, k]
    return m


def yield_arm(servo: ArmServo, q_rad: np.ndarray, side: str, hand_shift_m: np.ndarray,
              iterations: int = 3) -> np.ndarray:
    """The joints (25,) with arm ``side`` yielded so that its hand moves by ``hand_shift_m``
    (3,) in the torso frame, the way the compliant arm statically yields to a force at the hand:
    dq = C_q J^T (J C_q J^T)^{-1} dx (the least-energy deflection; Newton steps on the FK)."""
    kin = default_kinematics()
    q = np.asarray(q_rad, dtype=float).copy()
    frame = f"{side}_hand"
    goal = kin.forward(q).pose(frame)[:3, 3] + np.asarray(hand_shift_m, dtype=float)
    c_q = np.linalg.inv(servo.stiffness)
    for _ in range(iterations):
        jac = kin.position_jacobian(q, frame)[:, servo.joints]
        err = goal - kin.forward(q).pose(frame)[:3, 3]
        q[servo.joints] += c_q @ jac.T @ np.linalg.solve(jac @ c_q @ jac.T, err)
    return q
