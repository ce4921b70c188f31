"""Whole-body IK: FK(IK(target)) over sampled walking poses, unreachable and bad targets."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robots.ik import IKParams, IKResult, IKTarget, NaoIK
from robots.ik_samples import sample_walking_target
from robots.kinematics import NaoKinematics, default_kinematics
from robots.nao_joints import JOINT_INDEX, LOLA_JOINTS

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


def test_clamped_names_the_joints_the_limits_moved(kin: NaoKinematics, solver: NaoIK) -> None:
    """The kernel's clamped bits name joints in LoLA order, each one at a limit."""
    target = _nominal(kin)
    for height, n_clamped in ((0.2, 4), (0.5, 7), (1.5, 0)):
        low = dataclasses.replace(target, com_in_world_m=target.com_in_world_m * [1, 1, height])
        result = solver.solve(low)
        assert len(result.clamped) == n_clamped
        assert list(result.clamped) == sorted(result.clamped, key=LOLA_JOINTS.index)
        for name in result.clamped:
            j = JOINT_INDEX[name]
            assert result.q[j] in (solver.lower[j], solver.upper[j])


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


def _turned_feet(rel_yaw_rad: float, swing_height_m: float) -> IKTarget:
    """Left sole on the floor, right sole ``rel_yaw_rad`` turned and lifted, CoM between."""
    left, right = np.eye(4), np.eye(4)
    left[1, 3], right[1, 3] = 0.05, -0.05
    c, s = np.cos(rel_yaw_rad), np.sin(rel_yaw_rad)
    right[:2, :2] = [[c, -s], [s, c]]
    right[2, 3] = swing_height_m
    hands = np.array([[0.11, 0.10, -0.056], [0.11, -0.10, -0.056]])
    half = np.array([[np.cos(rel_yaw_rad / 2), -np.sin(rel_yaw_rad / 2), 0.0],
                     [np.sin(rel_yaw_rad / 2), np.cos(rel_yaw_rad / 2), 0.0], [0.0, 0.0, 1.0]])
    return IKTarget(left, right, hands[0], hands[1], com_in_world_m=np.array([0.02, 0.03, 0.26]),
                    torso_rot_in_world=half)


@pytest.mark.parametrize("rel_yaw_rad", [-0.5, -0.2, 0.1, 0.3, 0.5])
def test_one_hip_yaw_pitch_motor_reaches_turned_feet_when_the_torso_yaw_is_free(
        kin: NaoKinematics, solver: NaoIK, rel_yaw_rad: float) -> None:
    """LHipYawPitch = RHipYawPitch: with the torso at the soles' mean yaw the two legs want
    different values and the mean misses both feet's yaws; turned to where they agree
    (balance_hip_yaw), the soles up to ALMotion's 0.5 rad apart are reached exactly."""
    target = _turned_feet(rel_yaw_rad, 0.02)
    fixed = solver.solve(target)
    assert max(fixed.foot_rot_err_rad) > 0.005                  # the coupling, at the mean
    free = solver.solve(dataclasses.replace(target, balance_hip_yaw=True))
    assert free.reachable, (free.foot_rot_err_rad, free.foot_pos_err_m, free.clamped)
    res = _residuals(kin, target, free)
    assert max(res["l_sole_rot"], res["r_sole_rot"]) <= 1e-3     # one LHipYawPitch (LoLA)


def test_every_step_the_planner_makes_while_turning_is_reachable(solver: NaoIK) -> None:
    """The planner's steps for turns in place, side steps and a turned diagonal goal, each
    swung from its stance foot (the swing profile of robots.swing at a quarter, half and
    three quarters of the swing) with the CoM over the stance sole's inner half at the pair's
    CoM height: every one within what the walker uses (WalkerParams), most exactly."""
    import math

    from controller import planner as lp
    from robots.com_reference import WalkerParams
    from robots.swing import swing_sole_pose
    params = lp.PlannerParams(distance_m=0.78)
    hands = np.array([[0.11, 0.10, -0.056], [0.11, -0.10, -0.056]])
    tol = WalkerParams()
    seen = set()
    exact = total = 0
    for goal in (lp.GoalCommand(0.39, 0.0, math.pi / 2), lp.GoalCommand(0.39, -0.25, 0.0),
                 lp.GoalCommand(0.89, 0.3, 0.8)):
        plan = lp.initial_plan(params, (0.39, 0.0, 0.0))
        for t in np.arange(0.0, 30.0, 0.3):
            plan = lp.replan(plan, t, goal, params)
            for s in plan.steps:
                for i in (0, 1):
                    key = (round(s.t_start_s, 3), i, s.before.feet[i], s.after.feet[i])
                    if key in seen or s.closing:
                        continue
                    seen.add(key)
                    k = lp.SIDES.index(lp.swing_side(i, s.side))
                    stance, start, end = s.before.feet[i][1 - k], s.before.feet[i][k], s.after.feet[i][k]
                    for phase in (0.25, 0.5, 0.75):
                        swing = swing_sole_pose(start, end, phase, tol.step_height_m)
                        st = np.eye(4)
                        c, sn = math.cos(stance[2]), math.sin(stance[2])
                        st[:2, :2] = [[c, -sn], [sn, c]]
                        st[:2, 3] = stance[:2]
                        inward = swing[:2, 3] - st[:2, 3]
                        com = st[:2, 3] + 0.015 * inward / np.linalg.norm(inward) \
                            + 0.02 * np.array([c, sn])
                        yaw = math.atan2(swing[1, 0] + st[1, 0], swing[0, 0] + st[0, 0])
                        soles = (swing, st) if k == 0 else (st, swing)
                        rot = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1.0]])
                        res = solver.solve(IKTarget(*soles, hands[0], hands[1],
                                                    com_in_world_m=np.array([*com, 0.26]),
                                                    torso_rot_in_world=rot, balance_hip_yaw=True))
                        total += 1
                        exact += res.reachable
                        err = max(*res.foot_pos_err_m, res.com_err_m)
                        assert err <= tol.max_err_m and max(res.foot_rot_err_rad) <= tol.max_rot_err_rad, \
                            (goal, s.index, i, phase, res.foot_pos_err_m, res.clamped)
    assert total > 300 and exact / total > 0.95, (exact, total)
