"""Forward kinematics, CoM and Jacobians of the NAO against the facts and finite differences."""

from __future__ import annotations

import numpy as np
import pytest
import yourdfpy

from robots import nao_urdf as geo
from robots.kinematics import END_FRAMES, NaoKinematics, default_kinematics, hand_transforms
from robots.nao_joints import JOINT_INDEX, LOLA_JOINTS


@pytest.fixture(scope="module")
def kin() -> NaoKinematics:
    return default_kinematics()


def _random_q(kin: NaoKinematics, rng: np.random.Generator) -> np.ndarray:
    lo, hi = kin.model.limits.lower, kin.model.limits.upper
    return rng.uniform(lo, hi)


def test_zero_pose_frames_match_link_offsets(kin: NaoKinematics) -> None:
    fk = kin.forward(np.zeros(25))
    np.testing.assert_allclose(fk.pose("l_sole")[:3, 3], [0, geo.HIP_OFFSET_Y, -0.33309], atol=1e-9)
    np.testing.assert_allclose(fk.pose("r_sole")[:3, 3], [0, -geo.HIP_OFFSET_Y, -0.33309], atol=1e-9)
    x = geo.UPPER_ARM_LENGTH + geo.LOWER_ARM_LENGTH + geo.HAND_OFFSET_X
    np.testing.assert_allclose(fk.pose("l_hand")[:3, 3],
                               [x, geo.SHOULDER_OFFSET_Y + geo.ELBOW_OFFSET_Y, geo.SHOULDER_OFFSET_Z - geo.HAND_OFFSET_Z])


def test_standing_com_height_above_sole(kin: NaoKinematics) -> None:
    fk = kin.forward(np.zeros(25))
    com = fk.com_in_torso_m
    height = com[2] - fk.pose("l_sole")[2, 3]
    print(f"zero-pose CoM in torso {com.round(4)} m, {height:.4f} m above the sole")
    np.testing.assert_allclose(com, [0.021, 0.0, -0.036], atol=2e-3)
    assert height == pytest.approx(0.298, abs=3e-3)


def test_fk_matches_yourdfpy(kin: NaoKinematics) -> None:
    urdf = yourdfpy.URDF.load(str(kin.model.urdf_path), load_meshes=False)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = _random_q(kin, rng)
        cfg = dict(zip(LOLA_JOINTS, q))
        urdf.update_cfg([cfg[n] for n in urdf.actuated_joint_names])
        fk = kin.forward(q)
        for frame in ("l_hand", "r_hand", "l_sole", "r_sole", "Head", "RTibia"):
            np.testing.assert_allclose(fk.pose(frame), urdf.get_transform(frame, "torso"), atol=1e-9)


def test_world_frame_composes_torso_pose(kin: NaoKinematics) -> None:
    q = _random_q(kin, np.random.default_rng(2))
    T = np.eye(4)
    c, s = np.cos(0.7), np.sin(0.7)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:3, 3] = [1.0, -2.0, 0.3]
    poses, world = kin.frame_poses(q), kin.frame_poses(q, T)
    assert set(poses) == set(END_FRAMES)
    for name in END_FRAMES:
        np.testing.assert_allclose(world[name], T @ poses[name], atol=1e-12)
    np.testing.assert_allclose(kin.com(q, T), T[:3, :3] @ kin.com(q) + T[:3, 3], atol=1e-12)


def test_com_is_mass_weighted_mean(kin: NaoKinematics) -> None:
    q = _random_q(kin, np.random.default_rng(3))
    urdf = yourdfpy.URDF.load(str(kin.model.urdf_path), load_meshes=False)
    cfg = dict(zip(LOLA_JOINTS, q))
    urdf.update_cfg([cfg[n] for n in urdf.actuated_joint_names])
    total, moment = 0.0, np.zeros(3)
    for link in urdf.robot.links:
        if link.inertial is not None:
            T = urdf.get_transform(link.name, "torso") @ link.inertial.origin
            total += link.inertial.mass
            moment += link.inertial.mass * T[:3, 3]
    np.testing.assert_allclose(kin.com(q), moment / total, atol=1e-12)


def _fd(fun, q: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    cols = []
    for i in range(q.size):
        dq = np.zeros_like(q)
        dq[i] = eps
        cols.append((fun(q + dq) - fun(q - dq)) / (2 * eps))
    return np.array(cols).T


@pytest.mark.parametrize("frame", ["l_hand", "r_hand", "l_sole", "r_sole"])
def test_frame_jacobian_vs_finite_differences(kin: NaoKinematics, frame: str) -> None:
    rng = np.random.default_rng(4)
    for _ in range(3):
        q = _random_q(kin, rng)
        J = kin.frame_jacobian(q, frame)
        J_pos = _fd(lambda x: kin.frame_pose(x, frame)[:3, 3], q)
        np.testing.assert_allclose(J[:3], J_pos, atol=1e-7)
        R0 = kin.frame_pose(q, frame)[:3, :3]

        def rot_vec(x: np.ndarray) -> np.ndarray:  # small rotation from R0, torso frame
            W = kin.frame_pose(x, frame)[:3, :3] @ R0.T
            return 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])

        np.testing.assert_allclose(J[3:], _fd(rot_vec, q), atol=1e-7)
        assert np.abs(J[:3]).max() > 0.01  # not trivially zero


def test_shared_hip_yaw_pitch_moves_both_feet(kin: NaoKinematics) -> None:
    q = np.zeros(25)
    col = JOINT_INDEX["LHipYawPitch"]
    for frame in ("l_sole", "r_sole"):
        assert np.linalg.norm(kin.frame_jacobian(q, frame)[:, col]) > 0.01


def test_com_jacobian_vs_finite_differences(kin: NaoKinematics) -> None:
    rng = np.random.default_rng(5)
    for _ in range(3):
        q = _random_q(kin, rng)
        np.testing.assert_allclose(kin.com_jacobian(q), _fd(kin.com, q), atol=1e-8)


def test_hand_transforms_from_arm_joints(kin: NaoKinematics) -> None:
    q = _random_q(kin, np.random.default_rng(6))
    T_l, T_r = hand_transforms(q)
    np.testing.assert_allclose(T_l, kin.frame_pose(q, "l_hand"))
    np.testing.assert_allclose(T_r, kin.frame_pose(q, "r_hand"))
    legs_changed = q.copy()
    legs_changed[JOINT_INDEX["LKneePitch"]] += 0.3
    np.testing.assert_allclose(hand_transforms(legs_changed)[0], T_l)  # arms only
    arm = {n: q[JOINT_INDEX[n]] for n in LOLA_JOINTS if "Shoulder" in n or "Elbow" in n or "Wrist" in n}
    np.testing.assert_allclose(hand_transforms(arm)[1], T_r, atol=1e-12)
    with pytest.raises(ValueError, match="unknown NAO joint"):
        hand_transforms({"LElbow": 0.0})


def test_unknown_frame_raises(kin: NaoKinematics) -> None:
    with pytest.raises(ValueError, match="unknown frame"):
        kin.frame_pose(np.zeros(25), "l_foot_tip")
