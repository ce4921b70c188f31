"""Whole-body IK: FK(IK(target)) over sampled walking poses, unreachable and bad targets."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robots.ik import IKParams, IKResult, IKTarget, NaoIK, sample_walking_target
from robots.kinematics import NaoKinematics, default_kinematics
from robots.nao_joints import JOINT_INDEX

POS_TOL_M, ROT_TOL_RAD = 1e-3, 0.01


@pytest.fixture(scope="module")
def kin() -> NaoKinematics:
    return default_kinematics()


@pytest.fixture(scope="module")
def solver(kin: NaoKinematics) -> NaoIK:
    return NaoIK(kin)


def _angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return float(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1)))


def _residuals(kin: NaoKinematics, target: IKTarget, result: IKResult) -> dict[str, float]:
    """Recomputed from scratch with FK of the returned angles and torso pose."""
    fk = kin.forward(result.q)
    T = result.torso_in_world
    out = {}
    for frame, T_target in (("l_sole", target.l_sole_in_world), ("r_sole", target.r_sole_in_world)):
        T_fk = fk.pose(frame, T)
        out[frame + "_pos"] = float(np.linalg.norm(T_fk[:3, 3] - T_target[:3, 3]))
        out[frame + "_rot"] = _angle(T_fk[:3, :3], T_target[:3, :3])
        out[frame + "_tilt"] = float(np.arccos(np.clip(T_fk[:3, 2] @ T_target[:3, 2], -1, 1)))
    out["l_hand"] = float(np.linalg.norm(fk.pose("l_hand")[:3, 3] - target.l_hand_in_torso_m))
    out["r_hand"] = float(np.linalg.norm(fk.pose("r_hand")[:3, 3] - target.r_hand_in_torso_m))
    if target.com_in_world_m is not None:
        out["com"] = float(np.linalg.norm(fk.com(T) - target.com_in_world_m))
    return out


def _within(res: dict[str, float]) -> bool:
    return all(v <= (ROT_TOL_RAD if k.endswith(("_rot", "_tilt")) else POS_TOL_M) for k, v in res.items())


def test_fk_of_ik_on_walking_poses(kin: NaoKinematics, solver: NaoIK) -> None:
    rng = np.random.default_rng(42)
    n, reached, worst = 120, 0, {}
    for _ in range(n):
        target = sample_walking_target(rng, (0.26, 0.28))
        result = solver.solve(target)
        assert kin.model.within_limits(result.q)
        res = _residuals(kin, target, result)
        for k, v in res.items():
            worst[k] = max(worst.get(k, 0.0), v)
        if result.reachable:
            reached += 1
            assert _within(res), res
        else:  # only the CoM may be given up (too high for the legs): the feet stay put
            assert res["com"] > solver.params.com_tol_m
            assert max(res["l_sole_pos"], res["r_sole_pos"]) <= POS_TOL_M
    print(f"{reached}/{n} reachable; worst residuals {({k: f'{v:.2e}' for k, v in worst.items()})}")
    assert reached >= 0.9 * n


def test_reachable_flag_is_honest_over_full_height_range(kin: NaoKinematics, solver: NaoIK) -> None:
    rng = np.random.default_rng(7)
    flags = []
    for _ in range(80):
        target = sample_walking_target(rng, (0.26, 0.30), foot_yaw_spread_rad=0.03, torso_pitch_max_rad=0.03)
        result = solver.solve(target)
        assert np.all(np.isfinite(result.q)) and kin.model.within_limits(result.q)
        res = _residuals(kin, target, result)
        if result.reachable:
            assert _within(res), res
        else:
            assert (res["com"] > solver.params.com_tol_m or max(res["l_sole_rot"], res["r_sole_rot"]) > 1e-3
                    or max(res["l_hand"], res["r_hand"]) > 1e-4), res
        flags.append(result.reachable)
    assert 0 < sum(flags) < len(flags)  # 0.30 m is above the straight-leg CoM height


def test_torso_pose_mode_recovers_fk_of_random_joints(kin: NaoKinematics, solver: NaoIK) -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = np.zeros(25)
        for s, sign in (("L", 1.0), ("R", -1.0)):
            q[JOINT_INDEX[s + "HipPitch"]] = rng.uniform(-0.8, 0.0)
            q[JOINT_INDEX[s + "KneePitch"]] = rng.uniform(0.3, 1.6)
            q[JOINT_INDEX[s + "AnklePitch"]] = rng.uniform(-0.8, 0.3)
            q[JOINT_INDEX[s + "HipRoll"]] = sign * rng.uniform(-0.2, 0.3)
            q[JOINT_INDEX[s + "AnkleRoll"]] = sign * rng.uniform(-0.2, 0.2)
        q[JOINT_INDEX["LHipYawPitch"]] = rng.uniform(-0.4, 0.2)
        T = np.eye(4)
        T[:3, 3] = rng.uniform(-1, 1, 3)
        fk = kin.forward(q)
        target = IKTarget(fk.pose("l_sole", T), fk.pose("r_sole", T), np.array([0.14, 0.1, -0.04]),
                          np.array([0.14, -0.1, -0.04]), torso_in_world=T)
        result = solver.solve(target)
        assert result.reachable
        assert _within(_residuals(kin, target, result))
        legs = [JOINT_INDEX[n] for n in JOINT_INDEX if "Hip" in n or "Knee" in n or "Ankle" in n]
        np.testing.assert_allclose(result.q[legs], q[legs], atol=1e-6)


def test_shared_hip_yaw_pitch_keeps_soles_flat(kin: NaoKinematics) -> None:
    base = _nominal(kin)
    c, s = np.cos(0.2), np.sin(0.2)
    yawed = base.l_sole_in_world.copy()
    yawed[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ yawed[:3, :3]
    target = dataclasses.replace(base, l_sole_in_world=yawed)  # one foot turned: not reachable exactly
    mean = NaoIK(kin).solve(target)
    left_wins = NaoIK(kin, IKParams(hip_yaw_pitch_left_weight=1.0)).solve(target)
    res_mean, res_left = _residuals(kin, target, mean), _residuals(kin, target, left_wins)
    for res in (res_mean, res_left):
        assert max(res["l_sole_tilt"], res["r_sole_tilt"]) < 1e-6  # yaw is the only casualty
        assert max(res["l_sole_pos"], res["r_sole_pos"]) < 1e-6
    assert res_left["l_sole_rot"] < 1e-6 < res_left["r_sole_rot"]
    assert max(res_mean["l_sole_rot"], res_mean["r_sole_rot"]) < res_left["r_sole_rot"]
    assert mean.foot_rot_err_rad[1] == pytest.approx(res_mean["r_sole_rot"], abs=1e-9)
    assert not mean.reachable and not left_wins.reachable


def _nominal(kin: NaoKinematics) -> IKTarget:
    return sample_walking_target(np.random.default_rng(5), (0.26, 0.265))


def test_unreachable_foot_gives_nearest_pose(kin: NaoKinematics, solver: NaoIK) -> None:
    fk = kin.forward(np.zeros(25))
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.05, -0.5]
    far = IKTarget(T, fk.pose("r_sole"), np.array([0.14, 0.1, -0.04]), np.array([0.14, -0.1, -0.04]),
                   torso_in_world=np.eye(4))
    result = solver.solve(far)
    assert not result.reachable and kin.model.within_limits(result.q)
    # straight leg pointing at the ankle target: the miss is the excess distance
    hip = np.array([0.0, 0.05, -0.085])
    excess = np.linalg.norm(T[:3, 3] + [0, 0, 0.04519] - hip) - 0.2029
    assert result.foot_pos_err_m[0] == pytest.approx(excess, abs=1e-3)
    assert result.q[JOINT_INDEX["LKneePitch"]] == pytest.approx(0.0, abs=1e-6)


def test_unreachable_hand_and_low_com(kin: NaoKinematics, solver: NaoIK) -> None:
    target = _nominal(kin)
    shoulder = np.array([0.0, 0.098, 0.1])
    far = dataclasses.replace(target, l_hand_in_torso_m=shoulder + [1.0, 0.0, 0.0])
    result = solver.solve(far)
    assert not result.reachable and kin.model.within_limits(result.q)
    assert result.hand_pos_err_m[0] == pytest.approx(1.0 - 0.221, abs=0.01)  # arm stretched towards it
    low = dataclasses.replace(target, com_in_world_m=target.com_in_world_m * [1, 1, 0.2])
    result = solver.solve(low)
    assert not result.reachable and kin.model.within_limits(result.q) and np.all(np.isfinite(result.q))
    assert result.com_err_m > 0.01


@pytest.mark.parametrize("field", ["l_sole_in_world", "r_sole_in_world", "l_hand_in_torso_m",
                                   "r_hand_in_torso_m", "com_in_world_m", "torso_rot_in_world"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_targets_raise(kin: NaoKinematics, solver: NaoIK, field: str, bad: float) -> None:
    target = _nominal(kin)
    value = np.array(getattr(target, field), dtype=float)
    value.flat[0] = bad
    with pytest.raises(ValueError, match="NaN or inf"):
        solver.solve(dataclasses.replace(target, **{field: value}))


def test_bad_targets_and_joint_names_raise(kin: NaoKinematics, solver: NaoIK) -> None:
    target = _nominal(kin)
    with pytest.raises(ValueError, match="torso_in_world or com_in_world_m"):
        solver.solve(dataclasses.replace(target, com_in_world_m=None))
    with pytest.raises(ValueError, match="not a rotation"):
        solver.solve(dataclasses.replace(target, torso_rot_in_world=2 * np.eye(3)))
    with pytest.raises(ValueError, match="unknown NAO joint"):
        solver.solve(dataclasses.replace(target, other_joints_rad={"Neck": 0.1}))
    with pytest.raises(ValueError, match="solved by the IK"):
        solver.solve(dataclasses.replace(target, other_joints_rad={"LKneePitch": 0.1}))
    with pytest.raises(ValueError, match="not finite"):
        solver.solve(dataclasses.replace(target, other_joints_rad={"HeadYaw": float("nan")}))
    result = solver.solve(dataclasses.replace(target, other_joints_rad={"HeadYaw": 0.4, "LHand": 0.5}))
    assert result.q[JOINT_INDEX["HeadYaw"]] == 0.4 and result.q[JOINT_INDEX["LHand"]] == 0.5


def test_warm_start_agrees_with_cold_start(kin: NaoKinematics, solver: NaoIK) -> None:
    target = _nominal(kin)
    previous = solver.solve(target)
    moved = dataclasses.replace(target, com_in_world_m=target.com_in_world_m + [0.004, 0.01, -0.002])
    cold, warm = solver.solve(moved), solver.solve(moved, warm_start=previous)
    assert cold.reachable and warm.reachable
    assert warm.com_iterations <= cold.com_iterations
    np.testing.assert_allclose(warm.torso_in_world, cold.torso_in_world, atol=2e-4)
    np.testing.assert_allclose(warm.q, cold.q, atol=5e-3)
